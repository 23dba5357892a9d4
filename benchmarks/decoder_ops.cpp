// Micro-benchmark of the decoder's layers (core/src/avatar/nn.*) at the paper config's sizes
// (Table S1), for kernel work; FLOP/s counts multiply-adds twice. The side-by-side figures
// (core against PyTorch) come from `python3 -m drape bench decoder`.
#include <benchmark/benchmark.h>

#include "avatar/nn.hpp"

namespace {

using drape::nn::Matrix;

void BM_Linear(benchmark::State& state) {
  const long rows = state.range(0), in = state.range(1), out = state.range(2);
  const int threads = int(state.range(3));
  const Matrix x = Matrix::Random(rows, in), w = Matrix::Random(out, in);
  const std::vector<float> b(std::size_t(out), 0.1f);
  for (auto _ : state) benchmark::DoNotOptimize(drape::nn::linear(x, {drape::nn::ConstMap(w.data(), out, in), b}, threads));
  state.counters["FLOP/s"] = benchmark::Counter(2.0 * rows * in * out, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Attention(benchmark::State& state) {
  const long m = state.range(0), n = state.range(1), d = 1024;
  const Matrix q = Matrix::Random(m, d), k = Matrix::Random(n, d), v = Matrix::Random(n, d);
  for (auto _ : state) benchmark::DoNotOptimize(drape::nn::attention(q, k, v, 16, int(state.range(2))));
  state.counters["FLOP/s"] = benchmark::Counter(4.0 * m * n * d, benchmark::Counter::kIsIterationInvariantRate);
}

// range(4): 0 im2col, 1 Winograd F(2x2, 3x3). FLOP/s counts the direct convolution's work, so
// Winograd's figure is its effective rate.
void BM_Conv3x3(benchmark::State& state) {
  const int size = int(state.range(0)), in = int(state.range(1)), out = int(state.range(2));
  const auto algorithm = state.range(4) ? drape::nn::ConvAlgorithm::winograd : drape::nn::ConvAlgorithm::im2col;
  const Matrix x = Matrix::Random(long(size) * size, in);
  const std::vector<float> w(std::size_t(out) * in * 9, 0.01f), b(std::size_t(out), 0.0f);
  const drape::nn::Conv c = drape::nn::pack_conv(w, b, in, out, 3);
  for (auto _ : state) benchmark::DoNotOptimize(drape::nn::conv(x, size, size, c, int(state.range(3)), algorithm));
  state.counters["FLOP/s"] =
      benchmark::Counter(2.0 * size * size * 9.0 * in * out, benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

// The input tokens' keys and values, a block's MLP, the output queries' projection.
BENCHMARK(BM_Linear)->Args({4096, 1024, 1024, 2})->Args({4096, 1024, 1024, 1})->Args({512, 1024, 4096, 2})->Args({512, 1024, 1024, 1})
    ->Args({1, 128, 524288, 2})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Attention)->Args({512, 4096, 2})->Args({4096, 512, 2})->Unit(benchmark::kMillisecond)->UseRealTime();
// The upsampling blocks' convolutions: the paper config's first ones, then the small config's;
// each by both algorithms (the last argument).
BENCHMARK(BM_Conv3x3)->ArgsProduct({{128}, {1024}, {256}, {2}, {0, 1}})->ArgsProduct({{256}, {256}, {128}, {2}, {0, 1}})
    ->ArgsProduct({{512}, {128}, {64}, {2}, {0, 1}})->ArgsProduct({{32}, {128}, {64}, {2}, {0, 1}})
    ->ArgsProduct({{32}, {64}, {64}, {2}, {0, 1}})->ArgsProduct({{64}, {64}, {32}, {2}, {0, 1}})
    ->ArgsProduct({{128}, {32}, {32}, {2}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
