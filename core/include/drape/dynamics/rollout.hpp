#pragma once
// Rolls (z, v) forward with the spring-damper update (paper Eq. 10, supplement "User-
// controllable force scaling"), one frame per step (dt = 1 frame):
//   a_t = (a_pose g_t - a_damp c_t * v_{t-1} - a_spring kappa_t * (z_{t-1} - z_ref)) / m_t
//   v_t = v_{t-1} + a_t,   z_t = z_{t-1} + v_t
// where g, kappa, c, m come from f_pose[t] and (z_{t-1}, v_{t-1}). Frame 0 holds the initial
// state (z_0, and v_0 = 0 unless given); frame t >= 1 is the state after the step that reads
// f_pose[t], so f_pose[0] is never read.
#include <Eigen/Core>

#include "drape/dynamics/dense_kernel.hpp"
#include "drape/dynamics/model.hpp"

namespace drape {

struct Gains {
  double pose = 1.0;     // alpha_pose: response to pose
  double damping = 1.0;  // alpha_damp
  double spring = 1.0;   // alpha_spring: stiffness
};

struct RolloutResult {
  int batch = 0, frames = 0;
  MatrixRM z;  // (batch * frames) x latent_dim, batch-major
  MatrixRM v;
};

// One force network packed for the kernel; its first layer is split into the pose columns
// (applied to a chunk of frames at once) and the state columns (applied every step).
struct PackedNet {
  PackedDense pose_in, state_in;
  std::vector<PackedDense> hidden;  // layers 1..n-1
  bool positive = false;
  PackedNet(const ForceNet& net, int pose_dim);
};

// A validated model with its weights packed once, for any number of rollouts.
class DynamicsEngine {
 public:
  explicit DynamicsEngine(DynamicsModel model);
  const DynamicsModel& model() const { return model_; }
  // True when every network weight is a bf16 value (as Drape's trainer leaves them): the rollout
  // then streams 2 bytes per weight instead of 4 (dense_kernel.hpp).
  bool bf16_weights() const;
  // Bytes of packed weights one step reads (the pose columns of the first layers aside).
  std::size_t step_weight_bytes() const;
  // Joint groups are metadata; changing them keeps the packed weights.
  void set_joint_groups(std::map<std::string, std::vector<std::string>> groups);

  // features: (feature_batch * frames) x pose_dim raw f_pose. z0: rows x latent_dim. Either one
  // sequence for every initial state (feature_batch 1), one initial state for every sequence
  // (rows 1), or one of each per batch row. Deterministic for the same inputs and any thread
  // count. Throws NonFiniteError with the frame and batch row of the first NaN or inf.
  // v0: initial velocities shaped like z0 (to resume a rollout); empty for v_0 = 0.
  RolloutResult rollout(const MatrixRM& features, int feature_batch, int frames, const MatrixRM& z0,
                        const Gains& gains, int threads = 2, const MatrixRM& v0 = MatrixRM()) const;

 private:
  DynamicsModel model_;
  std::vector<PackedNet> nets_;
};

// A one-off rollout (packs the model first).
RolloutResult rollout(const DynamicsModel& model, const MatrixRM& features, int feature_batch, int frames,
                      const MatrixRM& z0, const Gains& gains, int threads = 2);

}  // namespace drape
