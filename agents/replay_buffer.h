// A ring buffer of transitions in preallocated storage, one row of floats per transition
// (x, next_x, u (one float per action channel), cost, not_terminal): a sampled transition is one or
// two cache lines, where an array per field made it five misses in a buffer larger than the cache.
//
// sample() gathers a batch into caller-owned contiguous arrays (row-major float32, the
// layout the networks consume), so a gradient step allocates nothing. `terminated` is kept
// apart from `truncated`: only a true terminal stops bootstrapping (the paper's 100-step
// episodes are time limits, section II-C).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <vector>

#include "core/agent.h"
#include "core/random.h"

namespace valverl {

// A sampled batch: views into storage owned by the caller (see ReplayBuffer::Batch).
struct BatchView {
  int n = 0;
  int obs_size = 0;               // observation entries per row
  float* x = nullptr;             // n x obs_size
  int action_size = 1;            // control entries per row
  float* u = nullptr;             // n x action_size
  float* cost = nullptr;          // n
  float* next_x = nullptr;        // n x obs_size
  float* not_terminal = nullptr;  // n: 0 for a true terminal, 1 otherwise (incl. truncated)
};

class ReplayBuffer {
 public:
  ReplayBuffer(int64_t capacity, int obs_size, int action_size = 1);

  void add(const Transition& t);
  int64_t size() const { return size_; }
  int64_t capacity() const { return capacity_; }
  int obs_size() const { return obs_; }
  int action_size() const { return na_; }

  // Owns the arrays of one batch; allocate once, sample into it every step.
  struct Batch {
    Batch(int n, int obs_size, int action_size = 1)
        : x(obs_size * n),
          u(action_size * n),
          cost(n),
          next_x(obs_size * n),
          not_terminal(n),
          n_(n),
          obs_(obs_size),
          na_(action_size) {}
    BatchView view() {
      return {n_, obs_, x.data(), na_, u.data(), cost.data(), next_x.data(), not_terminal.data()};
    }
    std::vector<float> x, u, cost, next_x, not_terminal;

   private:
    int n_, obs_, na_;
  };

  // Uniform sampling with replacement (as TD3 and SB3 do). Requires size() > 0.
  void sample(Rng& rng, const BatchView& out) const;

  // Transition i in insertion order of the live window (tests).
  Transition at(int64_t i) const;

  void save(std::ostream& out) const;
  void load(std::istream& in);  // capacity must match

 private:
  int64_t capacity_;
  int obs_;  // observation entries per transition
  int na_;   // control entries per transition
  int64_t size_ = 0;
  int64_t next_ = 0;
  int row_;  // floats per row: x (obs_), next_x (obs_), u (na_), cost, not_terminal
  std::vector<float> rows_;
  std::vector<uint8_t> terminated_, truncated_;
  const float* row(int64_t i) const { return &rows_[static_cast<std::size_t>(row_ * i)]; }
  float* row(int64_t i) { return &rows_[static_cast<std::size_t>(row_ * i)]; }
};

}  // namespace valverl
