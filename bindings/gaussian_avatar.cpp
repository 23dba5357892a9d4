// The Gaussian avatar: its model (config, texels, named tensors), the decoder, and the posed
// Gaussians for frames of motion.
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "convert.hpp"
#include "drape/avatar/decoder.hpp"
#include "drape/avatar/gaussian_avatar.hpp"

namespace py = pybind11;

namespace drape {
namespace {

GaussianAvatarModel make_model(const std::string& config_json, const IntArray& texels, const py::dict& tensors,
                               int template_mesh, bool trained) {
  GaussianAvatarModel m;
  m.trained = trained;
  m.config = decoder_config_from_json(config_json);
  m.template_mesh = template_mesh;
  check_shape(texels, {-1}, "texels");
  m.texels.assign(texels.data(), texels.data() + texels.size());
  TensorMap named;
  for (const auto& [key, value] : tensors) {
    const FloatArray a = FloatArray::ensure(value);
    if (!a) throw Error("tensor '" + py::cast<std::string>(key) + "' is not a float array");
    NamedTensor t;
    for (py::ssize_t i = 0; i < a.ndim(); ++i) t.shape.push_back(long(a.shape(i)));
    t.values.assign(a.data(), a.data() + a.size());
    named.emplace(py::cast<std::string>(key), std::move(t));
  }
  m.tensors = std::make_shared<const TensorMap>(std::move(named));
  m.validate();
  return m;
}

py::array_t<float> rows(const MatrixRM& m) { return from_matrix(m, {m.rows(), m.cols()}); }

// Clouds of equal size stacked along a first axis: means (F, N, 3), ..., sh (F, N, K, 3).
py::dict stacked(const std::vector<GaussianCloud>& clouds, bool batch) {
  const py::ssize_t F = py::ssize_t(clouds.size()), N = clouds.empty() ? 0 : py::ssize_t(clouds[0].size());
  const int K = clouds.empty() ? 1 : clouds[0].coefficients();
  const auto array = [&](auto member, std::vector<py::ssize_t> shape) {
    if (batch) shape.insert(shape.begin(), F);
    py::array_t<float> out(shape);
    float* p = out.mutable_data();
    for (const GaussianCloud& g : clouds) p = std::copy((g.*member).begin(), (g.*member).end(), p);
    return out;
  };
  py::dict d;
  d["means"] = array(&GaussianCloud::means, {N, 3});
  d["rotations"] = array(&GaussianCloud::rotations, {N, 4});
  d["scales"] = array(&GaussianCloud::scales, {N, 3});
  d["opacities"] = array(&GaussianCloud::opacities, {N});
  d["sh"] = array(&GaussianCloud::sh, {N, K, 3});
  return d;
}

}  // namespace

void bind_gaussian_avatar(py::module_& m) {
  py::class_<GaussianAvatarModel>(m, "GaussianAvatarModel")
      .def(py::init(&make_model), py::arg("config_json"), py::arg("texels"), py::arg("tensors"),
           py::arg("template_mesh") = 0, py::arg("trained") = false,
           "Validated: every tensor the config implies, with its shape, and no other (names as the PyTorch "
           "GaussianAvatar's parameters).")
      .def_property_readonly("config_json", [](const GaussianAvatarModel& a) { return decoder_config_to_json(a.config); })
      .def_property_readonly("trained", [](const GaussianAvatarModel& a) { return a.trained; })
      .def_property_readonly("template_mesh", [](const GaussianAvatarModel& a) { return a.template_mesh; })
      .def_property_readonly("texels", [](const GaussianAvatarModel& a) { return from_ints(a.texels); })
      .def_property_readonly("gaussians", &GaussianAvatarModel::gaussians)
      .def("tensor_names", [](const GaussianAvatarModel& a) {
        std::vector<std::string> names;
        for (const auto& [name, t] : *a.tensors) names.push_back(name);
        return names;
      })
      .def("tensor", [](const GaussianAvatarModel& a, const std::string& name) {
        const NamedTensor& t = a.tensor(name);
        std::vector<py::ssize_t> shape(t.shape.begin(), t.shape.end());
        py::array_t<float> out(shape);
        std::copy(t.values.begin(), t.values.end(), out.mutable_data());
        return out;
      });

  py::class_<AvatarDecoder>(m, "AvatarDecoder")
      .def(py::init([](const GaussianAvatarModel& model) { return AvatarDecoder(model); }), py::arg("model"))
      .def(
          "run",
          [](const AvatarDecoder& d, const FloatArray& pose_input, const FloatArray& z, int threads, bool stages) {
            check_shape(pose_input, {6L * d.model().config.joints}, "pose_input");
            check_shape(z, {long(d.model().config.latent_dim)}, "z");
            const std::vector<float> p(pose_input.data(), pose_input.data() + pose_input.size());
            const std::vector<float> zs(z.data(), z.data() + z.size());
            DecoderStages s;
            {
              py::gil_scoped_release release;
              s = d.run(p, zs, threads, stages);
            }
            py::dict out;
            const long size = d.model().config.uv_size;
            out["maps"] = from_matrix(s.maps, {size, size, s.maps.cols()});
            if (stages) {
              out["driving"] = rows(s.driving);
              out["tokens"] = rows(s.tokens);
              out["latent"] = rows(s.latent);
              out["features"] = rows(s.features);
              py::list up;
              for (const MatrixRM& u : s.upsampled) up.append(rows(u));
              out["upsampled"] = up;
            }
            return out;
          },
          py::arg("pose_input"), py::arg("z"), py::arg("threads") = 0, py::arg("stages") = false,
          "One frame: {'maps': (S, S, head_channels)}, and with stages=True each stage's output "
          "(tokens x features, or pixels x channels for the upsampling blocks).");

  py::class_<GaussianAvatar>(m, "GaussianAvatar")
      .def(py::init([](const GaussianAvatarModel& model, const Rig& rig) { return GaussianAvatar(model, rig); }),
           py::arg("model"), py::arg("rig"))
      .def("__len__", &GaussianAvatar::size)
      .def_property_readonly("model", [](const GaussianAvatar& a) { return a.decoder().model(); })
      .def(
          "canonical",
          [](const GaussianAvatar& a, const FloatArray& maps) {
            const DecoderConfig& c = a.decoder().model().config;
            check_shape(maps, {c.uv_size, c.uv_size, c.head_channels()}, "maps");
            const MatrixRM m = Eigen::Map<const MatrixRM>(maps.data(), long(c.uv_size) * c.uv_size, c.head_channels());
            GaussianCloud g;
            {
              py::gil_scoped_release release;
              g = a.canonical(m);
            }
            return stacked({g}, false);
          },
          py::arg("maps"), "The rest-pose Gaussians with the correctives of (S, S, head_channels) maps.")
      .def(
          "posed",
          [](const GaussianAvatar& a, const Motion& motion, const FloatArray& z, int threads, int first, int count) {
            const long d = a.decoder().model().config.latent_dim;
            check_shape(z, {motion.frames, d}, "z");
            const MatrixRM zs = Eigen::Map<const MatrixRM>(z.data(), motion.frames, d);
            std::vector<GaussianCloud> clouds;
            {
              py::gil_scoped_release release;
              clouds = a.posed(motion, zs, threads, first, count);
            }
            return stacked(clouds, true);
          },
          py::arg("motion"), py::arg("z"), py::arg("threads") = 0, py::arg("first") = 0, py::arg("count") = -1,
          "World-space Gaussians for frames [first, first + count) of a motion on the avatar's skeleton "
          "(count -1: to the end), z (motion frames, d_z): "
          "{'means': (F, N, 3), 'rotations': (F, N, 4) w x y z, 'scales', 'opacities', 'sh': (F, N, K, 3)}.");
}

}  // namespace drape
