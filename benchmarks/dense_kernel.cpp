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

}  // namespace

BENCHMARK(BM_Dense)->Args({1, 256, 256})->Args({16, 256, 256})->Args({1, 257, 256})->Args({16, 257, 256})->Args({1, 256, 128});
BENCHMARK_MAIN();
