// Stage 1: each Gaussian's projection (project_one.hpp), its checks, its opacity-aware extent
// and culling, by the kernel of the instruction set in use (project_kernel.cpp, built once per
// set).
#include <Eigen/Core>
#include <atomic>
#include <cmath>
#include <string>

#include "blend_span.hpp"
#include "drape/error.hpp"
#include "project_kernel.hpp"
#include "stages.hpp"

namespace drape::splat {

namespace kernel_portable { extern const ProjectKernels project; }
namespace kernel_avx2 { extern const ProjectKernels project; }
namespace kernel_avx512 { extern const ProjectKernels project; }

namespace {

// The checks the kernel makes, one Gaussian at a time, to name the one that fails them.
void check_gaussian(const GaussianView& g, std::size_t i) {
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(g.means[3 * i + k])) throw Error("Gaussian " + std::to_string(i) + ": its mean is not finite");
    const float s = g.scales[3 * i + k];
    if (!(s > 0) || !std::isfinite(s)) throw Error("Gaussian " + std::to_string(i) + ": its scales must be finite and positive");
  }
  float q2 = 0;
  for (int k = 0; k < 4; ++k) {
    const float q = g.rotations[4 * i + k];
    if (!std::isfinite(q)) throw Error("Gaussian " + std::to_string(i) + ": its rotation is not finite");
    q2 += q * q;
  }
  if (!(q2 > 1e-12f)) throw Error("Gaussian " + std::to_string(i) + ": its rotation quaternion is zero");
  const float o = g.opacities[i];
  if (!(o >= 0 && o <= 1)) throw Error("Gaussian " + std::to_string(i) + ": its opacity must lie in [0, 1]");
  const std::size_t k = std::size_t(g.coefficients()) * 3;
  for (std::size_t j = 0; j < k; ++j)
    if (!std::isfinite(g.sh[k * i + j])) throw Error("Gaussian " + std::to_string(i) + ": its SH coefficients are not finite");
}

// The packed copy of the visible Gaussians, its span terms in double (set_span_terms).
PooledVector<Packed> pack(const Projected& p, int threads) {
  const std::size_t n = p.extent_x.size();
  PooledVector<Packed> packed(n);  // every visible one's written below
  constexpr std::size_t kChunk = 16384;
  parallel_for((n + kChunk - 1) / kChunk, threads, [&](std::size_t chunk, int) {
    for (std::size_t i = chunk * kChunk; i < std::min(n, (chunk + 1) * kChunk); ++i) {
      if (!p.visible_at(i)) continue;  // in no tile's list
      Packed& q = packed[i];
      q = {p.x[i], p.y[i], p.conic_a[i], p.conic_b[i], p.conic_c[i], p.opacity[i], p.depth[i],
           p.rgb[3 * i], p.rgb[3 * i + 1], p.rgb[3 * i + 2], 0, 0, 0, 0, p.extent_y[i]};
      set_span_terms(q, reach_of(p.opacity[i]));
    }
  });
  return packed;
}

}  // namespace

CameraConstants camera_constants(const PinholeCamera& c) {
  CameraConstants k;
  const Eigen::Matrix3f W = c.world_to_camera.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f T = c.world_to_camera.topRightCorner<3, 1>().cast<float>(), centre = -(W.transpose() * T);
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 3; ++col) k.W[r][col] = W(r, col);
    k.T[r] = T[r];
    k.centre[r] = centre[r];
  }
  k.fx = float(c.fx), k.fy = float(c.fy), k.cx = float(c.cx), k.cy = float(c.cy), k.near = float(c.near);
  k.lim_x0 = -(k.cx + 0.3f * c.width) / k.fx, k.lim_x1 = (c.width - k.cx + 0.3f * c.width) / k.fx;
  k.lim_y0 = -(k.cy + 0.3f * c.height) / k.fy, k.lim_y1 = (c.height - k.cy + 0.3f * c.height) / k.fy;
  k.width = c.width, k.height = c.height;
  return k;
}

const ProjectKernels& project_kernels(Isa isa, Isa* built) {
  return table_for<ProjectKernels>(isa, kernel_portable::project, DRAPE_WIDER_KERNELS(, project), built);
}

Projected project(const GaussianView& g, const PinholeCamera& camera, bool antialiased, int threads, Isa isa) {
  const std::size_t n = g.size();
  const CameraConstants cam = camera_constants(camera);
  Projected p;
  for (auto* v : {&p.x, &p.y, &p.depth, &p.conic_a, &p.conic_b, &p.conic_c, &p.opacity}) v->resize(n);
  p.rgb.resize(3 * n);
  p.extent_x.resize(n);
  p.extent_y.resize(n);
  const ProjectArgs args{g.means.data(), g.rotations.data(), g.scales.data(), g.opacities.data(), g.sh.data(),
                         g.sh_degree, &cam, kDilation, antialiased,
                         p.x.data(), p.y.data(), p.depth.data(), p.conic_a.data(), p.conic_b.data(), p.conic_c.data(),
                         p.opacity.data(), p.rgb.data(), p.extent_x.data(), p.extent_y.data()};
  const ProjectRange range = project_kernels(isa).project;
  constexpr std::size_t kChunk = 4096;
  std::atomic<std::size_t> visible{0};
  const std::size_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<std::string> errors(chunks);  // the first bad Gaussian of each chunk
  parallel_for(chunks, threads, [&](std::size_t chunk, int) {
    const std::size_t begin = chunk * kChunk, end = std::min(n, begin + kChunk);
    const long seen = range(args, begin, end);
    if (seen >= 0) {
      visible += std::size_t(seen);
      return;
    }
    for (std::size_t i = begin; i < end && errors[chunk].empty(); ++i) {
      try {
        check_gaussian(g, i);
      } catch (const Error& e) {
        errors[chunk] = e.what();
      }
    }
    if (errors[chunk].empty()) errors[chunk] = "a Gaussian in " + std::to_string(begin) + " to " +
                                               std::to_string(end - 1) + " has a value out of range";
  });
  for (const std::string& e : errors)
    if (!e.empty()) throw Error(e);
  p.visible = visible;
  p.packed = pack(p, threads);
  return p;
}

}  // namespace drape::splat

namespace drape {

const char* project_path() { return path_chosen(splat::project_kernels); }

}  // namespace drape
