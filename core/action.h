// An action: one control per input channel of the plant (EnvSpec::actions names them), held
// inline so that acting and stepping allocate nothing, whatever the number of channels.
//
//   Action u = 0.3;              // a single-input plant (the valve's PWM duty)
//   Action v = {0.3, 0.1};       // two inputs
//   env.step(v); v[1]; v.size();
//
// At most kMaxActionSize channels: an env declaring more is refused where its spec is built
// (check_action_channels), so no caller ever meets a larger one.
#pragma once

#include <algorithm>
#include <cstddef>
#include <initializer_list>
#include <iosfwd>
#include <stdexcept>
#include <string>

namespace valverl {

// The most input channels an env may declare.
constexpr int kMaxActionSize = 8;

class Action {
 public:
  Action() = default;
  // One channel: a single-input plant's control (implicit, so that `env.step(0.3)` reads as
  // the single-input case it is).
  Action(double u) : size_(1) { v_[0] = u; }  // NOLINT(google-explicit-constructor)
  Action(std::initializer_list<double> u) { assign(u.begin(), u.end()); }
  // `n` channels, each `value`.
  static Action filled(int n, double value) {
    Action a;
    a.resize(n);
    std::fill(a.v_, a.v_ + n, value);
    return a;
  }
  template <class It>
  void assign(It first, It last) {
    const auto n = std::distance(first, last);
    check(static_cast<long>(n));
    size_ = static_cast<int>(n);
    std::copy(first, last, v_);
  }
  void resize(int n) {
    check(n);
    for (int k = size_; k < n; ++k) v_[k] = 0.0;
    size_ = n;
  }

  int size() const { return size_; }
  bool empty() const { return size_ == 0; }
  double& operator[](int k) { return v_[k]; }
  double operator[](int k) const { return v_[k]; }
  double* data() { return v_; }
  const double* data() const { return v_; }
  double* begin() { return v_; }
  double* end() { return v_ + size_; }
  const double* begin() const { return v_; }
  const double* end() const { return v_ + size_; }

  friend bool operator==(const Action& a, const Action& b) {
    return a.size_ == b.size_ && std::equal(a.begin(), a.end(), b.begin());
  }
  friend bool operator!=(const Action& a, const Action& b) { return !(a == b); }
  // {u0, u1, ...} (test messages, logs).
  friend std::ostream& operator<<(std::ostream& o, const Action& a);

 private:
  static void check(long n) {
    if (n < 0 || n > kMaxActionSize)
      throw std::invalid_argument("an action of " + std::to_string(n) +
                                  " channels; valverl takes at most " +
                                  std::to_string(kMaxActionSize));
  }
  double v_[kMaxActionSize] = {};
  int size_ = 0;
};

}  // namespace valverl
