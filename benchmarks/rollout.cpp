// The core's whole rollout at the paper's sizes, without Python: for work on the rollout loop
// (threads, barrier, memory). The side-by-side figures against PyTorch come from
// `python3 -m drape bench dynamics`. Arguments: batch rows, threads.
#include <benchmark/benchmark.h>

#include <cmath>

#include "drape/dynamics/dense_kernel.hpp"
#include "drape/dynamics/rollout.hpp"

namespace {

// Random force networks of the paper's sizes with bf16-valued weights, as Drape's trainer leaves them.
drape::DynamicsModel paper_sized_model() {
  drape::DynamicsModel m;
  m.feature_mean = Eigen::VectorXf::Zero(m.pose_dim);
  m.feature_std = Eigen::VectorXf::Ones(m.pose_dim);
  m.z_ref = Eigen::VectorXf::Zero(m.latent_dim);
  m.integrator = drape::Integrator::kImplicitSpringDamper;
  m.state_clip = 6;
  for (int n = 0; n < 4; ++n) {
    int in = m.input_dim();
    for (int l = 0; l < 5; ++l) {
      const int out = l == 4 ? m.latent_dim : 256;
      drape::Dense d;
      d.weight = (drape::MatrixRM::Random(out, in) / std::sqrt(float(in))).unaryExpr([](float x) {
        return drape::from_bf16(drape::to_bf16(x));
      });
      d.bias = Eigen::VectorXf::Constant(out, n == drape::kPoseForce ? 0.0f : 0.5f);
      m.nets[n].layers.push_back(d);
      in = out;
    }
    m.nets[n].positive = n != drape::kPoseForce;
  }
  return m;
}

void BM_Rollout(benchmark::State& state) {
  const int batch = int(state.range(0)), threads = int(state.range(1)), frames = 2000;
  const drape::DynamicsEngine engine(paper_sized_model());
  const drape::MatrixRM features = drape::MatrixRM::Random(frames, engine.model().pose_dim);
  const drape::MatrixRM z0 = drape::MatrixRM::Zero(batch, engine.model().latent_dim);
  for (auto _ : state) benchmark::DoNotOptimize(engine.rollout(features, 1, frames, z0, drape::Gains{}, threads));
  state.counters["steps/s"] = benchmark::Counter(frames - 1, benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

BENCHMARK(BM_Rollout)->ArgsProduct({{1, 16}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
