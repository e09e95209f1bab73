// Checkpoint and policy files: little binary helpers whose errors name the file and say it
// is damaged or from another version, instead of a raw stream state or a LibTorch trace.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <istream>
#include <ostream>
#include <string>

#include "core/config.h"

namespace valverl {

template <class T>
void put(std::ostream& o, const T& v) {
  o.write(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <class T>
void get(std::istream& i, T& v) {
  i.read(reinterpret_cast<char*>(&v), sizeof(T));
}
inline void put_floats(std::ostream& o, const float* p, int64_t n) {
  put(o, n);
  o.write(reinterpret_cast<const char*>(p), static_cast<std::streamsize>(sizeof(float) * n));
}
// The bytes left in `i` from its read position (its end found by seeking; the position kept),
// or -1 if the stream cannot seek.
int64_t bytes_left(std::istream& i);
// A length-prefixed byte string (a uint64 count, then the bytes). The count is checked
// against the bytes the stream holds before anything is allocated, so a damaged or hostile
// length is a ConfigError naming `path`, never a huge allocation.
std::string get_sized(std::istream& i, const std::string& path, const char* what);
// Reads n floats stored by put_floats; ConfigError naming `path` if the file ends early or
// holds another count (another network size, another version, or damage).
void get_floats(std::istream& i, float* p, int64_t n, const std::string& path, const char* what);

// torch::load with a plain message: ConfigError "PATH: damaged or not a valverl WHAT file".
template <class Module>
void load_module(Module& m, const std::string& path, const char* what) {
  try {
    torch::load(m, path);
  } catch (const c10::Error& e) {
    std::string first = e.what();
    first = first.substr(0, first.find('\n'));
    throw ConfigError(path + ": cannot be read as a valverl " + what +
                      " file: it is damaged, or from another version or another network shape (" +
                      first + ")");
  }
}

}  // namespace valverl
