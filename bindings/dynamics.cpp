// Dynamics: pose features, the force networks' weights, batched rollouts.
#include <pybind11/stl.h>

#include <limits>
#include <map>
#include <optional>

#include "bindings.hpp"
#include "convert.hpp"
#include "drape/dynamics/pose_features.hpp"
#include "drape/dynamics/rollout.hpp"

namespace py = pybind11;

namespace drape {
namespace {

DynamicsEngine from_tensors(const std::map<std::string, FloatArray>& t, double frame_rate, float feature_clip,
                            const std::string& integrator, float state_clip, float latent_radius) {
  const auto get = [&](const std::string& name) -> const FloatArray& {
    const auto it = t.find(name);
    if (it == t.end()) throw Error("dynamics tensors: '" + name + "' is missing");
    return it->second;
  };
  DynamicsModel m;
  m.frame_rate = frame_rate;
  m.feature_clip = feature_clip;
  m.integrator = integrator_from_name(integrator);
  m.state_clip = state_clip;
  m.latent_radius = latent_radius;
  const FloatArray& z_ref = get("z_ref");
  if (z_ref.ndim() != 1) throw Error("z_ref must be 1-D");
  m.latent_dim = int(z_ref.shape(0));
  m.z_ref = to_vector(z_ref, m.latent_dim, "z_ref");
  m.pose_dim = int(get("feature_mean").size());
  m.feature_mean = to_vector(get("feature_mean"), m.pose_dim, "feature_mean");
  m.feature_std = to_vector(get("feature_std"), m.pose_dim, "feature_std");
  if (t.count("latent_bank")) m.latent_bank = to_matrix(get("latent_bank"), "latent_bank");
  if (t.count("pose_force_range"))
    m.pose_force_range = to_vector(get("pose_force_range"), m.latent_dim, "pose_force_range");
  for (int n = 0; n < 4; ++n) {
    m.nets[n].positive = n != kPoseForce;
    for (int l = 0; t.count(std::string(kForceNetNames[n]) + "." + std::to_string(l) + ".weight"); ++l) {
      const std::string prefix = std::string(kForceNetNames[n]) + "." + std::to_string(l) + ".";
      Dense d;
      d.weight = to_matrix(get(prefix + "weight"), prefix + "weight");
      d.bias = to_vector(get(prefix + "bias"), long(d.weight.rows()), prefix + "bias");
      m.nets[n].layers.push_back(std::move(d));
    }
  }
  return DynamicsEngine(std::move(m));
}

py::dict tensors(const DynamicsModel& m) {
  py::dict out;
  const auto vec = [](const Eigen::VectorXf& v) {
    return from_matrix(MatrixRM(v.transpose()), {py::ssize_t(v.size())});
  };
  out["feature_mean"] = vec(m.feature_mean);
  out["feature_std"] = vec(m.feature_std);
  out["z_ref"] = vec(m.z_ref);
  if (m.latent_bank.rows() > 0) out["latent_bank"] = from_matrix(m.latent_bank, {m.latent_bank.rows(), m.latent_bank.cols()});
  if (m.pose_force_range.size() > 0) out["pose_force_range"] = vec(m.pose_force_range);
  for (int n = 0; n < 4; ++n)
    for (std::size_t l = 0; l < m.nets[n].layers.size(); ++l) {
      const std::string prefix = std::string(kForceNetNames[n]) + "." + std::to_string(l) + ".";
      const Dense& d = m.nets[n].layers[l];
      out[py::str(prefix + "weight")] = from_matrix(d.weight, {d.weight.rows(), d.weight.cols()});
      out[py::str(prefix + "bias")] = vec(d.bias);
    }
  return out;
}

py::array_t<float> features_of_rotations(const DoubleArray& rotations, const IntArray& parents,
                                         const JointGroups& groups, double frame_time,
                                         std::optional<DoubleArray> reference, std::array<double, 3> up) {
  if (rotations.ndim() != 3 || rotations.shape(2) != 4)
    throw Error("rotations must be a (frames, joints, 4) array of w, x, y, z quaternions");
  const std::vector<Quat> rot = to_quats(rotations);
  PoseSequence p;
  p.frames = int(rotations.shape(0));
  p.joints = int(rotations.shape(1));
  p.rotations = rot.data();
  p.parents = to_ints(parents, p.joints, "parents");
  p.frame_time = frame_time;
  if (reference) {
    check_shape(*reference, {p.joints, 4}, "reference");
    p.reference = to_quats(*reference);
  }
  FeatureMatrix f;
  {
    py::gil_scoped_release release;
    f = pose_features(p, groups, Vec3(up[0], up[1], up[2]));
  }
  return from_matrix(f, {f.rows(), f.cols()});
}

py::tuple run_rollout(const DynamicsEngine& engine, const FloatArray& features, const FloatArray& z0, double pose,
                      double damping, double spring, int threads, std::optional<FloatArray> v0) {
  if (features.ndim() != 2 && features.ndim() != 3)
    throw Error("features must be (frames, 96) or (batch, frames, 96)");
  if (z0.ndim() != 2) throw Error("initial states must be a (batch, latent_dim) array");
  const int feature_batch = features.ndim() == 3 ? int(features.shape(0)) : 1;
  const int frames = int(features.shape(features.ndim() - 2));
  const MatrixRM f = Eigen::Map<const MatrixRM>(features.data(), Eigen::Index(feature_batch) * frames,
                                                features.shape(features.ndim() - 1));
  const MatrixRM z = to_matrix(z0, "z0");
  const MatrixRM v = v0 ? to_matrix(*v0, "v0") : MatrixRM();
  RolloutResult r;
  {
    py::gil_scoped_release release;
    r = engine.rollout(f, feature_batch, frames, z, Gains{pose, damping, spring}, threads, v);
  }
  const std::vector<py::ssize_t> shape{r.batch, r.frames, engine.model().latent_dim};
  return py::make_tuple(from_matrix(std::move(r.z), shape), from_matrix(std::move(r.v), shape));
}

}  // namespace

void bind_dynamics(py::module_& m) {
  m.attr("POSE_FEATURE_COUNT") = kPoseFeatureCount;
  m.attr("FORCE_NET_NAMES") = py::make_tuple(kForceNetNames[0], kForceNetNames[1], kForceNetNames[2], kForceNetNames[3]);
  m.def("pose_features", &features_of_rotations, py::arg("rotations"), py::arg("parents"), py::arg("groups"),
        py::arg("frame_time"), py::arg("reference") = py::none(), py::arg("up") = std::array<double, 3>{0, 1, 0},
        "(frames, 96) float32 pose features from (frames, joints, 4) local rotations (w, x, y, z).");

  // Python's DynamicsModel is the engine: a validated model whose weights are packed once.
  py::class_<DynamicsEngine>(m, "DynamicsModel", "Force networks, statistics and reference latent of a dynamics model.")
      .def_static("from_tensors", &from_tensors, py::arg("tensors"), py::arg("frame_rate"), py::arg("feature_clip") = 5.0f,
                  py::arg("integrator") = kIntegratorNames[0], py::arg("state_clip") = std::numeric_limits<float>::infinity(),
                  py::arg("latent_radius") = std::numeric_limits<float>::infinity())
      .def("tensors", [](const DynamicsEngine& e) { return tensors(e.model()); })
      .def_property_readonly("latent_dim", [](const DynamicsEngine& e) { return e.model().latent_dim; })
      .def_property_readonly("pose_dim", [](const DynamicsEngine& e) { return e.model().pose_dim; })
      .def_property_readonly("frame_rate", [](const DynamicsEngine& e) { return e.model().frame_rate; })
      .def_property_readonly("feature_clip", [](const DynamicsEngine& e) { return e.model().feature_clip; })
      .def_property_readonly("integrator", [](const DynamicsEngine& e) { return kIntegratorNames[int(e.model().integrator)]; })
      .def_property_readonly("state_clip", [](const DynamicsEngine& e) { return e.model().state_clip; })
      .def_property_readonly("latent_radius", [](const DynamicsEngine& e) { return e.model().latent_radius; })
      .def_property_readonly("limits_pose_force", [](const DynamicsEngine& e) { return e.model().pose_force_range.size() > 0; },
                             "whether the file holds the pose force's trained range (limit_pose_force)")
      .def_property_readonly("bf16_weights", &DynamicsEngine::bf16_weights,
                             "True when every weight is a bfloat16 value: the rollout streams 2 bytes per weight")
      .def_property_readonly("step_weight_bytes", &DynamicsEngine::step_weight_bytes,
                             "bytes of packed weights one rollout step reads")
      .def_property_readonly("bank_size", [](const DynamicsEngine& e) { return int(e.model().latent_bank.rows()); })
      .def_property_readonly("z_ref", [](const DynamicsEngine& e) {
        return from_matrix(MatrixRM(e.model().z_ref.transpose()), {e.model().latent_dim});
      })
      .def_property_readonly("latent_bank", [](const DynamicsEngine& e) {
        const MatrixRM& bank = e.model().latent_bank;
        return from_matrix(bank, {bank.rows(), e.model().latent_dim});
      })
      .def_property("joint_groups", [](const DynamicsEngine& e) { return e.model().joint_groups; },
                    &DynamicsEngine::set_joint_groups,
                    "group -> joint names of the skeleton the model was trained on ({} when unknown)")
      .def_property_readonly("layer_sizes", [](const DynamicsEngine& e) {
        py::dict out;
        for (int n = 0; n < 4; ++n) {
          const ForceNet& net = e.model().nets[n];
          std::vector<long> sizes{long(net.layers[0].weight.cols())};
          for (const auto& l : net.layers) sizes.push_back(long(l.weight.rows()));
          out[kForceNetNames[n]] = sizes;
        }
        return out;
      });

  m.def("rollout", &run_rollout, py::arg("model"), py::arg("features"), py::arg("z0"), py::arg("pose") = 1.0,
        py::arg("damping") = 1.0, py::arg("spring") = 1.0, py::arg("threads") = 2, py::arg("v0") = py::none(),
        "Returns (z, v), each (batch, frames, latent_dim) float32. v0, shaped like z0, resumes a rollout.");
}

}  // namespace drape
