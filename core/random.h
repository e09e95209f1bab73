// The project's one random generator: xoshiro256++ seeded through splitmix64.
//
// Written out rather than std::mt19937 + std::normal_distribution because the standard
// distributions are implementation-defined (a libstdc++ upgrade would change every figure),
// and because its whole state is five words that a checkpoint stores verbatim.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

namespace valverl {

class Rng {
 public:
  // Written to checkpoints byte for byte: the padding after has_spare is a named, zeroed
  // member, so a checkpoint holds no uninitialised bytes (valgrind saw them in writev) and the
  // same run writes the same file.
  struct State {
    std::array<uint64_t, 4> s{};
    double spare_normal = 0.0;
    bool has_spare = false;
    uint8_t reserved[7] = {};
  };
  static_assert(sizeof(State) == 48, "the checkpoint format holds the state as 48 bytes");

  explicit Rng(uint64_t seed = 0) { reseed(seed); }

  void reseed(uint64_t seed) {
    uint64_t x = seed;
    for (auto& w : state_.s) w = splitmix64(x);
    state_.has_spare = false;
  }

  // An independent generator for a named sub-stream (env, exploration, ...), so that
  // adding draws to one stream never shifts another.
  Rng split(uint64_t stream) const {
    Rng r;
    uint64_t x = state_.s[0] ^ (0x9e3779b97f4a7c15ULL * (stream + 1)) ^ state_.s[3];
    for (auto& w : r.state_.s) w = splitmix64(x);
    return r;
  }

  uint64_t next_u64() {
    auto& s = state_.s;
    const uint64_t result = rotl(s[0] + s[3], 23) + s[0];
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
  }

  // Uniform in [0, 1).
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n).
  uint64_t below(uint64_t n) { return static_cast<uint64_t>(uniform() * static_cast<double>(n)); }

  // Standard normal (Marsaglia's polar method; the second variate is kept for the next call).
  double normal() {
    if (state_.has_spare) {
      state_.has_spare = false;
      return state_.spare_normal;
    }
    double u, v, q;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      q = u * u + v * v;
    } while (q >= 1.0 || q == 0.0);
    const double f = std::sqrt(-2.0 * std::log(q) / q);
    state_.spare_normal = v * f;
    state_.has_spare = true;
    return u * f;
  }
  double normal(double mean, double std) { return mean + std * normal(); }

  const State& state() const { return state_; }
  void set_state(const State& s) { state_ = s; }

 private:
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static uint64_t splitmix64(uint64_t& x) {
    uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  State state_;
};

}  // namespace valverl
