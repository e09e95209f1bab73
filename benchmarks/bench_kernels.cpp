// The native kernels (agents/fast/simd.h) on the shapes one TD3 step runs (batch 256, 2 x 64
// networks, valve observation 4 + control): time per call and FLOP per CPU second, for the
// instruction set this CPU picks (VALVERL_ISA=avx2|plain forces another).
//   build/benchmarks/bench_kernels [--benchmark_repetitions=5]
// What one step calls, per critic step: 6 forwards (target actor, 2 target critics, 2
// critics; the hidden layer's product with its dot products), 2 critic backwards (dW, dx
// with the ReLU's backward); per actor step (every second step) 2 forwards, 3 backward products.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "agents/fast/simd.h"
#include "agents/replay_buffer.h"
#include "core/random.h"

namespace {

using valverl::Rng;
namespace simd = valverl::simd;

constexpr int kBatch = 256, kHidden = 64;

std::vector<float> normals(int n, uint64_t seed) {
  Rng rng(seed);
  std::vector<float> v(n);
  for (auto& x : v) x = static_cast<float>(rng.normal());
  return v;
}

// v (rows of `cols`) with about `fraction` of its columns zero in every row: the units of a
// ReLU layer that are dead for the whole batch (sparse_a's case).
std::vector<float> dead_units(std::vector<float> v, int cols, double fraction, uint64_t seed) {
  Rng rng(seed);
  std::vector<bool> dead(cols);
  for (int j = 0; j < cols; ++j) dead[j] = rng.uniform() < fraction;
  for (std::size_t i = 0; i < v.size(); ++i)
    if (dead[i % cols]) v[i] = 0.0f;
  return v;
}

void report(benchmark::State& state, double multiply_adds) {
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * multiply_adds * state.iterations() / 1e9,
                                                 benchmark::Counter::kIsRate);
}

// y = relu(x W^T + b): the hidden layer's forward (in = 64), or the first layer's (in = 5).
void Forward(benchmark::State& state) {
  const int in = static_cast<int>(state.range(0));
  const auto x = normals(kBatch * in, 1), wt = normals(in * kHidden, 2), b = normals(kHidden, 3);
  std::vector<float> y(kBatch * kHidden);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.gemm(kBatch, kHidden, in, x.data(), in, 1, wt.data(), kHidden, y.data(), kHidden, b.data(),
           true, false);
    benchmark::DoNotOptimize(y.data());
  }
  report(state, 1.0 * kBatch * in * kHidden);
}
BENCHMARK(Forward)->Arg(64)->Arg(5);

// The last hidden layer and the one-output layer after it (Q): gemm_dot + lane_tree. The
// argument: the percentage of x's units that are dead (zero in every row), skipped by
// sparse_a if not 0 (in training, the first hidden layer's 6-row tiles are all zero at
// about 41 % of their k).
void ForwardWithOutput(benchmark::State& state) {
  const double zeros = state.range(0) / 100.0;
  const auto x = dead_units(normals(kBatch * kHidden, 1), kHidden, zeros, 5),
             wt = normals(kHidden * kHidden, 2), b = normals(kHidden, 3), w2 = normals(kHidden, 4);
  std::vector<float> y(kBatch * kHidden), lanes(kBatch * 16), q(kBatch);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.gemm_dot(kBatch, kHidden, kHidden, x.data(), kHidden, 1, wt.data(), kHidden, y.data(),
               kHidden, b.data(), w2.data(), lanes.data(), zeros > 0);
    k.lane_tree(kBatch, lanes.data(), 0.5f, q.data());
    benchmark::DoNotOptimize(q.data());
  }
  report(state, 1.0 * kBatch * kHidden * (kHidden + 1));
}
BENCHMARK(ForwardWithOutput)->Arg(0)->Arg(41);

// dW (64 x 64) = dz^T x over the batch: k = 256, in slices. The arguments: the percentage of
// dz's units that are dead (in TD3's training about 58 % of the second hidden layer's units
// are dead for a whole batch; in CrossQ's, behind the normalisation, few), and whether
// sparse_a looks for them (their rows of dW skipped).
void WeightGradient(benchmark::State& state) {
  const double zeros = state.range(0) / 100.0;
  const bool sparse = state.range(1) != 0;
  const auto dz = dead_units(normals(kBatch * kHidden, 1), kHidden, zeros, 5),
             x = normals(kBatch * kHidden, 2);
  std::vector<float> dw(kHidden * kHidden);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.gemm(kHidden, kHidden, kBatch, dz.data(), 1, kHidden, x.data(), kHidden, dw.data(), kHidden,
           nullptr, false, sparse);
    benchmark::DoNotOptimize(dw.data());
  }
  report(state, 1.0 * kBatch * kHidden * kHidden);
}
BENCHMARK(WeightGradient)->Args({0, 0})->Args({0, 1})->Args({5, 1})->Args({58, 1});

// dx = dz W, then the ReLU's backward below it (mask, bias gradient) in the same pass. The
// argument: the percentage of dz's units that are dead (in training, the second hidden
// layer's tiles are all zero at about 60 % of their k).
void InputGradient(benchmark::State& state) {
  const double zeros = state.range(0) / 100.0;
  const auto dz = dead_units(normals(kBatch * kHidden, 1), kHidden, zeros, 5),
             w = normals(kHidden * kHidden, 2), y = normals(kBatch * kHidden, 3);
  std::vector<float> dx(kBatch * kHidden), db(kHidden);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.gemm_relu_back(kBatch, kHidden, kHidden, dz.data(), kHidden, 1, w.data(), kHidden, dx.data(),
                     kHidden, y.data(), db.data(), zeros > 0);
    benchmark::DoNotOptimize(dx.data());
  }
  report(state, 1.0 * kBatch * kHidden * kHidden);
}
BENCHMARK(InputGradient)->Arg(0)->Arg(60);

// Adam over both critics' parameters (2 x 4,673).
void Adam(benchmark::State& state) {
  const int n = 2 * 4673;
  auto p = normals(n, 1), m = normals(n, 2), v = normals(n, 3);
  for (auto& e : v) e = e * e;
  const auto g = normals(n, 4);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.adam(n, p.data(), g.data(), m.data(), v.data(), 0.9f, 0.999f, 1e-3f, 1.0f, 1e-8f);
    benchmark::DoNotOptimize(p.data());
  }
}
BENCHMARK(Adam);

// A batch gathered from a replay buffer of 1M capacity (TD3's) holding `state.range(0)`
// transitions: 21,000 after a 20,000-step `bench train` (0.9 MB, in L2/L3), 250,000 after a
// 2,500-episode run (10 MB, random rows miss the cache).
void ReplaySample(benchmark::State& state) {
  const int64_t filled = state.range(0);
  constexpr int kObs = 4;
  valverl::ReplayBuffer buffer(1'000'000, kObs);
  Rng rng(1);
  valverl::Transition t;
  t.x.assign(kObs, 0.0);
  t.next_x.assign(kObs, 0.0);
  for (int64_t i = 0; i < filled; ++i) {
    for (int k = 0; k < kObs; ++k) t.x[k] = t.next_x[k] = rng.uniform();
    t.u = t.cost = rng.uniform();
    buffer.add(t);
  }
  valverl::ReplayBuffer::Batch batch(kBatch, kObs);
  const valverl::BatchView view = batch.view();
  for (auto _ : state) {
    buffer.sample(rng, view);
    benchmark::DoNotOptimize(batch.x.data());
  }
}
BENCHMARK(ReplaySample)->Arg(21'000)->Arg(250'000)->Arg(1'000'000);

// The packed copy of a hidden layer's weights (W^T).
void Transpose(benchmark::State& state) {
  const auto w = normals(kHidden * kHidden, 1);
  std::vector<float> t(kHidden * kHidden);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.transpose(kHidden, kHidden, w.data(), t.data());
    benchmark::DoNotOptimize(t.data());
  }
}
BENCHMARK(Transpose);

// The actor's output layer's tanh over a batch (256 values): the kernel, and std::tanh
// (glibc's scalar tanhf, the same bits) element by element as the forward called it before.
void Tanh(benchmark::State& state) {
  const auto x = normals(kBatch, 1);
  std::vector<float> y(kBatch);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.tanh(kBatch, x.data(), y.data());
    benchmark::DoNotOptimize(y.data());
  }
}
BENCHMARK(Tanh);

void TanhStd(benchmark::State& state) {
  const auto x = normals(kBatch, 1);
  std::vector<float> y(kBatch);
  for (auto _ : state) {
    for (int i = 0; i < kBatch; ++i) y[i] = std::tanh(x[i]);
    benchmark::DoNotOptimize(y.data());
  }
}
BENCHMARK(TanhStd);

// Batch renormalisation's per-feature passes (CrossQ) on the joint critic pass's hidden layer:
// 2 x 256 rows of 64 features. Arg: the features (64 hidden, 5 the first layer's [x, u]).
void BrnColSums(benchmark::State& state) {
  const int f = static_cast<int>(state.range(0)), n = 2 * kBatch;
  const auto x = normals(n * f, 1);
  std::vector<double> sum(f);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.col_sums(n, f, x.data(), sum.data());
    benchmark::DoNotOptimize(sum.data());
  }
}
BENCHMARK(BrnColSums)->Arg(64)->Arg(5);

void BrnColSqDev(benchmark::State& state) {
  const int f = static_cast<int>(state.range(0)), n = 2 * kBatch;
  const auto x = normals(n * f, 1);
  std::vector<double> mean(f, 0.1), sq(f);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.col_sq_dev(n, f, x.data(), mean.data(), sq.data());
    benchmark::DoNotOptimize(sq.data());
  }
}
BENCHMARK(BrnColSqDev)->Arg(64)->Arg(5);

void BrnAffineRows(benchmark::State& state) {
  const int f = static_cast<int>(state.range(0)), n = 2 * kBatch;
  const auto x = normals(n * f, 1), a = normals(f, 2), c = normals(f, 3);
  std::vector<float> y(n * f);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.affine_rows(n, f, x.data(), a.data(), c.data(), y.data());
    benchmark::DoNotOptimize(y.data());
  }
}
BENCHMARK(BrnAffineRows)->Arg(64)->Arg(5);

void BrnColSumsGx(benchmark::State& state) {
  const int f = static_cast<int>(state.range(0)), n = 2 * kBatch;
  const auto g = normals(n * f, 1), x = normals(n * f, 2);
  std::vector<double> sg(f), sgx(f);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.col_sums_gx(n, f, 0, g.data(), x.data(), sg.data(), sgx.data());
    benchmark::DoNotOptimize(sgx.data());
  }
}
BENCHMARK(BrnColSumsGx)->Arg(64)->Arg(5);

// The training-mode backward with the ReLU's mask and the bias gradient below.
void BrnAffineBack(benchmark::State& state) {
  const int f = static_cast<int>(state.range(0)), n = 2 * kBatch;
  const auto g = normals(n * f, 1), x = normals(n * f, 2), m = normals(n * f, 3);
  const auto ca = normals(f, 4), cb = normals(f, 5), cc = normals(f, 6);
  std::vector<float> dx(n * f), db(f);
  const simd::Kernels& k = simd::kernels();
  for (auto _ : state) {
    k.affine_back(n, f, 0, g.data(), x.data(), ca.data(), cb.data(), cc.data(), m.data(), dx.data(),
                  db.data());
    benchmark::DoNotOptimize(dx.data());
  }
}
BENCHMARK(BrnAffineBack)->Arg(64)->Arg(5);

}  // namespace

BENCHMARK_MAIN();
