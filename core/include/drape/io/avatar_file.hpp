#pragma once
// The avatar file: glTF 2.0 binary whose DRAPE_avatar extension holds the model's tensors
// (as accessors into the binary chunk) and settings. Specified in docs/asset-format.md.
#include <optional>
#include <string>
#include <vector>

#include "drape/avatar/model.hpp"
#include "drape/dynamics/latent_space.hpp"
#include "drape/dynamics/model.hpp"
#include "drape/motion/rig.hpp"

namespace drape {

constexpr int kAvatarFormatVersion = 1;

struct Provenance {
  bool trained = false;
  std::string trained_on;  // data the model learned from; empty when untrained
  std::string command;     // the command that made the file
  std::string created;     // ISO 8601 time
  std::string drape_version;
  std::string note;
};

struct Avatar {
  Provenance provenance;
  std::optional<Rig> rig;  // as glTF nodes, skin and meshes, so any glTF tool opens it
  std::optional<LatentSpace> latents;  // how the latents were extracted (trained models)
  std::optional<DynamicsModel> dynamics;
  // The UV-anchored Gaussians, encoder and decoder; files made before it existed have none and
  // still load for baking. Needs the rig: its template mesh anchors the Gaussians.
  std::optional<GaussianAvatarModel> gaussian_avatar;
};

// Both throw drape::Error naming the file and what is wrong; neither reads out of bounds.
Avatar read_avatar(const std::string& path);
Avatar parse_avatar(const std::vector<unsigned char>& bytes, const std::string& source = "<avatar>");

// Validates, then writes atomically (a failure leaves any existing file untouched).
void write_avatar(const std::string& path, const Avatar& avatar);
std::vector<unsigned char> serialize_avatar(const Avatar& avatar);

}  // namespace drape
