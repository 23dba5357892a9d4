#pragma once
// The scene's meshes as occluders of a splat render: their camera-space depth per pixel, ray-cast
// with Embree, is what RenderOptions::occluder_depth takes. One ray through each pixel centre;
// soft edges come from rendering at a multiple of the resolution and filtering down (the callers
// do that, drape/scene_layer.py).
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "drape/render/splat.hpp"

namespace drape {

// A triangle mesh in world space, viewed from the caller's arrays: vertices n x 3, triangles m x 3
// (indices into the vertices).
struct MeshView {
  std::span<const float> vertices;
  std::span<const std::uint32_t> triangles;
};

// The meshes' bounding volume hierarchy (built once; the meshes are copied into it).
class OccluderScene {
 public:
  // Throws drape::Error naming the mesh at fault: non-finite vertices, an index out of range,
  // arrays that are not whole triples. Meshes without triangles are skipped.
  explicit OccluderScene(const std::vector<MeshView>& meshes);
  ~OccluderScene();
  OccluderScene(OccluderScene&&) noexcept;
  OccluderScene& operator=(OccluderScene&&) noexcept;

  std::size_t triangles() const;

  // Camera-space z (metres along the optical axis) of the nearest surface through each pixel
  // centre, height x width row-major; +inf where a ray meets nothing nearer than `far`, and
  // surfaces nearer than camera.near are passed through (as Blender's clipping does).
  std::vector<float> depth(const PinholeCamera& camera, double far, int threads = 0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace drape
