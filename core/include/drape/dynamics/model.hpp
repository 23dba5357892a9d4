#pragma once
// The latent dynamics model (paper Sec. 3.3, supplement "Network design for force parameters"):
// four MLPs predict the pose force g, stiffness kappa, damping c and mass m from
// [f_pose (standardized); z_{t-1}; v_{t-1}; |v_{t-1}|].
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace drape {

using MatrixRM = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Dense {
  MatrixRM weight;        // out x in, as torch.nn.Linear stores it
  Eigen::VectorXf bias;   // out
};

// Hidden layers use exact (erf) GELU; the last layer is linear, then softplus when positive.
struct ForceNet {
  std::vector<Dense> layers;
  bool positive = false;
};

// How a step integrates the forces (Delta t = 1 frame, a = (F_pose - F_damping - F_spring) / m):
//  kSemiImplicitEuler: the paper's update, v_t = v_{t-1} + a(z_{t-1}, v_{t-1}), z_t = z_{t-1} + v_t.
//    Stable only while the (gain-scaled) stiffness and damping stay small against the mass.
//  kImplicitSpringDamper: the spring and damper act on the new state, so with the step's
//    g, kappa, c, m held the update solves, per dimension,
//      v_t = (m v_{t-1} + a_p g - a_s kappa (z_{t-1} - z_ref)) / (m + a_d c + a_s kappa),
//    z_t = z_{t-1} + v_t: unconditionally stable for the linear spring-damper at any gains.
enum class Integrator { kSemiImplicitEuler, kImplicitSpringDamper };
inline constexpr std::array<const char*, 2> kIntegratorNames{"semi_implicit_euler", "implicit_spring_damper"};
// Throws drape::Error listing the known names.
Integrator integrator_from_name(const std::string& name);

enum ForceKind { kPoseForce = 0, kStiffness = 1, kDamping = 2, kMass = 3 };

// The pose force's soft limit: g where |g| <= a, else sign(g) (a + a tanh((|g| - a) / a)),
// continuous with its slope at a and never past 2a. The PyTorch reference
// (models/dynamics.py, limit_pose_force) computes the same.
inline float limit_pose_force(float g, float a) {
  const float m = g < 0 ? -g : g;
  if (m <= a) return g;
  const float limited = a + a * std::tanh((m - a) / a);
  return g < 0 ? -limited : limited;
}
inline constexpr std::array<const char*, 4> kForceNetNames{"pose_force", "stiffness", "damping", "mass"};

struct DynamicsModel {
  int latent_dim = 128;       // d_z
  int pose_dim = 96;          // d_pose
  double frame_rate = 30.0;   // the rollout steps one frame at this rate
  Eigen::VectorXf feature_mean;  // pose_dim: f_pose is standardized before the networks
  Eigen::VectorXf feature_std;   // pose_dim, > 0
  // Standardized features are clamped to [-clip, clip]: motion far outside what the model saw
  // (mocap noise, other skeletons) then cannot drive the networks to absurd forces.
  float feature_clip = 5.0f;
  // The state (z, v) enters the networks clamped per dimension to [-clip, clip] (latent
  // units; infinity: unclamped), so a state far outside training cannot make them
  // extrapolate to absurd forces. The integration itself always uses the true state.
  float state_clip = std::numeric_limits<float>::infinity();
  Integrator integrator = Integrator::kSemiImplicitEuler;
  // Per dimension, the largest |g| the pose force reached on the training frames (empty: no
  // limit, as in files from before it). Within it g is used as it is; beyond it g is limited
  // softly, never past twice the range (limit_pose_force), so motion unlike any in training
  // cannot push the latent with forces no training frame had.
  Eigen::VectorXf pose_force_range;
  // How far from z_ref the latent may go (infinity: anywhere, as in files from before it): a
  // step that would take it farther is shortened along its direction from z_ref, and the
  // velocity becomes the step actually taken. train-dynamics sets it to 1.25 times the farthest
  // a training latent lies from z_ref, so no gain setting takes the latent where the decoder
  // never saw one.
  float latent_radius = std::numeric_limits<float>::infinity();
  Eigen::VectorXf z_ref;         // latent_dim
  MatrixRM latent_bank;          // N x latent_dim (N may be 0)
  // Group -> joint names of the skeleton the model was trained on (empty when unknown); motion
  // on that skeleton is grouped by it rather than by name presets.
  std::map<std::string, std::vector<std::string>> joint_groups;
  std::array<ForceNet, 4> nets;  // indexed by ForceKind

  int input_dim() const { return pose_dim + 2 * latent_dim + 1; }
  // Throws drape::Error naming the first inconsistent or non-finite part.
  void validate() const;
};

}  // namespace drape
