#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "drape/dynamics/model.hpp"
#include "drape/error.hpp"
#include "drape/motion/joint_groups.hpp"

namespace drape {
namespace {

void check_finite(const float* data, Eigen::Index n, const std::string& what) {
  for (Eigen::Index i = 0; i < n; ++i)
    if (!std::isfinite(data[i])) throw Error(what + " holds a non-finite value at index " + std::to_string(i));
}

}  // namespace

Integrator integrator_from_name(const std::string& name) {
  for (std::size_t i = 0; i < kIntegratorNames.size(); ++i)
    if (name == kIntegratorNames[i]) return Integrator(i);
  throw Error("integrator '" + name + "' is not one Drape knows (" + kIntegratorNames[0] + ", " + kIntegratorNames[1] + ")");
}

void DynamicsModel::validate() const {
  if (latent_dim < 1 || latent_dim > 65536) throw Error("latent size " + std::to_string(latent_dim) + " is out of range");
  if (pose_dim != 96) throw Error("pose feature size is " + std::to_string(pose_dim) + ", Drape's features have 96");
  if (!(frame_rate > 0) || !std::isfinite(frame_rate) || frame_rate > 10000)
    throw Error("frame rate " + (std::ostringstream() << frame_rate).str() + " is out of range (0, 10000]");
  if (feature_mean.size() != pose_dim || feature_std.size() != pose_dim)
    throw Error("pose feature statistics must have " + std::to_string(pose_dim) + " entries");
  check_finite(feature_mean.data(), feature_mean.size(), "pose feature mean");
  check_finite(feature_std.data(), feature_std.size(), "pose feature std");
  if ((feature_std.array() <= 0).any()) throw Error("pose feature std must be positive");
  if (!(feature_clip > 0) || !std::isfinite(feature_clip)) throw Error("pose feature clip must be positive");
  if (!(state_clip > 0)) throw Error("state clip must be positive (or infinite: no clamp)");
  if (!(latent_radius > 0)) throw Error("the latent radius must be positive (or infinite: no limit)");
  if (pose_force_range.size() != 0) {
    if (pose_force_range.size() != latent_dim)
      throw Error("the pose force range must have " + std::to_string(latent_dim) + " entries");
    check_finite(pose_force_range.data(), pose_force_range.size(), "pose force range");
    if ((pose_force_range.array() <= 0).any()) throw Error("the pose force range must be positive");
  }
  if (z_ref.size() != latent_dim) throw Error("z_ref must have " + std::to_string(latent_dim) + " entries");
  check_finite(z_ref.data(), z_ref.size(), "z_ref");
  if (latent_bank.rows() > 0 && latent_bank.cols() != latent_dim)
    throw Error("latent bank rows must have " + std::to_string(latent_dim) + " entries");
  check_finite(latent_bank.data(), latent_bank.size(), "latent bank");
  if (!joint_groups.empty()) {
    if (joint_groups.size() != kGroupNames.size()) throw Error("the model's joint groups must list all 14 groups");
    for (const auto& [group, joints] : joint_groups) {
      if (std::find(kGroupNames.begin(), kGroupNames.end(), group) == kGroupNames.end())
        throw Error("the model's joint groups name an unknown group '" + group + "'");
      if (joints.empty()) throw Error("the model's joint group '" + group + "' is empty");
    }
  }
  for (int n = 0; n < 4; ++n) {
    const ForceNet& net = nets[n];
    const std::string name = std::string("network '") + kForceNetNames[n] + "'";
    if (net.layers.size() < 1 || net.layers.size() > 64) throw Error(name + " needs between 1 and 64 layers");
    if (net.positive != (n != kPoseForce)) throw Error(name + " has the wrong output activation");
    Eigen::Index in = input_dim();
    for (std::size_t l = 0; l < net.layers.size(); ++l) {
      const Dense& d = net.layers[l];
      const std::string layer = name + " layer " + std::to_string(l);
      if (d.weight.cols() != in)
        throw Error(layer + " takes " + std::to_string(d.weight.cols()) + " inputs, expected " + std::to_string(in));
      if (d.weight.rows() < 1 || d.bias.size() != d.weight.rows()) throw Error(layer + " bias does not match its weight");
      check_finite(d.weight.data(), d.weight.size(), layer + " weight");
      check_finite(d.bias.data(), d.bias.size(), layer + " bias");
      in = d.weight.rows();
    }
    if (in != latent_dim) throw Error(name + " outputs " + std::to_string(in) + " values, expected " + std::to_string(latent_dim));
  }
}

}  // namespace drape
