#include "agents/replay_buffer.h"

#include <algorithm>
#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>

namespace valverl {

ReplayBuffer::ReplayBuffer(int64_t capacity, int obs_size)
    : capacity_(capacity),
      obs_(obs_size),
      x_(obs_ * capacity),
      u_(capacity),
      cost_(capacity),
      next_x_(obs_ * capacity),
      terminated_(capacity),
      truncated_(capacity) {
  if (capacity <= 0) throw std::invalid_argument("ReplayBuffer: capacity must be positive");
  if (obs_size <= 0) throw std::invalid_argument("ReplayBuffer: observation size must be positive");
}

void ReplayBuffer::add(const Transition& t) {
  const int64_t i = next_;
  if (static_cast<int>(t.x.size()) != obs_ || static_cast<int>(t.next_x.size()) != obs_)
    throw std::invalid_argument("ReplayBuffer: a transition's observation has " +
                                std::to_string(t.x.size()) + " entries, the buffer " +
                                std::to_string(obs_));
  for (int k = 0; k < obs_; ++k) {
    x_[obs_ * i + k] = static_cast<float>(t.x[k]);
    next_x_[obs_ * i + k] = static_cast<float>(t.next_x[k]);
  }
  u_[i] = static_cast<float>(t.u);
  cost_[i] = static_cast<float>(t.cost);
  terminated_[i] = t.terminated;
  truncated_[i] = t.truncated;
  next_ = (next_ + 1) % capacity_;
  if (size_ < capacity_) ++size_;
}

void ReplayBuffer::sample(Rng& rng, const BatchView& b) const {
  // In chunks: the chunk's indices drawn first (the draws in the order of before, nothing
  // else reads the generator), their rows prefetched, then copied. A 1M-capacity buffer is
  // 13 MB of arrays: random rows miss the cache, and their misses now overlap.
  constexpr int kChunk = 32;
  int64_t idx[kChunk];
  for (int k0 = 0; k0 < b.n; k0 += kChunk) {
    const int kn = std::min(kChunk, b.n - k0);
    for (int c = 0; c < kn; ++c) {
      const int64_t i = static_cast<int64_t>(rng.below(static_cast<uint64_t>(size_)));
      idx[c] = i;
      __builtin_prefetch(&x_[obs_ * i]);
      __builtin_prefetch(&next_x_[obs_ * i]);
      __builtin_prefetch(&u_[i]);
      __builtin_prefetch(&cost_[i]);
      __builtin_prefetch(&terminated_[i]);
    }
    for (int c = 0; c < kn; ++c) {
      const int64_t i = idx[c];
      const int k = k0 + c;
      // Element by element: a memcpy call per row of 4 floats cost more than the copy.
      for (int j = 0; j < obs_; ++j) {
        b.x[obs_ * k + j] = x_[obs_ * i + j];
        b.next_x[obs_ * k + j] = next_x_[obs_ * i + j];
      }
      b.u[k] = u_[i];
      b.cost[k] = cost_[i];
      b.not_terminal[k] = terminated_[i] ? 0.0f : 1.0f;
    }
  }
}

Transition ReplayBuffer::at(int64_t k) const {
  const int64_t i = size_ < capacity_ ? k : (next_ + k) % capacity_;
  Transition t;
  t.x.assign(&x_[obs_ * i], &x_[obs_ * i] + obs_);
  t.next_x.assign(&next_x_[obs_ * i], &next_x_[obs_ * i] + obs_);
  t.u = u_[i];
  t.cost = cost_[i];
  t.terminated = terminated_[i];
  t.truncated = truncated_[i];
  return t;
}

namespace {
template <class T>
void write_vec(std::ostream& out, const std::vector<T>& v, int64_t n) {
  out.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(sizeof(T) * n));
}
template <class T>
void read_vec(std::istream& in, std::vector<T>& v, int64_t n) {
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(sizeof(T) * n));
}
}  // namespace

// Only the filled part is written: a 1M-transition buffer after 10k steps stays small.
void ReplayBuffer::save(std::ostream& out) const {
  const int64_t header[3] = {capacity_, size_, next_};
  out.write(reinterpret_cast<const char*>(header), sizeof(header));
  write_vec(out, x_, obs_ * size_);
  write_vec(out, u_, size_);
  write_vec(out, cost_, size_);
  write_vec(out, next_x_, obs_ * size_);
  write_vec(out, terminated_, size_);
  write_vec(out, truncated_, size_);
}

void ReplayBuffer::load(std::istream& in) {
  int64_t header[3] = {0, 0, 0};
  in.read(reinterpret_cast<char*>(header), sizeof(header));
  if (!in || header[0] != capacity_ || header[1] < 0 || header[1] > capacity_)
    throw std::runtime_error("replay buffer checkpoint does not match (capacity " +
                             std::to_string(header[0]) + " vs " + std::to_string(capacity_) + ")");
  size_ = header[1];
  next_ = header[2];
  read_vec(in, x_, obs_ * size_);
  read_vec(in, u_, size_);
  read_vec(in, cost_, size_);
  read_vec(in, next_x_, obs_ * size_);
  read_vec(in, terminated_, size_);
  read_vec(in, truncated_, size_);
  if (!in) throw std::runtime_error("replay buffer checkpoint is truncated");
}

}  // namespace valverl
