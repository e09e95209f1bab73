#include "agents/replay_buffer.h"

#include <algorithm>
#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>

namespace valverl {

ReplayBuffer::ReplayBuffer(int64_t capacity, int obs_size, int action_size)
    : capacity_(capacity),
      obs_(obs_size),
      na_(action_size),
      row_(2 * obs_size + action_size + 2),
      rows_(capacity > 0 && obs_size > 0 ? row_ * capacity : 0),
      terminated_(capacity > 0 ? capacity : 0),
      truncated_(capacity > 0 ? capacity : 0) {
  if (capacity <= 0) throw std::invalid_argument("ReplayBuffer: capacity must be positive");
  if (obs_size <= 0) throw std::invalid_argument("ReplayBuffer: observation size must be positive");
  if (action_size <= 0 || action_size > kMaxActionSize)
    throw std::invalid_argument("ReplayBuffer: action size must be in [1, " +
                                std::to_string(kMaxActionSize) + "]");
}

void ReplayBuffer::add(const Transition& t) {
  const int64_t i = next_;
  if (static_cast<int>(t.x.size()) != obs_ || static_cast<int>(t.next_x.size()) != obs_)
    throw std::invalid_argument("ReplayBuffer: a transition's observation has " +
                                std::to_string(t.x.size()) + " entries, the buffer " +
                                std::to_string(obs_));
  if (t.u.size() != na_)
    throw std::invalid_argument("ReplayBuffer: a transition's control has " +
                                std::to_string(t.u.size()) + " channels, the buffer " +
                                std::to_string(na_));
  float* r = row(i);
  for (int k = 0; k < obs_; ++k) {
    r[k] = static_cast<float>(t.x[k]);
    r[obs_ + k] = static_cast<float>(t.next_x[k]);
  }
  for (int k = 0; k < na_; ++k) r[2 * obs_ + k] = static_cast<float>(t.u[k]);
  r[2 * obs_ + na_] = static_cast<float>(t.cost);
  r[2 * obs_ + na_ + 1] = t.terminated ? 0.0f : 1.0f;
  terminated_[i] = t.terminated;
  truncated_[i] = t.truncated;
  next_ = (next_ + 1) % capacity_;
  if (size_ < capacity_) ++size_;
}

void ReplayBuffer::sample(Rng& rng, const BatchView& b) const {
  // In chunks: the chunk's indices drawn first (in index order, one draw a row; nothing
  // else reads the generator), their rows prefetched, then copied, so that the misses of a
  // buffer larger than the cache overlap.
  constexpr int kChunk = 32;
  int64_t idx[kChunk];
  for (int k0 = 0; k0 < b.n; k0 += kChunk) {
    const int kn = std::min(kChunk, b.n - k0);
    for (int c = 0; c < kn; ++c) {
      idx[c] = static_cast<int64_t>(rng.below(static_cast<uint64_t>(size_)));
      const float* r = row(idx[c]);
      __builtin_prefetch(r);
      __builtin_prefetch(r + row_ - 1);  // the row's last line, if it spans two
    }
    for (int c = 0; c < kn; ++c) {
      const float* r = row(idx[c]);
      const int k = k0 + c;
      // Element by element: a memcpy call per row of 4 floats cost more than the copy.
      for (int j = 0; j < obs_; ++j) {
        b.x[obs_ * k + j] = r[j];
        b.next_x[obs_ * k + j] = r[obs_ + j];
      }
      for (int j = 0; j < na_; ++j) b.u[na_ * k + j] = r[2 * obs_ + j];
      b.cost[k] = r[2 * obs_ + na_];
      b.not_terminal[k] = r[2 * obs_ + na_ + 1];
    }
  }
}

Transition ReplayBuffer::at(int64_t k) const {
  const int64_t i = size_ < capacity_ ? k : (next_ + k) % capacity_;
  const float* r = row(i);
  Transition t;
  t.x.assign(r, r + obs_);
  t.next_x.assign(r + obs_, r + 2 * obs_);
  t.u.resize(na_);
  for (int k = 0; k < na_; ++k) t.u[k] = static_cast<double>(r[2 * obs_ + k]);
  t.cost = r[2 * obs_ + na_];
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

// The checkpoint is one array per field (x, u (n x action size), cost, next_x, terminated,
// truncated), the
// layout of TD3's format-version-0 checkpoints too, so those load; only the filled part is written:
// a 1M-transition buffer after 10k steps stays small.
void ReplayBuffer::save(std::ostream& out) const {
  const int64_t header[3] = {capacity_, size_, next_};
  out.write(reinterpret_cast<const char*>(header), sizeof(header));
  // Field f (offset in a row, width) of the first size_ rows, as one array.
  auto field = [&](int offset, int width) {
    std::vector<float> v(static_cast<std::size_t>(width * size_));
    for (int64_t i = 0; i < size_; ++i)
      for (int k = 0; k < width; ++k) v[width * i + k] = row(i)[offset + k];
    write_vec(out, v, width * size_);
  };
  field(0, obs_);
  field(2 * obs_, na_);
  field(2 * obs_ + na_, 1);
  field(obs_, obs_);
  write_vec(out, terminated_, size_);
  write_vec(out, truncated_, size_);
}

void ReplayBuffer::load(std::istream& in) {
  int64_t header[3] = {0, 0, 0};
  in.read(reinterpret_cast<char*>(header), sizeof(header));
  if (!in || header[0] != capacity_ || header[1] < 0 || header[1] > capacity_)
    throw std::runtime_error("replay buffer checkpoint does not match (capacity " +
                             std::to_string(header[0]) + " vs " + std::to_string(capacity_) + ")");
  // The next slot is written by add(): outside [0, capacity) it would write past the buffer.
  if (header[2] < 0 || header[2] >= capacity_ || (header[1] < capacity_ && header[2] != header[1]))
    throw std::runtime_error("replay buffer checkpoint is damaged (next slot " +
                             std::to_string(header[2]) + " of " + std::to_string(header[1]) +
                             " stored, capacity " + std::to_string(capacity_) + ")");
  size_ = header[1];
  next_ = header[2];
  auto field = [&](int offset, int width) {
    std::vector<float> v(static_cast<std::size_t>(width * size_));
    read_vec(in, v, width * size_);
    for (int64_t i = 0; i < size_; ++i)
      for (int k = 0; k < width; ++k) row(i)[offset + k] = v[width * i + k];
  };
  field(0, obs_);
  field(2 * obs_, na_);
  field(2 * obs_ + na_, 1);
  field(obs_, obs_);
  read_vec(in, terminated_, size_);
  read_vec(in, truncated_, size_);
  if (!in) throw std::runtime_error("replay buffer checkpoint is truncated");
  for (int64_t i = 0; i < size_; ++i) row(i)[2 * obs_ + na_ + 1] = terminated_[i] ? 0.0f : 1.0f;
}

}  // namespace valverl
