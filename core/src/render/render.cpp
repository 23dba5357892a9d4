// render_gaussians: checks the inputs' sizes and the camera, then runs project (which checks
// each Gaussian's values) -> bin_tiles -> rasterize.
#include <Eigen/LU>
#include <chrono>
#include <cmath>
#include <sstream>
#include <string>

#include "drape/error.hpp"
#include "stages.hpp"

namespace drape {
namespace {

void check_sizes(const GaussianView& g) {
  const std::size_t n = g.size();
  if (g.sh_degree < 0 || g.sh_degree > 3) throw Error("SH degree must be 0 to 3, not " + std::to_string(g.sh_degree));
  if (g.means.size() != 3 * n || g.rotations.size() != 4 * n || g.scales.size() != 3 * n ||
      g.sh.size() != std::size_t(g.coefficients()) * 3 * n)
    throw Error("Gaussian arrays disagree on the count: " + std::to_string(n) + " opacities, " +
                std::to_string(g.means.size() / 3) + " means, " + std::to_string(g.rotations.size() / 4) +
                " rotations, " + std::to_string(g.scales.size() / 3) + " scales, SH for " +
                std::to_string(g.sh.size() / (std::size_t(g.coefficients()) * 3)));
  if (n > (std::size_t(1) << 31)) throw Error("more than 2^31 Gaussians");
  // Each Gaussian's own values are checked as it is projected (splat::project).
}

void check_options(const PinholeCamera& c, const RenderOptions& o) {
  check_camera(c);
  if (!o.background.allFinite()) throw Error("background colour is not finite");
  if (!o.occluder_depth.empty()) {
    if (o.occluder_depth.size() != std::size_t(c.width) * c.height)
      throw Error("occluder depth must have height x width = " + std::to_string(std::size_t(c.width) * c.height) +
                  " values, not " + std::to_string(o.occluder_depth.size()));
    for (float d : o.occluder_depth)
      if (std::isnan(d)) throw Error("occluder depth holds NaN (use +inf where nothing occludes)");
  }
}

}  // namespace

void check_camera(const PinholeCamera& c) {
  if (c.width < 1 || c.height < 1 || c.width > 16384 || c.height > 16384)
    throw Error("image size " + std::to_string(c.width) + " x " + std::to_string(c.height) + " is outside 1 to 16384");
  for (double v : {c.fx, c.fy})
    if (!(v > 0) || !std::isfinite(v)) throw Error("camera focal lengths must be finite and positive");
  if (!std::isfinite(c.cx) || !std::isfinite(c.cy)) throw Error("camera principal point is not finite");
  if (!(c.near > 0) || !std::isfinite(c.near)) throw Error("camera near plane must be finite and positive");
  if (!c.world_to_camera.allFinite()) throw Error("world_to_camera is not finite");
  const Eigen::Matrix3d R = c.world_to_camera.topLeftCorner<3, 3>();
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-4 || R.determinant() < 0 ||
      (c.world_to_camera.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9)
    throw Error("world_to_camera must be a rigid transform (a rotation and a translation)");
}

namespace {

using Clock = std::chrono::steady_clock;
double milliseconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

struct Prepared {
  int threads;
  Isa isa;  // the kernels' path, for every pass of this render
  std::size_t fixed;
  splat::Projected projected;
  splat::TileBins bins;
  RenderImage image;
};

Prepared prepare(const GaussianView& gaussians, const PinholeCamera& camera, const RenderOptions& options,
                 std::size_t extra_per_gaussian) {
  const int threads = thread_count(options.threads);
  check_sizes(gaussians);
  check_options(camera, options);
  const std::size_t n = gaussians.size(), pixels = std::size_t(camera.width) * camera.height;
  // Per Gaussian: projected (10 floats, two extents), its packed copy for blending (64 bytes),
  // a depth key and its sorting copy, a visible index, a depth-order index and its tile box (in
  // index and in depth order); per pixel the output channels; per tile
  // and thread two counters; and what the caller adds per Gaussian.
  const std::size_t tiles = std::size_t((camera.width + 15) / 16) * std::size_t((camera.height + 15) / 16);
  const std::size_t fixed = n * (12 * sizeof(float) + 64 + 2 * sizeof(std::uint64_t) + 10 * sizeof(std::uint32_t) +
                                 extra_per_gaussian) +
                            pixels * 8 * sizeof(float) + tiles * 2 * std::size_t(threads) * sizeof(std::uint32_t);
  if (fixed > options.memory_limit)
    throw Error("rendering " + std::to_string(n) + " Gaussians at " + std::to_string(camera.width) + " x " +
                std::to_string(camera.height) + " needs " + std::to_string(fixed >> 20) +
                " MiB of working memory, more than the limit of " + std::to_string(options.memory_limit >> 20) + " MiB");
  const auto start = Clock::now();
  const Isa isa = active_isa();
  Prepared p{threads, isa, fixed, splat::project(gaussians, camera, options.antialiased, threads, isa), {}, {}};
  const auto projected = Clock::now();
  p.bins = splat::bin_tiles(p.projected, camera.width, camera.height, options.memory_limit - fixed, threads);
  RenderImage& out = p.image;
  out.stage_ms.project = milliseconds(start, projected);
  out.stage_ms.sort = p.bins.sort_ms;
  out.stage_ms.bin = milliseconds(projected, Clock::now()) - p.bins.sort_ms;
  out.width = camera.width;
  out.height = camera.height;
  for (auto* channel : {&out.alpha, &out.depth, &out.median_depth}) channel->resize(pixels);  // blending writes each
  out.rgb.resize(3 * pixels);
  out.visible = p.projected.visible;
  out.intersections = p.bins.ids.size();
  out.memory_bytes = fixed + (p.bins.ids.size() + p.bins.offsets.size()) * sizeof(std::uint32_t);
  return p;
}

}  // namespace

// The forward render's working state, and what it was rendered with (to refuse another's).
struct RenderState::Data {
  Prepared prepared;  // its image keeps only the expected depth, which the backward pass reads
  splat::Trace trace;
  std::size_t gaussians = 0;
  int sh_degree = 0;
  PinholeCamera camera;
  bool antialiased = false;
  std::vector<float> occluder_depth;
  // The same render: everything the kept projection, lists and trace depend on but the
  // Gaussians' values (which the autograd function's saved tensors guard).
  bool matches(const GaussianView& g, const PinholeCamera& c, const RenderOptions& o) const {
    return gaussians == g.size() && sh_degree == g.sh_degree && camera.width == c.width && camera.height == c.height &&
           camera.fx == c.fx && camera.fy == c.fy && camera.cx == c.cx && camera.cy == c.cy && camera.near == c.near &&
           camera.world_to_camera == c.world_to_camera && antialiased == o.antialiased &&
           occluder_depth == o.occluder_depth;
  }
};

RenderState::RenderState() = default;
RenderState::~RenderState() = default;
RenderState::RenderState(RenderState&&) noexcept = default;
RenderState& RenderState::operator=(RenderState&&) noexcept = default;

struct RenderStateAccess {
  static const RenderState::Data* data(const RenderState& s) { return s.data_.get(); }
};

namespace {

void check_image_gradient(std::span<const float> g, std::size_t size, const char* name) {
  if (!g.empty() && g.size() != size)
    throw Error(std::string("the gradient of ") + name + " must have " + std::to_string(size) + " values, not " +
                std::to_string(g.size()));
  for (float v : g)
    if (!std::isfinite(v)) throw Error(std::string("the gradient of ") + name + " is not finite");
}

}  // namespace

RenderImage render_gaussians(const GaussianView& gaussians, const PinholeCamera& camera, const RenderOptions& options) {
  return render_gaussians(gaussians, camera, options, nullptr);
}

RenderImage render_gaussians(const GaussianView& gaussians, const PinholeCamera& camera, const RenderOptions& options,
                             RenderState* keep) {
  Prepared p = prepare(gaussians, camera, options, 0);
  const std::size_t pixels = std::size_t(camera.width) * camera.height;
  splat::Trace trace;
  if (keep) trace = {PooledVector<float>(pixels), PooledVector<std::uint32_t>(pixels)};
  const auto start = Clock::now();
  splat::rasterize(p.projected, p.bins, camera, options, p.threads, p.isa, p.image, keep ? &trace : nullptr);
  p.image.stage_ms.blend = milliseconds(start, Clock::now());
  if (!keep) return std::move(p.image);
  RenderImage image = std::move(p.image);
  auto data = std::make_unique<RenderState::Data>();
  data->prepared = std::move(p);
  data->prepared.image.depth = image.depth;
  data->trace = std::move(trace);
  data->gaussians = gaussians.size(), data->sh_degree = gaussians.sh_degree;
  data->camera = camera;
  data->antialiased = options.antialiased, data->occluder_depth = options.occluder_depth;
  keep->data_ = std::move(data);
  return image;
}

GaussianGradients render_gaussians_backward(const GaussianView& gaussians, const PinholeCamera& camera,
                                            const RenderOptions& options, std::span<const float> d_rgb,
                                            std::span<const float> d_alpha, std::span<const float> d_depth,
                                            const RenderState* forward) {
  const std::size_t pixels = std::size_t(std::max(0, camera.width)) * std::max(0, camera.height);
  check_image_gradient(d_rgb, 3 * pixels, "rgb");
  check_image_gradient(d_alpha, pixels, "alpha");
  check_image_gradient(d_depth, pixels, "depth");
  // Per thread, the projected gradients; once, the Gaussians' own.
  const int threads = thread_count(options.threads);
  const std::size_t extra = sizeof(float) * (std::size_t(threads) * splat::kProjectedGrads + 11 +
                                             3 * std::size_t(gaussians.coefficients()));
  const RenderState::Data* kept = forward ? RenderStateAccess::data(*forward) : nullptr;
  if (forward && !kept) throw Error("the render state holds no forward render");
  if (kept && !kept->matches(gaussians, camera, options))
    throw Error("the render state is of another render (" + std::to_string(kept->gaussians) + " Gaussians at " +
                std::to_string(kept->camera.width) + " x " + std::to_string(kept->camera.height) +
                ", or another camera, occluders or antialiasing), not of these inputs");
  Prepared computed;
  splat::Trace computed_trace;
  if (!kept) {
    computed = prepare(gaussians, camera, options, extra);
    computed_trace = {PooledVector<float>(pixels), PooledVector<std::uint32_t>(pixels)};
    splat::rasterize(computed.projected, computed.bins, camera, options, computed.threads, computed.isa, computed.image,
                     &computed_trace);
  } else {  // the arrays the gradients are pulled back through, and the backward's own memory
    check_sizes(gaussians);
    check_options(camera, options);
    if (extra * gaussians.size() > options.memory_limit)
      throw Error("the backward pass of " + std::to_string(gaussians.size()) + " Gaussians needs " +
                  std::to_string((extra * gaussians.size()) >> 20) + " MiB of working memory, more than the limit of " +
                  std::to_string(options.memory_limit >> 20) + " MiB");
  }
  const Prepared& p = kept ? kept->prepared : computed;
  const splat::Trace& trace = kept ? kept->trace : computed_trace;
  const RenderImage& image = p.image;
  GaussianGradients out;
  std::size_t buffers = 0;
  const PooledVector<float> projected_grads = splat::rasterize_backward(
      p.projected, p.bins, camera, options, threads, p.isa, image, trace, d_rgb.empty() ? nullptr : d_rgb.data(),
      d_alpha.empty() ? nullptr : d_alpha.data(), d_depth.empty() ? nullptr : d_depth.data(), buffers);
  splat::project_backward(gaussians, camera, options.antialiased, p.projected, projected_grads, threads, p.isa, out);
  out.memory_bytes = image.memory_bytes + buffers + pixels * 2 * sizeof(float) +
                     sizeof(float) * (gaussians.size() * 11 + gaussians.sh.size());
  return out;
}

}  // namespace drape
