// How an actor's squashed output a in [-1, 1]^|A| becomes a control u: the one hook a guided
// agent changes (PAG, section IV), shared by every base learner (TD3, SAC, CrossQ).
//
//   span (TD3, SAC):  u_k = u_min,k + (a_k + 1) |U_k| / 2, channel by channel (EnvSpec::actions)
//   guided (PAG):     u_k = clamp_U_k(guide_k(x) + (1 - beta) phi |U_k| / 2 a_k)
//
// Exploration and target-smoothing noise live in a-space, so they scale with the range the
// agent searches (`search_half_width`, in control units), channel by channel.
//
// No LibTorch here: the autograd path builds u as u.detach() + du_da * (a - a.detach()),
// which has the map's value and its derivative du/da exactly.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "core/env.h"

namespace valverl {

class ControlMap {
 public:
  virtual ~ControlMap() = default;
  // The input channels it maps (each channel's map is its own: du/da is diagonal).
  virtual int channels() const { return 1; }
  // n rows: observations x (spec().observation_size() floats each) and outputs a (channels()
  // floats each); writes u and, if not null, du/da (channels() floats a row each).
  virtual void to_control(const float* x, const float* a, int n, float* u, float* du_da) const = 0;
  // One observation in double precision (acting): a holds channels() entries.
  virtual void to_control(const Observation& x, const double* a, Action& u) const = 0;
  // The single-channel form: channel 0's control for a.
  double to_control(const Observation& x, double a) const {
    Action u;
    to_control(x, &a, u);
    return u[0];
  }
  // Half-width of the searched range of a channel in control units.
  virtual double search_half_width(int channel = 0) const = 0;
  virtual std::string describe() const = 0;
  // The learner's env-step count after each observed transition (and after a checkpoint is
  // loaded): what a ramped map (PAG's beta) follows.
  virtual void on_env_step(int64_t env_steps) {}
};

// PAG's critic target mixing (agents/guided.h): for n next observations x', the confidence
// lambda(x') in [0, 1] and the guide's control u_g(x') (every channel: the map's channels()
// floats a row). A base learner given one bootstraps
// from lambda Q'(x', u_g') + (1 - lambda) Q'(x', u'), u' its own next control.
using TargetMix = std::function<void(const float* next_x, int n, float* lambda, float* u_guide)>;

// The ranges of an env's input channels, in the order of an Action's entries.
inline std::vector<ControlRange> action_ranges(const EnvSpec& spec) {
  if (spec.actions.empty()) return {spec.control};
  std::vector<ControlRange> r;
  for (const auto& ch : spec.actions) r.push_back(ch.range);
  return r;
}

// The whole range of every channel: u_k = u_min,k + (a_k + 1) |U_k| / 2.
class SpanMap : public ControlMap {
 public:
  explicit SpanMap(const ControlRange& range) : ranges_{range} {}
  explicit SpanMap(std::vector<ControlRange> ranges) : ranges_(std::move(ranges)) {}
  using ControlMap::to_control;
  int channels() const override { return static_cast<int>(ranges_.size()); }
  void to_control(const float*, const float* a, int n, float* u, float* du_da) const override {
    const int m = channels();
    for (int k = 0; k < m; ++k) {
      const float lo = static_cast<float>(ranges_[k].min),
                  half = static_cast<float>(0.5 * ranges_[k].width());
      for (int i = 0; i < n; ++i) {
        u[m * i + k] = lo + (a[m * i + k] + 1.0f) * half;
        if (du_da) du_da[m * i + k] = half;
      }
    }
  }
  void to_control(const Observation&, const double* a, Action& u) const override {
    u.resize(channels());
    for (int k = 0; k < channels(); ++k)
      u[k] = ranges_[k].min + (a[k] + 1.0) * 0.5 * ranges_[k].width();
  }
  double search_half_width(int channel = 0) const override {
    return 0.5 * ranges_[channel].width();
  }
  std::string describe() const override { return "span"; }

 private:
  std::vector<ControlRange> ranges_;
};

}  // namespace valverl
