// The fast paths' Adam moments in a checkpoint (agents/td3_fast.cpp, sac_fast.cpp,
// crossq_fast.cpp): each optimiser's m, v and step count, in the order given.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <istream>
#include <ostream>
#include <string>

#include "agents/fast/mlp_kernel.h"
#include "agents/serialize.h"

namespace valverl {

inline void put_adams(std::ostream& o, std::initializer_list<const FlatAdam*> adams) {
  for (const FlatAdam* adam : adams) {
    put_floats(o, adam->m.data(), static_cast<int64_t>(adam->m.size()));
    put_floats(o, adam->v.data(), static_cast<int64_t>(adam->v.size()));
    put(o, adam->t);
  }
}

// ConfigError naming `path` if the file ends early.
inline void get_adams(std::istream& i, std::initializer_list<FlatAdam*> adams,
                      const std::string& path) {
  for (FlatAdam* adam : adams) {
    get_floats(i, adam->m.data(), static_cast<int64_t>(adam->m.size()), path, "Adam m");
    get_floats(i, adam->v.data(), static_cast<int64_t>(adam->v.size()), path, "Adam v");
    get(i, adam->t);
  }
}

// The autograd paths write their state as a LibTorch archive, a zip file: a fast path given
// one says which path wrote it (`algorithm`: "SAC", "CrossQ") and leaves the stream where it was.
inline void refuse_autograd_archive(std::istream& i, const std::string& path,
                                    const char* algorithm) {
  char magic[4] = {};
  const auto start = i.tellg();
  i.read(magic, 4);
  if (i && magic[0] == 'P' && magic[1] == 'K' && magic[2] == '\x03' && magic[3] == '\x04')
    throw ConfigError(path + ": written by " + algorithm +
                      "'s autograd path (agent.backend: autograd, the only one before the fast "
                      "path); resume it with agent.backend: autograd");
  i.clear();
  i.seekg(start);
}

}  // namespace valverl
