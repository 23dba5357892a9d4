// Micro-benchmark of the rollout's dense kernel at the paper's layer sizes, for kernel work.
// The side-by-side figures (core against PyTorch) come from `python3 -m drape bench dynamics`.
// The last argument picks the weights: 1 for bf16 values (as Drape's trainer leaves them, 2
// bytes per weight), 0 for arbitrary fp32 values (a high and a low bf16 part, 4 bytes).
#include <benchmark/benchmark.h>

#include "drape/dynamics/dense_kernel.hpp"

namespace {

drape::MatrixRM weights(int out, int in, bool bf16) {
  drape::MatrixRM w = drape::MatrixRM::Random(out, in);
  if (bf16) w = w.unaryExpr([](float x) { return drape::from_bf16(drape::to_bf16(x)); });
  return w;
}

void BM_Dense(benchmark::State& state) {
  const int rows = int(state.range(0)), in = int(state.range(1)), out = int(state.range(2));
  const drape::PackedDense layer(weights(out, in, state.range(3)), 0, in, Eigen::VectorXf::Random(out));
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
  for (int l = 0; l < layers; ++l) stack.emplace_back(weights(256, 256, state.range(1)), 0, 256, Eigen::VectorXf::Zero(256));
  std::vector<float> x(256, 0.5f), y(256);
  for (auto _ : state) {
    for (const auto& layer : stack) layer.apply(x.data(), 256, 1, y.data(), 256);
    benchmark::DoNotOptimize(y.data());
  }
  const double bytes = double(layers) * stack[0].weight_bytes();
  state.counters["weight_MB"] = bytes / 1e6;
  state.counters["bytes/s"] = benchmark::Counter(bytes, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["MAC/s"] = benchmark::Counter(layers * 65536.0, benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

BENCHMARK(BM_DenseWorkingSet)->ArgsProduct({{1, 4, 8, 12, 20, 32}, {1, 0}});
BENCHMARK(BM_Dense)->ArgsProduct({{1, 4, 16}, {256, 257, 288}, {256}, {1, 0}})->Args({1, 256, 128, 1});
BENCHMARK_MAIN();
