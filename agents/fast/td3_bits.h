// A few TD3 updates on the native kernels alone (agents/fast/: no LibTorch, no BLAS), as the
// fast path runs them (agents/td3_fast.cpp: target policy smoothing, clipped double-Q on
// costs, the twin critics' Adam step, the delayed actor step through Q1, Polyak), from weights
// and a batch drawn by a fixed integer generator; and SAC's squash and the vector tanh. The
// report gives every float's bits (as FNV-1a hashes and hex floats), so two builds (x86 and
// AArch64 under qemu: tests/agents/test_aarch64_fast.cpp) agree only if they compute the same
// bits; then the same TD3 updates on two control channels. Included by benchmarks/td3_bits.cpp
// (the cross-built driver) and that test.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "agents/fast/mlp_kernel.h"
#include "agents/fast/simd.h"

namespace valverl::td3_bits {

// splitmix64: the same numbers on every machine.
struct Draw {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  float uniform(float lo, float hi) {  // 24 random bits: exact in float
    return lo + (hi - lo) * (static_cast<float>(next() >> 40) * (1.0f / 16777216.0f));
  }
};

inline uint64_t fnv(const float* p, std::size_t n, uint64_t h = 0xcbf29ce484222325ULL) {
  for (std::size_t i = 0; i < n; ++i) {
    uint32_t b;
    std::memcpy(&b, p + i, 4);
    for (int k = 0; k < 4; ++k) h = (h ^ ((b >> (8 * k)) & 0xff)) * 0x100000001b3ULL;
  }
  return h;
}

// Weights as LibTorch's default Linear init draws them: uniform in +-1/sqrt(in).
inline std::vector<float> init(const std::vector<int>& sizes, Draw& d) {
  std::vector<float> p;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) {
    const float b = 1.0f / std::sqrt(static_cast<float>(sizes[l]));
    for (int k = 0; k < sizes[l] * sizes[l + 1] + sizes[l + 1]; ++k) p.push_back(d.uniform(-b, b));
  }
  return p;
}

// `updates` TD3 updates on `m` control channels (the valve's, and for m = 2 a second on
// [0, 1]): the actor's m outputs, the critics' obs + m inputs, dQ/du's m columns, as
// agents/td3_fast.cpp sizes them from the spec; the weights and batches from `d`.
inline std::string td3_updates(int m, Draw& d) {
  const int obs = 4, n = 64, updates = 6;
  const std::vector<int> hidden{64, 64};
  const float lo[2] = {0.0f, 0.0f}, half[2] = {0.4f, 0.5f}, gamma = 0.99f, tau = 0.005f;
  MlpKernel actor(obs, hidden, m, true, Gemm::native),
      critic(obs + m, hidden, 1, false, Gemm::native);
  std::vector<float> pa = init({obs, 64, 64, m}, d), pc = init({obs + m, 64, 64, 1}, d);
  const std::vector<float> pc2 = init({obs + m, 64, 64, 1}, d);
  pc.insert(pc.end(), pc2.begin(), pc2.end());  // q1 then q2
  const int64_t half_c = critic.num_params();
  std::vector<float> pa_t = pa, pc_t = pc, ga(pa.size()), gc(pc.size());
  FlatAdam adam_a(actor.num_params(), 1e-3), adam_c(2 * half_c, 1e-3);
  MlpKernel::Work aw = actor.make_work(n), c1 = critic.make_work(n), c2 = critic.make_work(n);
  std::vector<float> x(n * obs), nx(n * obs), u(n * m), cost(n), nt(n), y(n), a(n * m), un(n * m);
  std::string out;
  char line[256];
  auto critics = [&](const float* params, const float* xs, const float* us) {
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k < obs; ++k) c1.act[0][i * (obs + m) + k] = xs[i * obs + k];
      for (int k = 0; k < m; ++k) c1.act[0][i * (obs + m) + obs + k] = us[i * m + k];
    }
    c2.act[0] = c1.act[0];
    critic.forward(params, c1);
    critic.forward(params + half_c, c2);
  };
  for (int step = 1; step <= updates; ++step) {
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k < obs; ++k)
        x[i * obs + k] = d.uniform(0, 1), nx[i * obs + k] = d.uniform(0, 1);
      for (int k = 0; k < m; ++k) u[i * m + k] = d.uniform(0, 2.0f * half[k]);
      cost[i] = std::abs(x[i * obs + 2] - x[i * obs]);
      nt[i] = d.next() % 10 == 0 ? 0.0f : 1.0f;
    }
    // y = c + gamma (1 - d) max(Q1', Q2')(x', u(clip(pi'(x') + clip(eps))))
    std::copy(nx.begin(), nx.end(), aw.act[0].begin());
    actor.forward(pa_t.data(), aw);
    for (int i = 0; i < n * m; ++i) {
      const float eps = std::clamp(d.uniform(-0.6f, 0.6f), -0.5f, 0.5f);
      a[i] = std::clamp(aw.act.back()[i] + eps, -1.0f, 1.0f);
      un[i] = lo[i % m] + (a[i] + 1.0f) * half[i % m];
    }
    critics(pc_t.data(), nx.data(), un.data());
    for (int i = 0; i < n; ++i)
      y[i] = cost[i] + gamma * nt[i] * std::max(c1.act.back()[i], c2.act.back()[i]);
    // Critic step.
    critics(pc.data(), x.data(), u.data());
    double loss = 0.0;
    for (int i = 0; i < n; ++i) {
      const float e1 = c1.act.back()[i] - y[i], e2 = c2.act.back()[i] - y[i];
      loss += double{e1} * e1 + double{e2} * e2;
      c1.grad.back()[i] = 2.0f * e1 / n;
      c2.grad.back()[i] = 2.0f * e2 / n;
    }
    critic.backward(pc.data(), c1, gc.data());
    critic.backward(pc.data() + half_c, c2, gc.data() + half_c);
    adam_c.step(pc.data(), gc.data());
    double actor_loss = 0.0;
    if (step % 2 == 0) {  // delayed actor step through Q1, then Polyak
      std::copy(x.begin(), x.end(), aw.act[0].begin());
      actor.forward(pa.data(), aw);
      for (int i = 0; i < n * m; ++i) un[i] = lo[i % m] + (aw.act.back()[i] + 1.0f) * half[i % m];
      critics(pc.data(), x.data(), un.data());
      for (int i = 0; i < n; ++i) {
        actor_loss += c1.act.back()[i];
        c1.grad.back()[i] = 1.0f / n;
      }
      c1.input_grad = true;
      c1.input_grad_from = obs;
      critic.backward(pc.data(), c1, nullptr);
      c1.input_grad = false;
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < m; ++k)
          aw.grad.back()[i * m + k] = c1.grad[0][(obs + m) * i + obs + k] * half[k];
      actor.backward(pa.data(), aw, ga.data());
      adam_a.step(pa.data(), ga.data());
      simd::kernels().polyak(static_cast<int64_t>(pa_t.size()), pa_t.data(), pa.data(), 1 - tau,
                             tau);
      simd::kernels().polyak(static_cast<int64_t>(pc_t.size()), pc_t.data(), pc.data(), 1 - tau,
                             tau);
    }
    uint64_t h = fnv(pa.data(), pa.size());
    for (const auto* v : {&pc, &pa_t, &pc_t, &adam_a.m, &adam_a.v, &adam_c.m, &adam_c.v})
      h = fnv(v->data(), v->size(), h);
    std::snprintf(line, sizeof line, "update %d: critic loss %a, actor loss %a, state %016llx\n",
                  step, loss / n, actor_loss / n, static_cast<unsigned long long>(h));
    out += line;
  }
  return out;
}

inline std::string report() {
  Draw d{42};
  std::string out = td3_updates(1, d);
  char line[256];
  // SAC's squash and the vector tanh on rows across their range.
  const int m = 1001;
  std::vector<float> mu(m), s(m), eps(m), t(m), sd(m), sa(m), lp(m), th(m);
  for (int i = 0; i < m; ++i) {
    mu[i] = d.uniform(-8, 8);
    s[i] = d.uniform(-8, 8);
    eps[i] = d.uniform(-4, 4);
  }
  simd::kernels().squash(m, mu.data(), s.data(), eps.data(), t.data(), sd.data(), sa.data(),
                         lp.data());
  simd::kernels().tanh(m, mu.data(), th.data());
  std::snprintf(
      line, sizeof line, "squash %016llx, tanh %016llx, log pi[0] %a\n",
      static_cast<unsigned long long>(fnv(lp.data(), m, fnv(sa.data(), m, fnv(sd.data(), m)))),
      static_cast<unsigned long long>(fnv(th.data(), m)), lp[0]);
  out += line;
  Draw d2{43};
  out += "two channels\n" + td3_updates(2, d2);
  return out;
}

}  // namespace valverl::td3_bits
