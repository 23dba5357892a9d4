#pragma once
// The residual latent space (paper Sec. 3.2): z = (W (f - mu_f) - mu_z) / (sigma_z + eps),
// where f is the extractor's feature of a capture frame (the frontal view's by default).
// Training-time only: it defines what the dynamics model's latents mean and lets captures be
// turned into latent trajectories; rollouts never need it.
#include <map>
#include <string>

#include "drape/dynamics/model.hpp"

namespace drape {

struct LatentSpace {
  std::string extractor;                  // the feature extractor's name (the Python registry's)
  std::map<std::string, double> settings;  // its numeric settings (crop size, window, ...)
  Eigen::VectorXf feature_mean;           // D: mu_f
  MatrixRM projection;                    // d_z x D: W (PCA components)
  Eigen::VectorXf latent_mean;            // d_z: mu_z
  Eigen::VectorXf latent_std;             // d_z: sigma_z (>= 0)
  float epsilon = 1e-6f;

  int latent_dim() const { return int(projection.rows()); }
  int feature_dim() const { return int(projection.cols()); }
  // Throws drape::Error naming the first inconsistent or non-finite part.
  void validate() const;
};

}  // namespace drape
