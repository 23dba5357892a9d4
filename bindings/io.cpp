// I/O: the avatar file.
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "convert.hpp"
#include "drape/dynamics/rollout.hpp"
#include "drape/io/avatar_file.hpp"

namespace py = pybind11;

namespace drape {

void bind_io(py::module_& m) {
  m.attr("AVATAR_FORMAT_VERSION") = kAvatarFormatVersion;
  py::class_<Provenance>(m, "Provenance")
      .def(py::init<>())
      .def_readwrite("trained", &Provenance::trained)
      .def_readwrite("trained_on", &Provenance::trained_on)
      .def_readwrite("command", &Provenance::command)
      .def_readwrite("created", &Provenance::created)
      .def_readwrite("drape_version", &Provenance::drape_version)
      .def_readwrite("note", &Provenance::note);
  py::class_<LatentSpace>(m, "LatentSpace",
                          "z = (projection (f - feature_mean) - latent_mean) / (latent_std + epsilon)")
      .def(py::init([](std::string extractor, std::map<std::string, double> settings, const FloatArray& feature_mean,
                       const FloatArray& projection, const FloatArray& latent_mean, const FloatArray& latent_std,
                       float epsilon) {
             LatentSpace s;
             s.extractor = std::move(extractor);
             s.settings = std::move(settings);
             s.projection = to_matrix(projection, "projection");
             s.feature_mean = to_vector(feature_mean, s.projection.cols(), "feature_mean");
             s.latent_mean = to_vector(latent_mean, s.projection.rows(), "latent_mean");
             s.latent_std = to_vector(latent_std, s.projection.rows(), "latent_std");
             s.epsilon = epsilon;
             s.validate();
             return s;
           }),
           py::arg("extractor"), py::arg("settings"), py::arg("feature_mean"), py::arg("projection"),
           py::arg("latent_mean"), py::arg("latent_std"), py::arg("epsilon") = 1e-6f)
      .def_readonly("extractor", &LatentSpace::extractor)
      .def_readonly("settings", &LatentSpace::settings)
      .def_readonly("epsilon", &LatentSpace::epsilon)
      .def_property_readonly("feature_mean", [](const LatentSpace& s) { return from_matrix(s.feature_mean.transpose(), {s.feature_dim()}); })
      .def_property_readonly("projection", [](const LatentSpace& s) { return from_matrix(s.projection, {s.latent_dim(), s.feature_dim()}); })
      .def_property_readonly("latent_mean", [](const LatentSpace& s) { return from_matrix(s.latent_mean.transpose(), {s.latent_dim()}); })
      .def_property_readonly("latent_std", [](const LatentSpace& s) { return from_matrix(s.latent_std.transpose(), {s.latent_dim()}); });
  py::class_<Avatar>(m, "Avatar")
      .def(py::init<>())
      .def_readwrite("provenance", &Avatar::provenance)
      .def_readwrite("rig", &Avatar::rig, "The avatar's rig and template mesh (None when absent).")
      .def_readwrite("latents", &Avatar::latents, "How the latents were extracted (None when absent).")
      // A copy: a reference into the optional would dangle once the field is reassigned.
      .def_property(
          "dynamics",
          [](const Avatar& a) { return a.dynamics ? std::optional<DynamicsEngine>(*a.dynamics) : std::nullopt; },
          [](Avatar& a, std::optional<DynamicsEngine> e) {
            a.dynamics = e ? std::optional<DynamicsModel>(e->model()) : std::nullopt;
          },
          "A copy of the dynamics model, packed for rollouts (None when absent): change it, then assign it back.")
      .def_readwrite("gaussian_avatar", &Avatar::gaussian_avatar,
                     "The Gaussian avatar: canonical Gaussians, encoder and decoder (None when absent).");
  m.def("read_avatar", &read_avatar, py::arg("path"), py::call_guard<py::gil_scoped_release>());
  m.def("write_avatar", &write_avatar, py::arg("path"), py::arg("avatar"), py::call_guard<py::gil_scoped_release>());
}

}  // namespace drape
