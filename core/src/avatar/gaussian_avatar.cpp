#include "drape/avatar/gaussian_avatar.hpp"

#include <cmath>

#include "drape/avatar/pose_input.hpp"
#include "drape/avatar/skinning.hpp"
#include "drape/error.hpp"

namespace drape {

GaussianAvatar::GaussianAvatar(GaussianAvatarModel model, Rig rig) : rig_(std::move(rig)), decoder_(std::move(model)) {
  const GaussianAvatarModel& m = decoder_.model();
  if (m.template_mesh >= int(rig_.meshes.size()))
    throw Error("avatar: template mesh " + std::to_string(m.template_mesh) + " is not one of the rig's " +
                std::to_string(rig_.meshes.size()) + " meshes");
  if (m.config.joints != rig_.joint_count())
    throw Error("avatar: the decoder reads " + std::to_string(m.config.joints) + " joints, the rig has " +
                std::to_string(rig_.joint_count()));
  anchors_ = uv_anchors(rig_.meshes[std::size_t(m.template_mesh)], m.config.uv_size);
  if (anchors_.texels != m.texels)
    throw Error("avatar: the template mesh '" + rig_.meshes[std::size_t(m.template_mesh)].name + "' anchors " +
                std::to_string(anchors_.count()) + " Gaussians at other texels than the " + std::to_string(m.gaussians()) +
                " the avatar was trained with (a different or edited UV layout)");
  frame_rotations_.resize(anchors_.count());
  for (std::size_t k = 0; k < anchors_.count(); ++k) {
    const Eigen::Matrix3d tbn = Eigen::Map<const Eigen::Matrix<float, 3, 3, Eigen::RowMajor>>(&anchors_.frames[9 * k])
                                    .cast<double>();
    frame_rotations_[k] = Quat(tbn).normalized();
  }
}

GaussianCloud GaussianAvatar::canonical(const MatrixRM& maps) const {
  const GaussianAvatarModel& m = decoder_.model();
  const DecoderConfig& c = m.config;
  const long texel_count = long(c.uv_size) * c.uv_size;
  if (maps.rows() != texel_count || maps.cols() != c.head_channels())
    throw Error("avatar: correctives must be " + std::to_string(texel_count) + " x " +
                std::to_string(c.head_channels()));
  const auto& offsets = m.tensor("offsets").values;
  const auto& rotations = m.tensor("rotations").values;
  const auto& log_scales = m.tensor("log_scales").values;
  const auto& logits = m.tensor("opacity_logits").values;
  const auto& colours = m.tensor("colours").values;
  const int coefficients = (c.sh_degree + 1) * (c.sh_degree + 1);
  const std::size_t n = anchors_.count();
  GaussianCloud g;
  g.sh_degree = c.sh_degree;
  g.means.resize(3 * n);
  g.rotations.resize(4 * n);
  g.scales.resize(3 * n);
  g.opacities.resize(n);
  g.sh.resize(n * std::size_t(coefficients) * 3);
  for (std::size_t k = 0; k < n; ++k) {
    const auto d = maps.row(anchors_.texels[k]);
    const Eigen::Matrix3d tbn = Eigen::Map<const Eigen::Matrix<float, 3, 3, Eigen::RowMajor>>(&anchors_.frames[9 * k])
                                    .cast<double>();
    const Vec3 offset(double(offsets[3 * k]) + d(0), double(offsets[3 * k + 1]) + d(1), double(offsets[3 * k + 2]) + d(2));
    const Vec3 mean = Vec3(anchors_.points[3 * k], anchors_.points[3 * k + 1], anchors_.points[3 * k + 2]) + tbn * offset;
    const Quat own = Quat(rotations[4 * k], rotations[4 * k + 1], rotations[4 * k + 2], rotations[4 * k + 3]).normalized();
    const Quat q = frame_rotations_[k] * so3_exp(Vec3(d(3), d(4), d(5))) * own;
    for (int i = 0; i < 3; ++i) {
      g.means[3 * k + i] = float(mean[i]);
      g.scales[3 * k + i] = std::exp(log_scales[3 * k + i] + d(7 + i));
    }
    g.rotations[4 * k] = float(q.w());
    g.rotations[4 * k + 1] = float(q.x());
    g.rotations[4 * k + 2] = float(q.y());
    g.rotations[4 * k + 3] = float(q.z());
    g.opacities[k] = 1.0f / (1.0f + std::exp(-(logits[k] + d(6))));
    float* sh = &g.sh[k * std::size_t(coefficients) * 3];
    for (int i = 0; i < 3; ++i) sh[i] = colours[3 * k + i];
    for (int i = 3; i < 3 * coefficients; ++i) sh[i] = d(10 + i - 3);
  }
  return g;
}

std::vector<GaussianCloud> GaussianAvatar::posed(const Motion& motion, const MatrixRM& z, int threads, int first,
                                                 int count) const {
  const DecoderConfig& c = decoder_.model().config;
  if (z.rows() != motion.frames || z.cols() != c.latent_dim)
    throw Error("avatar: z must be " + std::to_string(motion.frames) + " frames x " + std::to_string(c.latent_dim) +
                ", got " + std::to_string(z.rows()) + " x " + std::to_string(z.cols()));
  if (count < 0) count = motion.frames - first;
  if (first < 0 || first + count > motion.frames)
    throw Error("avatar: frames " + std::to_string(first) + ".." + std::to_string(first + count - 1) +
                " are outside the motion's 0.." + std::to_string(motion.frames - 1));
  const std::vector<float> inputs = pose_input(rig_, motion);
  const std::vector<JointPose> poses = posed_joints(rig_, motion);
  const std::size_t J = std::size_t(rig_.joint_count()), width = 6 * J;
  std::vector<GaussianCloud> out;
  out.reserve(std::size_t(count));
  for (int f = first; f < first + count; ++f) {
    const MatrixRM maps =
        decoder_.run({&inputs[std::size_t(f) * width], width}, {z.row(f).data(), std::size_t(c.latent_dim)}, threads).maps;
    GaussianCloud g = canonical(maps);
    skin_gaussians(rig_, {&poses[std::size_t(f) * J], J}, anchors_.joints, anchors_.weights, g.means, g.rotations,
                   g.sh, g.sh_degree);
    out.push_back(std::move(g));
  }
  return out;
}

}  // namespace drape
