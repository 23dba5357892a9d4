#include "drape/io/rig_file.hpp"

#include <filesystem>
#include <tiny_gltf.h>

#include "drape/io/file.hpp"
#include "animation_format.hpp"
#include "rig_format.hpp"

namespace drape {

Rig parse_rig(const std::vector<unsigned char>& bytes, const std::string& source, const std::string& base_dir) {
  tinygltf::Model model;
  glb::load_model(bytes, source, model, base_dir);
  return glb::read_rig(model, source);
}

namespace {

void load(const std::string& path, tinygltf::Model& model) {
  const std::string bytes = read_file(path, std::size_t(2) << 30, "2 GiB; not a rig Drape can read");
  const std::string dir = std::filesystem::path(path).parent_path().string();
  glb::load_model(std::vector<unsigned char>(bytes.begin(), bytes.end()), path, model, dir.empty() ? "." : dir);
}

}  // namespace

Rig read_rig(const std::string& path) {
  tinygltf::Model model;
  load(path, model);
  return glb::read_rig(model, path);
}

std::pair<Rig, std::vector<RigAnimation>> read_rig_animations(const std::string& path, double fps) {
  tinygltf::Model model;
  load(path, model);
  Rig rig = glb::read_rig(model, path);
  std::vector<RigAnimation> animations = glb::read_animations(model, rig, path, fps);
  return {std::move(rig), std::move(animations)};
}

}  // namespace drape
