#include "agents/serialize.h"

#include <fmt/format.h>

namespace valverl {

int64_t bytes_left(std::istream& i) {
  const auto here = i.tellg();
  if (!i || here < 0) return -1;
  i.seekg(0, std::ios::end);
  const auto end = i.tellg();
  i.seekg(here);
  if (!i || end < here) return -1;
  return static_cast<int64_t>(end - here);
}

std::string get_sized(std::istream& i, const std::string& path, const char* what) {
  uint64_t n = 0;
  get(i, n);
  if (!i)
    throw ConfigError(fmt::format(
        "{}: the checkpoint ends before its {}: the file is truncated or damaged", path, what));
  const int64_t left = bytes_left(i);
  if (left < 0 || n > static_cast<uint64_t>(left))
    throw ConfigError(fmt::format(
        "{}: the checkpoint says its {} is {} bytes, but {} bytes follow: the file is truncated "
        "or damaged",
        path, what, n, left < 0 ? 0 : left));
  std::string s(static_cast<std::size_t>(n), '\0');
  i.read(s.data(), static_cast<std::streamsize>(n));
  if (!i)
    throw ConfigError(fmt::format(
        "{}: the checkpoint ends inside its {}: the file is truncated or damaged", path, what));
  return s;
}

void get_floats(std::istream& i, float* p, int64_t n, const std::string& path, const char* what) {
  int64_t stored = -1;
  get(i, stored);
  if (!i)
    throw ConfigError(
        fmt::format("{}: the checkpoint ends before its {}: the file is truncated or "
                    "damaged",
                    path, what));
  if (stored != n)
    throw ConfigError(
        fmt::format("{}: the checkpoint's {} has {} values where this agent has {}: "
                    "it was written for other network sizes, by another version, "
                    "or is damaged",
                    path, what, stored, n));
  i.read(reinterpret_cast<char*>(p), static_cast<std::streamsize>(sizeof(float) * n));
  if (!i)
    throw ConfigError(
        fmt::format("{}: the checkpoint ends inside its {}: the file is truncated or "
                    "damaged",
                    path, what));
}

}  // namespace valverl
