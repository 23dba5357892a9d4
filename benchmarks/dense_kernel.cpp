// Micro-benchmark of the rollout's dense kernel at the paper's layer sizes, for kernel work.
// The side-by-side figures (core against PyTorch) come from `python3 -m drape bench dynamics`.
#include <benchmark/benchmark.h>

#include "drape/dynamics/dense_kernel.hpp"

namespace {

void BM_Dense(benchmark::State& state) {
  const int rows = int(state.range(0)), in = int(state.range(1)), out = int(state.range(2));
  const drape::MatrixRM w = drape::MatrixRM::Random(out, in);
  const drape::PackedDense layer(w, 0, in, Eigen::VectorXf::Random(out));
  std::vector<float> x(std::size_t(rows) * in, 0.5f), y(std::size_t(rows) * layer.padded_out());
  for (auto _ : state) {
    layer.apply(x.data(), in, rows, y.data(), layer.padded_out());
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["MAC/s"] = benchmark::Counter(double(rows) * in * out, benchmark::Counter::kIsIterationInvariantRate);
}

// One row through `layers` 256x256 layers in turn: the weight stream's rate against the size of
// the working set (a core's L2 holds 2 MiB).
void BM_DenseWorkingSet(benchmark::State& state) {
  const int layers = int(state.range(0));
  std::vector<drape::PackedDense> stack;
  for (int l = 0; l < layers; ++l) stack.emplace_back(drape::MatrixRM::Random(256, 256), 0, 256, Eigen::VectorXf::Zero(256));
  std::vector<float> x(256, 0.5f), y(256);
  for (auto _ : state) {
    for (const auto& layer : stack) layer.apply(x.data(), 256, 1, y.data(), 256);
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["weight_MB"] = layers * 0.262144;
  state.counters["bytes/s"] = benchmark::Counter(layers * 262144.0, benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

BENCHMARK(BM_DenseWorkingSet)->Arg(1)->Arg(4)->Arg(6)->Arg(8)->Arg(12)->Arg(20);
BENCHMARK(BM_Dense)->Args({1, 256, 256})->Args({16, 256, 256})->Args({1, 257, 256})->Args({16, 257, 256})->Args({1, 256, 128});
BENCHMARK_MAIN();
