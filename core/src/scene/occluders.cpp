#include "drape/scene/occluders.hpp"

#include <embree3/rtcore.h>

#include <cmath>
#include <limits>
#include <mutex>
#include <string>

#include "../common/parallel.hpp"
#include "drape/error.hpp"

namespace drape {

struct OccluderScene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::size_t triangles = 0;
  std::mutex lock;
  std::string failure;  // Embree's first error message, if any

  // Throws the error Embree reported since the last check (Embree reports through a callback).
  void check(const char* doing) {
    std::string message;
    {
      const std::lock_guard<std::mutex> guard(lock);
      message.swap(failure);
    }
    if (!message.empty()) throw Error(std::string("Embree failed ") + doing + ": " + message);
  }

  static void on_error(void* user, RTCError, const char* message) {
    auto* impl = static_cast<Impl*>(user);
    const std::lock_guard<std::mutex> guard(impl->lock);
    if (impl->failure.empty()) impl->failure = message ? message : "unknown error";
  }

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

namespace {

void check_mesh(const MeshView& m, std::size_t index) {
  const std::string name = "occluder mesh " + std::to_string(index);
  if (m.vertices.size() % 3 || m.triangles.size() % 3)
    throw Error(name + ": vertices and triangles must be whole triples (n x 3 arrays)");
  const std::size_t n = m.vertices.size() / 3;
  if (n > std::numeric_limits<std::uint32_t>::max() || m.triangles.size() / 3 > std::numeric_limits<std::uint32_t>::max())
    throw Error(name + ": more than 2^32 vertices or triangles");
  for (float v : m.vertices)
    if (!std::isfinite(v)) throw Error(name + ": a vertex is not finite");
  for (std::uint32_t i : m.triangles)
    if (i >= n) throw Error(name + ": triangle index " + std::to_string(i) + " is out of range (" + std::to_string(n) +
                            " vertices)");
}

}  // namespace

OccluderScene::OccluderScene(const std::vector<MeshView>& meshes) : impl_(std::make_unique<Impl>()) {
  for (std::size_t i = 0; i < meshes.size(); ++i) check_mesh(meshes[i], i);
  Impl& s = *impl_;
  s.device = rtcNewDevice("verbose=0");
  if (!s.device) throw Error("Embree could not start (rtcNewDevice failed)");
  rtcSetDeviceErrorFunction(s.device, Impl::on_error, &s);
  s.scene = rtcNewScene(s.device);
  for (const MeshView& m : meshes) {
    const std::size_t n = m.vertices.size() / 3, t = m.triangles.size() / 3;
    if (!t) continue;
    RTCGeometry geometry = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Embree's own buffers: they carry the padding its vector loads read past the last vertex.
    auto* vertices = static_cast<float*>(
        rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), n));
    auto* indices = static_cast<std::uint32_t*>(
        rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(std::uint32_t), t));
    if (vertices && indices) {
      std::copy(m.vertices.begin(), m.vertices.end(), vertices);
      std::copy(m.triangles.begin(), m.triangles.end(), indices);
      rtcCommitGeometry(geometry);
      rtcAttachGeometry(s.scene, geometry);
    }
    rtcReleaseGeometry(geometry);
    s.check("to take a mesh");
    s.triangles += t;
  }
  rtcCommitScene(s.scene);
  s.check("to build the scene's hierarchy");
}

OccluderScene::~OccluderScene() = default;
OccluderScene::OccluderScene(OccluderScene&&) noexcept = default;
OccluderScene& OccluderScene::operator=(OccluderScene&&) noexcept = default;

std::size_t OccluderScene::triangles() const { return impl_ ? impl_->triangles : 0; }

std::vector<float> OccluderScene::depth(const PinholeCamera& camera, double far, int threads) const {
  if (!impl_) throw Error("this occluder scene was moved from");
  check_camera(camera);
  if (!(far > camera.near)) throw Error("the far clipping distance must lie beyond the near one");
  const Eigen::Matrix3d camera_to_world = camera.world_to_camera.topLeftCorner<3, 3>().transpose();
  const Eigen::Vector3d origin = -camera_to_world * camera.world_to_camera.topRightCorner<3, 1>();
  const std::size_t width = std::size_t(camera.width);
  std::vector<float> out(width * std::size_t(camera.height), std::numeric_limits<float>::infinity());
  if (!impl_->triangles) return out;
  // Rays whose direction has camera-space z = 1, so that the hit distance t is the depth itself.
  parallel_for(std::size_t(camera.height), thread_count(threads), [&](std::size_t row, int) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    for (std::size_t col = 0; col < width; ++col) {
      const Eigen::Vector3d d = camera_to_world * Eigen::Vector3d((double(col) + 0.5 - camera.cx) / camera.fx,
                                                                  (double(row) + 0.5 - camera.cy) / camera.fy, 1.0);
      RTCRayHit hit{};
      hit.ray.org_x = float(origin.x());
      hit.ray.org_y = float(origin.y());
      hit.ray.org_z = float(origin.z());
      hit.ray.dir_x = float(d.x());
      hit.ray.dir_y = float(d.y());
      hit.ray.dir_z = float(d.z());
      hit.ray.tnear = float(camera.near);
      hit.ray.tfar = std::isfinite(far) ? float(far) : std::numeric_limits<float>::infinity();
      hit.ray.mask = ~0u;
      hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      hit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(impl_->scene, &context, &hit);
      if (hit.hit.geomID != RTC_INVALID_GEOMETRY_ID) out[row * width + col] = hit.ray.tfar;
    }
  });
  impl_->check("to trace the depth rays");
  return out;
}

}  // namespace drape
