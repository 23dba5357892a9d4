#include "drape/common/isa.hpp"
#include "drape/dynamics/rollout.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cstdint>
#include <cmath>
#include <exception>
#include <mutex>
#include <thread>

#ifdef __linux__
#include <sys/mman.h>
#endif

#include "drape/dynamics/dense_kernel.hpp"
#include "drape/error.hpp"

namespace drape {
namespace {

// A spin-wait hint to the core (it frees the pipeline for the other hyperthread).
inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

constexpr int kChunk = 64;  // frames whose pose part of the first layer is computed at once

// Threads meet once per step; spinning keeps the hand-off well under a microsecond. A worker
// that fails aborts the barrier so the others stop instead of waiting forever.
class SpinBarrier {
 public:
  explicit SpinBarrier(int n) : n_(n) {}
  // False once aborted.
  bool wait() {
    const int gen = generation_.load(std::memory_order_acquire);
    if (count_.fetch_add(1, std::memory_order_acq_rel) == n_ - 1) {
      count_.store(0, std::memory_order_relaxed);
      generation_.fetch_add(1, std::memory_order_release);
      return !aborted_.load(std::memory_order_acquire);
    }
    for (int spins = 0; generation_.load(std::memory_order_acquire) == gen; ++spins) {
      if (aborted_.load(std::memory_order_acquire)) return false;
      if (spins < 20000) {
        cpu_relax();
      } else {
        std::this_thread::yield();
      }
    }
    return !aborted_.load(std::memory_order_acquire);
  }
  void abort() { aborted_.store(true, std::memory_order_release); }

 private:
  const int n_;
  std::atomic<int> count_{0};
  std::atomic<int> generation_{0};
  std::atomic<bool> aborted_{false};
};

using Buffer = AlignedVector<float>;

// Asks for the whole 2 MiB pages inside [p, p + n) to be backed by huge pages. The result arrays,
// fresh from mmap at the usual sizes, are first touched as the rollout writes them, a row per
// batch row and step: with 4 KiB pages the worker writing them stalled on page faults every 8
// steps at batch 16 while the other waited at the barrier, about 7 % of the rollout.
void prefer_huge_pages(float* p, std::size_t n) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr std::uintptr_t kHuge = std::uintptr_t(2) << 20;
  const std::uintptr_t begin = (reinterpret_cast<std::uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t end = reinterpret_cast<std::uintptr_t>(p + n) & ~(kHuge - 1);
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);  // advice only
#else
  (void)p, (void)n;
#endif
}

// No NaN or infinity among n floats: an exponent test the compiler vectorizes (Eigen's
// allFinite() compares element by element, a few percent of a batch-16 step).
bool all_finite(const float* p, std::size_t n) {
  std::uint32_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) bad |= (std::bit_cast<std::uint32_t>(p[i]) & 0x7F800000u) == 0x7F800000u;
  return !bad;
}

void check_inputs(const DynamicsModel& model, const MatrixRM& features, int feature_batch, int frames,
                  const MatrixRM& z0, const Gains& gains) {
  if (frames < 1) throw Error("rollout needs at least one frame");
  if (feature_batch < 1) throw Error("rollout needs at least one pose sequence");
  if (z0.rows() < 1 || z0.cols() != model.latent_dim)
    throw Error("initial states must be a (batch, " + std::to_string(model.latent_dim) + ") array");
  if (feature_batch != 1 && z0.rows() != 1 && feature_batch != z0.rows())
    throw Error("give one pose sequence, one initial state, or as many sequences as initial states (" +
                std::to_string(z0.rows()) + "), not " + std::to_string(feature_batch));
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

PackedNet::PackedNet(const ForceNet& net, int pose_dim) : positive(net.positive) {
  const Dense& first = net.layers[0];
  pose_in = PackedDense(first.weight, 0, pose_dim, first.bias);
  state_in = PackedDense(first.weight, pose_dim, first.weight.cols() - pose_dim, Eigen::VectorXf());
  for (std::size_t l = 1; l < net.layers.size(); ++l)
    hidden.emplace_back(net.layers[l].weight, 0, net.layers[l].weight.cols(), net.layers[l].bias);
}

DynamicsEngine::DynamicsEngine(DynamicsModel model) : model_(std::move(model)) {
  model_.validate();
  for (int n = 0; n < 4; ++n) nets_.emplace_back(model_.nets[n], model_.pose_dim);
}

bool DynamicsEngine::bf16_weights() const {
  return std::all_of(nets_.begin(), nets_.end(), [](const PackedNet& net) {
    return net.pose_in.exact_bf16() && net.state_in.exact_bf16() &&
           std::all_of(net.hidden.begin(), net.hidden.end(), [](const PackedDense& d) { return d.exact_bf16(); });
  });
}

std::size_t DynamicsEngine::step_weight_bytes() const {
  std::size_t bytes = 0;
  for (const PackedNet& net : nets_) {
    bytes += net.state_in.weight_bytes();
    for (const PackedDense& d : net.hidden) bytes += d.weight_bytes();
  }
  return bytes;
}

void DynamicsEngine::set_joint_groups(std::map<std::string, std::vector<std::string>> groups) {
  DynamicsModel changed = model_;
  changed.joint_groups = std::move(groups);
  changed.validate();
  model_.joint_groups = std::move(changed.joint_groups);
}

RolloutResult rollout(const DynamicsModel& model, const MatrixRM& features, int feature_batch, int frames,
                      const MatrixRM& z0, const Gains& gains, int threads) {
  return DynamicsEngine(model).rollout(features, feature_batch, frames, z0, gains, threads);
}

RolloutResult DynamicsEngine::rollout(const MatrixRM& features, int feature_batch, int frames, const MatrixRM& z0_in,
                                      const Gains& gains, int threads, const MatrixRM& v0_in) const {
  const DynamicsModel& model = model_;
  const std::vector<PackedNet>& nets = nets_;
  check_inputs(model, features, feature_batch, frames, z0_in, gains);
  active_isa();  // a bad DRAPE_ISA is an error here, on the calling thread, not a silent fallback
  if (v0_in.size() != 0 && (v0_in.rows() != z0_in.rows() || v0_in.cols() != z0_in.cols()))
    throw Error("initial velocities must have the initial states' shape");
  if (!v0_in.allFinite()) throw Error("initial velocity is not finite");
  // One initial state for many sequences starts every sequence from it.
  const bool broadcast = z0_in.rows() == 1 && feature_batch > 1;
  const MatrixRM z0 = broadcast ? MatrixRM(z0_in.replicate(feature_batch, 1)) : z0_in;
  const MatrixRM v0 = v0_in.size() == 0 ? MatrixRM(MatrixRM::Zero(z0.rows(), z0.cols()))
                      : broadcast       ? MatrixRM(v0_in.replicate(feature_batch, 1))
                                        : v0_in;
  const int K = int(z0.rows()), D = model.latent_dim, P = model.pose_dim;
  const int S = 2 * D + 1;

  const Eigen::ArrayXf inv_std = model.feature_std.cwiseInverse().array();
  const Eigen::ArrayXf mean = model.feature_mean.array();

  RolloutResult result;
  result.batch = K;
  result.frames = frames;
  result.z.resize(Eigen::Index(K) * frames, D);
  result.v.resize(Eigen::Index(K) * frames, D);
  prefer_huge_pages(result.z.data(), result.z.size());
  prefer_huge_pages(result.v.data(), result.v.size());
  for (int k = 0; k < K; ++k) {
    result.z.row(Eigen::Index(k) * frames) = z0.row(k);
    result.v.row(Eigen::Index(k) * frames) = v0.row(k);
  }

  const int workers = std::clamp(threads, 1, 4);
  int ld = 0;  // row stride of the forces
  for (const PackedNet& net : nets)
    ld = std::max(ld, (net.hidden.empty() ? net.state_in : net.hidden.back()).padded_out());
  // [step parity][net]: K x ld. A worker writes its networks' forces for the next step while the
  // others may still read this step's.
  std::array<std::array<Buffer, 4>, 2> forces;
  for (auto& per_net : forces)
    for (Buffer& f : per_net) f.assign(std::size_t(K) * ld, 0.0f);
  SpinBarrier barrier(workers);
  std::atomic<long> failed_frame{-1}, failed_batch{-1};

  std::mutex failure_lock;
  std::exception_ptr failure;
  const auto work = [&](int worker) {
    MatrixRM z = z0, v = v0;
    const int ld_state = (S + 15) / 16 * 16;
    Buffer state(std::size_t(K) * ld_state, 0.0f);
    const auto refresh_state = [&] {
      for (int k = 0; k < K; ++k) {
        float* row = state.data() + std::size_t(k) * ld_state;
        const float clip = model.state_clip;
        Eigen::Map<Eigen::RowVectorXf> zin(row, D), vin(row + D, D);
        zin = z.row(k).array().max(-clip).min(clip);
        vin = v.row(k).array().max(-clip).min(clip);
        row[2 * D] = vin.norm();
      }
    };
    refresh_state();
    const Eigen::RowVectorXf z_ref = model.z_ref.transpose();
    std::vector<int> mine;
    for (int n = worker; n < 4; n += workers) mine.push_back(n);
    // Per network of this worker, its hidden layers' outputs, held as the next layer reads them.
    std::array<std::vector<DenseInput>, 4> hidden;
    for (int n : mine) {
      hidden[n].resize(nets[n].hidden.size());
      for (std::size_t l = 0; l < hidden[n].size(); ++l)
        hidden[n][l].hold(K, (l == 0 ? nets[n].state_in : nets[n].hidden[l - 1]).out());
    }
    const bool limited = model.pose_force_range.size() != 0;
    const bool radius_limited = std::isfinite(model.latent_radius);
    Eigen::RowVectorXf before(D);  // a row's z before its step, when the radius may shorten it
    Buffer g_limited(limited ? D : 0);
    std::array<Buffer, 4> pose_part;  // per net: (feature_batch * chunk rows) x padded width
    Buffer standardized;
    DenseInput state_input;
    for (int t = 1; t < frames; ++t) {
      const int chunk_t = (t - 1) % kChunk;
      const int len = std::min(kChunk, frames - (t - chunk_t));
      // A short last chunk is padded with zero features to the kernel's uniform row count, so
      // every frame's pose part takes the same path wherever its chunk starts or ends (a
      // resumed rollout continues with the same numbers).
      const int rows = std::max(len, PackedDense::kUniformRows);
      if (chunk_t == 0) {
        standardized.assign(std::size_t(feature_batch) * rows * P, 0.0f);
        for (int b = 0; b < feature_batch; ++b)
          for (int i = 0; i < len; ++i)
            Eigen::Map<Eigen::ArrayXf>(standardized.data() + (std::size_t(b) * rows + i) * P, P) =
                ((features.row(Eigen::Index(b) * frames + t + i).transpose().array() - mean) * inv_std)
                    .max(-model.feature_clip)
                    .min(model.feature_clip);
        for (int n : mine) {
          const PackedDense& layer = nets[n].pose_in;
          const int width = layer.padded_out();
          pose_part[n].resize(std::size_t(feature_batch) * rows * width);
          // Sequence by sequence, so a sequence's numbers do not depend on the others in the batch.
          for (int b = 0; b < feature_batch; ++b)
            layer.apply(standardized.data() + std::size_t(b) * rows * P, P, rows,
                        pose_part[n].data() + std::size_t(b) * rows * width, width);
        }
      }
      state_input.prepare(state.data(), ld_state, K, S);
      auto& out = forces[t & 1];
      // Alternating the order of this worker's networks each step leaves the weights used last
      // in cache for the next step's first network.
      if (mine.size() > 1) std::reverse(mine.begin(), mine.end());
      for (int n : mine) {
        const PackedNet& net = nets[n];
        // Each row starts from its sequence's pose part at this frame (one sequence: the same).
        const int width = net.state_in.padded_out();
        const float* pose = pose_part[n].data() + std::size_t(chunk_t) * width;
        const int ld_pose = feature_batch > 1 ? rows * width : 0;
        const Activation last = net.positive ? Activation::kSoftplus : Activation::kNone;
        const DenseInput* input = &state_input;
        for (std::size_t l = 0; l <= net.hidden.size(); ++l) {
          const PackedDense& layer = l == 0 ? net.state_in : net.hidden[l - 1];
          const float* start = l == 0 ? pose : layer.bias();
          const int ld_start = l == 0 ? ld_pose : 0;
          if (l < net.hidden.size()) {
            layer.apply(*input, start, ld_start, Activation::kGelu, hidden[n][l]);
            input = &hidden[n][l];
          } else {
            layer.apply(*input, start, ld_start, last, out[n].data(), ld);
          }
        }
      }
      if (workers > 1 && !barrier.wait()) return;
      // Every worker integrates the same numbers into its own copy of the state, so no second
      // barrier is needed.
      const float ap = float(gains.pose), ad = float(gains.damping), as = float(gains.spring);
      const auto force = [&](int n, int k) {
        return Eigen::Map<const Eigen::Array<float, 1, Eigen::Dynamic>>(out[n].data() + std::size_t(k) * ld, D);
      };
      for (int k = 0; k < K; ++k) {
        auto zk = z.row(k);
        auto vk = v.row(k);
        if (limited) {
          const float* raw = out[kPoseForce].data() + std::size_t(k) * ld;
          for (int i = 0; i < D; ++i) g_limited[i] = limit_pose_force(raw[i], model.pose_force_range[i]);
        }
        const auto g = limited ? Eigen::Map<const Eigen::Array<float, 1, Eigen::Dynamic>>(g_limited.data(), D)
                               : force(kPoseForce, k);
        const auto kappa = force(kStiffness, k), c = force(kDamping, k), m = force(kMass, k);
        if (model.integrator == Integrator::kImplicitSpringDamper)
          vk = (m * vk.array() + ap * g - as * kappa * (zk - z_ref).array()) / (m + ad * c + as * kappa);
        else
          vk.array() += (ap * g - ad * c * vk.array() - as * kappa * (zk - z_ref).array()) / m;
        if (radius_limited) before = zk;
        zk += vk;
        if (radius_limited) {
          const float reach = (zk - z_ref).norm();
          if (reach > model.latent_radius) {
            zk = z_ref + (zk - z_ref) * (model.latent_radius / reach);
            vk = zk - before;
          }
        }
      }
      if (!all_finite(z.data(), z.size()) || !all_finite(v.data(), v.size())) {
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

  const auto guarded = [&](int worker) {
    try {
      work(worker);
    } catch (...) {
      const std::lock_guard<std::mutex> lock(failure_lock);
      if (!failure) failure = std::current_exception();
      barrier.abort();
    }
    amx_release();
  };
  std::vector<std::thread> pool;
  try {
    for (int w = 1; w < workers; ++w) pool.emplace_back(guarded, w);
  } catch (...) {
    barrier.abort();
    for (auto& th : pool) th.join();
    throw Error("rollout could not start its worker threads");
  }
  guarded(0);
  for (auto& th : pool) th.join();
  if (failure) std::rethrow_exception(failure);
  if (failed_frame >= 0)
    throw NonFiniteError("rollout diverged: the latent state became non-finite at frame " +
                             std::to_string(failed_frame.load()) +
                             (K > 1 ? " of batch row " + std::to_string(failed_batch.load()) : std::string()) +
                             " (lower the pose gain or raise damping)",
                         failed_frame, failed_batch);
  return result;
}

}  // namespace drape
