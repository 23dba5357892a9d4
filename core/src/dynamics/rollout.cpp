#include "drape/dynamics/rollout.hpp"

#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <thread>
#include <unsupported/Eigen/SpecialFunctions>

#include "drape/error.hpp"

namespace drape {
namespace {

constexpr int kChunk = 64;  // frames whose pose part of the first layer is computed at once

void gelu(MatrixRM& x) {
  auto a = x.array();
  a = 0.5f * a * (1.0f + (a * float(M_SQRT1_2)).erf());
}

float softplus(float x) { return x > 20.0f ? x : std::log1p(std::exp(x)); }  // torch's threshold

// Threads meet once per step; spinning keeps the hand-off well under a microsecond.
class SpinBarrier {
 public:
  explicit SpinBarrier(int n) : n_(n) {}
  void wait() {
    const int gen = generation_.load(std::memory_order_acquire);
    if (count_.fetch_add(1, std::memory_order_acq_rel) == n_ - 1) {
      count_.store(0, std::memory_order_relaxed);
      generation_.fetch_add(1, std::memory_order_release);
      return;
    }
    for (int spins = 0; generation_.load(std::memory_order_acquire) == gen; ++spins) {
      if (spins < 20000) {
        _mm_pause();
      } else {
        std::this_thread::yield();
      }
    }
  }

 private:
  const int n_;
  std::atomic<int> count_{0};
  std::atomic<int> generation_{0};
};

// The first layer split into the pose columns (applied to many frames at once) and the state
// columns (applied every step).
struct FirstLayer {
  MatrixRM pose_weight;   // hidden x pose_dim
  MatrixRM state_weight;  // hidden x (2 d_z + 1)
};

void check_inputs(const DynamicsModel& model, const MatrixRM& features, int feature_batch, int frames,
                  const MatrixRM& z0, const Gains& gains) {
  if (frames < 1) throw Error("rollout needs at least one frame");
  if (z0.rows() < 1 || z0.cols() != model.latent_dim)
    throw Error("initial states must be a (batch, " + std::to_string(model.latent_dim) + ") array");
  if (feature_batch != 1 && feature_batch != z0.rows())
    throw Error("give one pose sequence, or one per initial state (" + std::to_string(z0.rows()) + "), not " +
                std::to_string(feature_batch));
  if (features.rows() != Eigen::Index(feature_batch) * frames || features.cols() != model.pose_dim)
    throw Error("pose features must be a (" + std::to_string(feature_batch) + " x " + std::to_string(frames) + ", " +
                std::to_string(model.pose_dim) + ") array");
  for (Eigen::Index r = 0; r < features.rows(); ++r)
    if (!features.row(r).allFinite())
      throw Error("pose features are not finite at frame " + std::to_string(r % frames) +
                  (feature_batch > 1 ? " of sequence " + std::to_string(r / frames) : ""));
  if (!z0.allFinite()) throw Error("initial state is not finite");
  for (double g : {gains.pose, gains.damping, gains.spring})
    if (!(g >= 0) || !std::isfinite(g)) throw Error("gains must be finite and non-negative");
}

}  // namespace

RolloutResult rollout(const DynamicsModel& model, const MatrixRM& features, int feature_batch, int frames,
                      const MatrixRM& z0, const Gains& gains, int threads) {
  model.validate();
  check_inputs(model, features, feature_batch, frames, z0, gains);
  const int K = int(z0.rows()), D = model.latent_dim, P = model.pose_dim;
  const int S = 2 * D + 1;

  std::array<FirstLayer, 4> first;
  for (int n = 0; n < 4; ++n) {
    const MatrixRM& w = model.nets[n].layers[0].weight;
    first[n].pose_weight = w.leftCols(P);
    first[n].state_weight = w.rightCols(S);
  }
  const Eigen::RowVectorXf inv_std = model.feature_std.cwiseInverse().transpose();
  const Eigen::RowVectorXf mean = model.feature_mean.transpose();

  RolloutResult result;
  result.batch = K;
  result.frames = frames;
  result.z.resize(Eigen::Index(K) * frames, D);
  result.v.resize(Eigen::Index(K) * frames, D);
  for (int k = 0; k < K; ++k) {
    result.z.row(Eigen::Index(k) * frames) = z0.row(k);
    result.v.row(Eigen::Index(k) * frames).setZero();
  }

  const int workers = std::clamp(threads, 1, 4);
  std::array<std::array<MatrixRM, 4>, 2> outputs;  // [step parity][net]: K x D
  for (auto& per_net : outputs)
    for (auto& o : per_net) o.resize(K, D);
  SpinBarrier barrier(workers);
  std::atomic<long> failed_frame{-1}, failed_batch{-1};

  const auto work = [&](int worker) {
    std::vector<int> mine;
    for (int n = worker; n < 4; n += workers) mine.push_back(n);
    MatrixRM z = z0, v = MatrixRM::Zero(K, D), state(K, S);
    const auto refresh_state = [&] {
      state.leftCols(D) = z;
      state.middleCols(D, D) = v;
      state.col(2 * D) = v.rowwise().norm();
    };
    refresh_state();
    const Eigen::RowVectorXf z_ref = model.z_ref.transpose();
    std::array<MatrixRM, 4> pose_part;  // per net: (feature_batch * kChunk) x hidden
    MatrixRM standardized, h, next;
    for (int t = 1; t < frames; ++t) {
      const int chunk_t = (t - 1) % kChunk;
      if (chunk_t == 0) {
        const int len = std::min(kChunk, frames - t);
        standardized.resize(Eigen::Index(feature_batch) * len, P);
        for (int b = 0; b < feature_batch; ++b)
          standardized.middleRows(Eigen::Index(b) * len, len) =
              (features.middleRows(Eigen::Index(b) * frames + t, len).rowwise() - mean).array().rowwise() *
              inv_std.array();
        for (int n : mine) {
          pose_part[n].noalias() = standardized * first[n].pose_weight.transpose();
          pose_part[n].rowwise() += model.nets[n].layers[0].bias.transpose();
        }
      }
      const int len = std::min(kChunk, frames - (t - chunk_t));
      auto& out = outputs[t & 1];
      for (int n : mine) {
        const ForceNet& net = model.nets[n];
        h.noalias() = state * first[n].state_weight.transpose();
        for (int k = 0; k < K; ++k) h.row(k) += pose_part[n].row(Eigen::Index(feature_batch > 1 ? k : 0) * len + chunk_t);
        for (std::size_t l = 1; l < net.layers.size(); ++l) {
          gelu(h);
          next.noalias() = h * net.layers[l].weight.transpose();
          next.rowwise() += net.layers[l].bias.transpose();
          std::swap(h, next);
        }
        if (net.positive) h = h.unaryExpr(&softplus);
        out[n] = h;
      }
      if (workers > 1) barrier.wait();
      // Every worker integrates the same numbers into its own copy of the state, so no second
      // barrier is needed; the outputs are double-buffered by step parity.
      const float ap = float(gains.pose), ad = float(gains.damping), as = float(gains.spring);
      for (int k = 0; k < K; ++k) {
        auto zk = z.row(k);
        auto vk = v.row(k);
        const auto a = (ap * out[kPoseForce].row(k).array() - ad * out[kDamping].row(k).array() * vk.array() -
                        as * out[kStiffness].row(k).array() * (zk - z_ref).array()) /
                       out[kMass].row(k).array();
        vk.array() += a;
        zk += vk;
      }
      if (!z.allFinite() || !v.allFinite()) {
        if (worker == 0) {
          for (int k = 0; k < K; ++k)
            if (!z.row(k).allFinite() || !v.row(k).allFinite()) {
              failed_batch = k;
              break;
            }
          failed_frame = t;
        }
        return;
      }
      if (worker == 0)
        for (int k = 0; k < K; ++k) {
          result.z.row(Eigen::Index(k) * frames + t) = z.row(k);
          result.v.row(Eigen::Index(k) * frames + t) = v.row(k);
        }
      refresh_state();
    }
  };

  if (workers == 1) {
    work(0);
  } else {
    std::vector<std::thread> pool;
    for (int w = 1; w < workers; ++w) pool.emplace_back(work, w);
    work(0);
    for (auto& th : pool) th.join();
  }
  if (failed_frame >= 0)
    throw NonFiniteError("rollout diverged: the latent state became non-finite at frame " +
                             std::to_string(failed_frame.load()) +
                             (K > 1 ? " of batch row " + std::to_string(failed_batch.load()) : std::string()) +
                             " (lower the pose gain or raise damping)",
                         failed_frame, failed_batch);
  return result;
}

}  // namespace drape
