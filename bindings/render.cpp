// Render: the splat renderer, forward and backward, numpy in and out.
#include <pybind11/stl.h>

#include <optional>

#include "bindings.hpp"
#include "convert.hpp"
#include "drape/render/depth_order.hpp"
#include "drape/render/splat.hpp"

namespace py = pybind11;

namespace drape {
namespace {

std::vector<float> copy_of(const FloatArray& a) { return std::vector<float>(a.data(), a.data() + a.size()); }

// Views of numpy's memory, alive for the call (pybind11 holds any converted copy). The core
// reads them with the GIL released: as with numpy's own GIL-free operations, another thread
// writing to them meanwhile gets an undefined image.
GaussianView cloud_of(const FloatArray& means, const FloatArray& rotations, const FloatArray& scales,
                      const FloatArray& opacities, const FloatArray& sh) {
  const long n = long(opacities.size());
  check_shape(opacities, {n}, "opacities");
  check_shape(means, {n, 3}, "means");
  check_shape(rotations, {n, 4}, "rotations");
  check_shape(scales, {n, 3}, "scales");
  if (sh.ndim() != 3 || sh.shape(0) != n || sh.shape(2) != 3)
    throw Error("sh must have shape (n, coefficients, 3), n the number of Gaussians");
  GaussianView g;
  const long k = long(sh.shape(1));
  g.sh_degree = k == 1 ? 0 : k == 4 ? 1 : k == 9 ? 2 : k == 16 ? 3 : -1;
  if (g.sh_degree < 0) throw Error("sh must hold 1, 4, 9 or 16 coefficients per channel (degree 0 to 3), not " +
                                   std::to_string(k));
  const auto view = [](const FloatArray& a) { return std::span<const float>(a.data(), std::size_t(a.size())); };
  g.means = view(means);
  g.rotations = view(rotations);
  g.scales = view(scales);
  g.opacities = view(opacities);
  g.sh = view(sh);
  return g;
}

RenderOptions options_of(std::array<float, 3> background, bool antialiased, const std::optional<FloatArray>& occluder,
                         int threads, std::size_t memory_limit, int width, int height) {
  RenderOptions o;
  o.background = Eigen::Vector3f(background[0], background[1], background[2]);
  o.antialiased = antialiased;
  if (occluder) {
    check_shape(*occluder, {height, width}, "occluder_depth");
    o.occluder_depth = copy_of(*occluder);
  }
  o.threads = threads;
  o.memory_limit = memory_limit;
  return o;
}

// A gradient as an array shaped as its parameter.
py::array_t<float> shaped(PooledVector<float>&& v, const py::array& like) {
  return owning_array(std::move(v), std::vector<py::ssize_t>(like.shape(), like.shape() + like.ndim()));
}

// Binds a call whose leading arguments are the Gaussians, the camera and the render options.
template <class F, class... More>
void def_render_call(py::module_& m, const char* name, F&& f, const char* doc, More&&... more) {
  m.def(name, std::forward<F>(f), py::arg("means"), py::arg("rotations"), py::arg("scales"), py::arg("opacities"),
        py::arg("sh"), py::arg("K"), py::arg("world_to_camera"), py::arg("width"), py::arg("height"),
        py::arg("near") = 0.01, py::arg("background") = std::array<float, 3>{0, 0, 0}, py::arg("antialiased") = false,
        py::arg("occluder_depth") = py::none(), py::arg("threads") = 0,
        py::arg("memory_limit") = std::size_t(8) << 30, std::forward<More>(more)..., doc);
}

}  // namespace

void bind_render(py::module_& m) {
  py::class_<RenderState>(m, "RenderState",
                          "What render_gaussians(keep_state=True) keeps for render_gaussians_backward of the same "
                          "inputs (projection, tile lists, each pixel's trace), so the backward pass need not "
                          "compute them again.");
  m.def(
      "back_to_front",
      [](const FloatArray& means, std::array<float, 3> forward) {
        check_shape(means, {-1, 3}, "means");
        const std::span<const float> view(means.data(), std::size_t(means.size()));
        PooledVector<std::uint32_t> order;
        {
          py::gil_scoped_release release;
          order = back_to_front(view, Eigen::Vector3f(forward[0], forward[1], forward[2]));
        }
        py::array_t<std::uint32_t> out(py::ssize_t(order.size()));
        std::copy(order.begin(), order.end(), out.mutable_data());
        return out;
      },
      py::arg("means"), py::arg("forward"),
      "Indices of the Gaussians from the farthest to the nearest along the unit view direction `forward` "
      "(the order back-to-front blending draws them in).");
  def_render_call(
      m, "render_gaussians",
      [](const FloatArray& means, const FloatArray& rotations, const FloatArray& scales, const FloatArray& opacities,
         const FloatArray& sh, const DoubleArray& K, const DoubleArray& world_to_camera, int width, int height,
         double near, std::array<float, 3> background, bool antialiased, const std::optional<FloatArray>& occluder_depth,
         int threads, std::size_t memory_limit, bool keep_state) {
        const GaussianView g = cloud_of(means, rotations, scales, opacities, sh);
        const PinholeCamera c = camera_of(K, world_to_camera, width, height, near);
        const RenderOptions o = options_of(background, antialiased, occluder_depth, threads, memory_limit, width, height);
        RenderImage img;
        auto state = keep_state ? std::make_unique<RenderState>() : nullptr;
        {
          py::gil_scoped_release release;
          img = render_gaussians(g, c, o, state.get());
        }
        py::dict out;
        if (state) out["state"] = py::cast(std::move(state));
        out["rgb"] = image_array(std::move(img.rgb), height, width, 3);
        out["alpha"] = image_array(std::move(img.alpha), height, width, 1);
        out["depth"] = image_array(std::move(img.depth), height, width, 1);
        out["median_depth"] = image_array(std::move(img.median_depth), height, width, 1);
        out["visible"] = img.visible;
        out["intersections"] = img.intersections;
        out["memory_bytes"] = img.memory_bytes;
        py::dict stages;
        stages["project"] = img.stage_ms.project;
        stages["sort"] = img.stage_ms.sort;
        stages["bin"] = img.stage_ms.bin;
        stages["blend"] = img.stage_ms.blend;
        out["stage_ms"] = stages;
        return out;
      },
      "Renders 3D Gaussians (core/include/drape/render/splat.hpp): a dict of rgb, alpha, depth, median_depth and "
      "stats, and with keep_state its RenderState for the backward pass.",
      py::arg("keep_state") = false);
  def_render_call(
      m, "render_gaussians_backward",
      [](const FloatArray& means, const FloatArray& rotations, const FloatArray& scales, const FloatArray& opacities,
         const FloatArray& sh, const DoubleArray& K, const DoubleArray& world_to_camera, int width, int height,
         double near, std::array<float, 3> background, bool antialiased, const std::optional<FloatArray>& occluder_depth,
         int threads, std::size_t memory_limit, const std::optional<FloatArray>& grad_rgb,
         const std::optional<FloatArray>& grad_alpha, const std::optional<FloatArray>& grad_depth,
         const RenderState* state) {
        const GaussianView g = cloud_of(means, rotations, scales, opacities, sh);
        const PinholeCamera c = camera_of(K, world_to_camera, width, height, near);
        const RenderOptions o = options_of(background, antialiased, occluder_depth, threads, memory_limit, width, height);
        // Read in place with the GIL released, as the Gaussians are: the arguments hold them.
        const auto grad = [&](const std::optional<FloatArray>& a, std::vector<long> shape, const char* name) {
          if (!a) return std::span<const float>();
          check_shape(*a, shape, name);
          return std::span<const float>(a->data(), std::size_t(a->size()));
        };
        const std::span<const float> d_rgb = grad(grad_rgb, {height, width, 3}, "grad_rgb"),
                                     d_alpha = grad(grad_alpha, {height, width}, "grad_alpha"),
                                     d_depth = grad(grad_depth, {height, width}, "grad_depth");
        GaussianGradients r;
        {
          py::gil_scoped_release release;
          r = render_gaussians_backward(g, c, o, d_rgb, d_alpha, d_depth, state);
        }
        py::dict out;
        out["means"] = shaped(std::move(r.means), means);
        out["rotations"] = shaped(std::move(r.rotations), rotations);
        out["scales"] = shaped(std::move(r.scales), scales);
        out["opacities"] = shaped(std::move(r.opacities), opacities);
        out["sh"] = shaped(std::move(r.sh), sh);
        out["memory_bytes"] = r.memory_bytes;
        return out;
      },
      "Gradients of a loss through render_gaussians from its image gradients: a dict shaped as the inputs. `state`, "
      "kept by the forward render of the same inputs, spares computing the forward pass again.",
      py::arg("grad_rgb") = py::none(), py::arg("grad_alpha") = py::none(), py::arg("grad_depth") = py::none(),
      py::arg("state") = py::none());
}

}  // namespace drape
