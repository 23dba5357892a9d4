#include "drape/avatar/pose_input.hpp"

#include "drape/avatar/skinning.hpp"

namespace drape {

std::vector<float> pose_input(const Rig& rig, const Motion& motion) {
  rig.validate();
  motion.validate();
  check_motion_on_rig(rig, motion, "pose input");
  const int J = rig.joint_count();
  std::vector<float> out(std::size_t(motion.frames) * 6 * J);
  for (int f = 0; f < motion.frames; ++f)
    for (int j = 0; j < J; ++j) {
      // A root's heading is where the character faces, which the decoder must not see.
      const Quat& local = motion.rotation(f, j);
      const Quat q = rig.parents[j] < 0 ? remove_twist(local, Vec3::UnitY()) : local.normalized();
      const Eigen::Matrix3d r = q.toRotationMatrix() - Eigen::Matrix3d::Identity();
      float* x = &out[(std::size_t(f) * J + j) * 6];
      for (int c = 0; c < 3; ++c) {
        x[c] = float(r(c, 0));
        x[3 + c] = float(r(c, 1));
      }
    }
  return out;
}

}  // namespace drape
