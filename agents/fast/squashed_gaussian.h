// The squashed-Gaussian actor's update on the native kernels, shared by SAC's and CrossQ's
// fast paths (agents/sac_fast.cpp, agents/crossq_fast.cpp): the actor's loss over the twin
// critics, its gradient back through the squash, and the temperature's gradient (Haarnoja et
// al. 2018, eqs. 7 and 18 with the reparameterisation a = tanh(mu + sigma eps)).
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

#include "agents/fast/simd.h"

namespace valverl {

// L = mean_i [max(Q1, Q2)_i + alpha log pi_i]; dL/dQ_k into g1, g2: to the larger twin, half
// to each on a tie (as torch::max's backward). Returns L.
inline double max_twin_actor_loss(const float* q1, const float* q2, const float* log_prob,
                                  float alpha, int n, float* g1, float* g2) {
  const float inv_n = 1.0f / n;
  double loss = 0.0;
  for (int i = 0; i < n; ++i) {
    loss += double{std::max(q1[i], q2[i]) + alpha * log_prob[i]};
    g1[i] = q1[i] > q2[i] ? inv_n : q1[i] == q2[i] ? 0.5f * inv_n : 0.0f;
    g2[i] = q2[i] > q1[i] ? inv_n : q1[i] == q2[i] ? 0.5f * inv_n : 0.0f;
  }
  return loss / n;
}

// Back through the squash to the actor's (mu, s) output rows, eps fixed:
//   dz = dL/da (1 - a^2) + alpha/n d log pi/dz,  d log pi/dz = 2 tanh z = 2 a
//   dmu = dz,  d log sigma = dz sigma eps - alpha/n,  ds = d log sigma (hi - lo)/2 (1 - t^2)
// du1, du2: each critic's dL/du, row i's at [du_stride i] (an input gradient's control column,
// or one float a row); du_da: the control map's du/da; a, sigma, t: the squash's outputs (t =
// tanh of s).
inline void squash_backward(int n, int du_stride, const float* du1, const float* du2,
                            const float* du_da, const float* a_rows, const float* sigma,
                            const float* eps, const float* t, float alpha, float* gout) {
  const float alpha_n = alpha * (1.0f / n);
  for (int i = 0; i < n; ++i) {
    const int k = du_stride * i;
    const float a = a_rows[i], da = (du1[k] + du2[k]) * du_da[i];
    const float dz = da * (1.0f - a * a) + alpha_n * 2.0f * a;
    const float dlog_std = dz * sigma[i] * eps[i] - alpha_n;
    gout[2 * i] = dz;
    gout[2 * i + 1] = dlog_std * simd::kSquashHalfRange * (1.0f - t[i] * t[i]);
  }
}

// Of m > 1 channels a row. The actor's rows are [mu_1 .. mu_m, s_1 .. s_m] (the autograd
// path's layout, agents/autograd.cpp); mu, s, eps, a, sigma, t are n x m row-major, and the
// channels are independent: log pi of a row is the sum of its channels'.
inline void split_actor_rows(const float* out, int n, int m, float* mu, float* s) {
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < m; ++k) {
      mu[m * i + k] = out[2 * m * i + k];
      s[m * i + k] = out[2 * m * i + m + k];
    }
}
inline void sum_channels(const float* lp, int n, int m, float* log_prob) {
  for (int i = 0; i < n; ++i) {
    float sum = 0.0f;
    for (int k = 0; k < m; ++k) sum += lp[m * i + k];
    log_prob[i] = sum;
  }
}
// The squashed Gaussian of an actor's n output rows of m channels, eps given (a and log pi a
// row), keeping what the backward reads (t = tanh s, sigma) until the next call.
struct SquashedGaussian {
  std::vector<float> mu, s, t, sigma, lp;  // lp: each channel's log pi (m > 1)
  void operator()(const float* out, int n, int m, const float* eps, float* a, float* log_prob) {
    if (m > 1) {  // every channel's squash, then a row's log pi as their sum
      for (auto* v : {&mu, &s, &t, &sigma, &lp}) v->resize(static_cast<std::size_t>(n) * m);
      split_actor_rows(out, n, m, mu.data(), s.data());
      simd::kernels().squash(n * m, mu.data(), s.data(), eps, t.data(), sigma.data(), a, lp.data());
      sum_channels(lp.data(), n, m, log_prob);
      return;
    }
    for (auto* v : {&mu, &s, &t, &sigma}) v->resize(n);
    for (int i = 0; i < n; ++i) {
      mu[i] = out[2 * i];
      s[i] = out[2 * i + 1];
    }
    simd::kernels().squash(n, mu.data(), s.data(), eps, t.data(), sigma.data(), a, log_prob);
  }
  // Back through the last call's squash to the actor's rows (squash_backward, per channel).
  void backward(int n, int m, const float* du1, const float* du2, const float* du_da,
                const float* a, const float* eps, float alpha, float* gout) const;
};
// squash_backward channel by channel: log pi is a sum over the channels, so each channel's
// terms are the one-channel ones. du1, du2, du_da: n x m; gout: the actor's rows (2m a row).
inline void squash_backward_channels(int n, int m, const float* du1, const float* du2,
                                     const float* du_da, const float* a_rows, const float* sigma,
                                     const float* eps, const float* t, float alpha, float* gout) {
  const float alpha_n = alpha * (1.0f / n);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < m; ++k) {
      const int e = m * i + k;
      const float a = a_rows[e], da = (du1[e] + du2[e]) * du_da[e];
      const float dz = da * (1.0f - a * a) + alpha_n * 2.0f * a;
      const float dlog_std = dz * sigma[e] * eps[e] - alpha_n;
      gout[2 * m * i + k] = dz;
      gout[2 * m * i + m + k] = dlog_std * simd::kSquashHalfRange * (1.0f - t[e] * t[e]);
    }
}

inline void SquashedGaussian::backward(int n, int m, const float* du1, const float* du2,
                                       const float* du_da, const float* a, const float* eps,
                                       float alpha, float* gout) const {
  if (m > 1)
    squash_backward_channels(n, m, du1, du2, du_da, a, sigma.data(), eps, t.data(), alpha, gout);
  else
    squash_backward(n, 1, du1, du2, du_da, a, sigma.data(), eps, t.data(), alpha, gout);
}

// d/d log alpha of mean_i -alpha (log pi_i + H) = -alpha mean_i (log pi_i + H).
inline float temperature_grad(float alpha, const float* log_prob, int n, double target_entropy) {
  const float h = static_cast<float>(target_entropy);
  float sum = 0.0f;
  for (int i = 0; i < n; ++i) sum += log_prob[i] + h;
  return -alpha * (sum / n);
}

}  // namespace valverl
