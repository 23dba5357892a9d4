#include "drape/motion/motion.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "drape/error.hpp"

namespace drape {

int Skeleton::find(const std::string& name) const {
  for (int j = 0; j < joint_count(); ++j)
    if (joint_names[j] == name) return j;
  return -1;
}

void Motion::validate() const {
  const std::size_t n = std::size_t(frames) * joints();
  if (frames < 1) throw Error("motion has no frames");
  if (joints() < 1) throw Error("motion has no joints");
  if (skeleton.parents.size() != std::size_t(joints()) || skeleton.offsets.size() != std::size_t(joints()))
    throw Error("skeleton arrays disagree on the joint count");
  for (int j = 0; j < joints(); ++j)
    if (skeleton.parents[j] >= j || skeleton.parents[j] < -1)
      throw Error("joint '" + skeleton.joint_names[j] + "' has a parent that does not precede it");
  if (rotations.size() != n || translations.size() != n)
    throw Error("motion arrays hold " + std::to_string(rotations.size()) + " rotations for " +
                std::to_string(frames) + " frames x " + std::to_string(joints()) + " joints");
  if (!(frame_time > 0) || !std::isfinite(frame_time)) throw Error("frame time must be positive and finite");
  for (std::size_t i = 0; i < n; ++i) {
    if (!rotations[i].coeffs().allFinite() || !translations[i].allFinite())
      throw Error("non-finite value at frame " + std::to_string(i / joints()) + ", joint '" +
                  skeleton.joint_names[i % joints()] + "'");
    if (std::abs(rotations[i].squaredNorm() - 1.0) > 1e-3)
      throw Error("rotation at frame " + std::to_string(i / joints()) + ", joint '" +
                  skeleton.joint_names[i % joints()] + "' is not a unit quaternion");
  }
}

namespace {

// Largest rotation angle between two frames, over the joints.
double largest_step(const Motion& m, int f0, int f1) {
  double worst = 0;
  for (int j = 0; j < m.joints(); ++j)
    worst = std::max(worst, m.rotation(f0, j).angularDistance(m.rotation(f1, j)));
  return worst;
}

}  // namespace

bool starts_with_reference_frame(const Motion& m) {
  if (m.frames < 3) return false;
  const double first = largest_step(m, 0, 1);
  double later = 0;
  for (int f = 1; f + 1 < std::min(m.frames, 12); ++f) later = std::max(later, largest_step(m, f, f + 1));
  return first > 20.0 * M_PI / 180.0 && first > 5.0 * later;
}

Motion drop_leading_frames(const Motion& motion, int first) {
  if (first < 0 || first >= motion.frames) throw Error("cannot drop " + std::to_string(first) + " of " +
                                                       std::to_string(motion.frames) + " frames");
  Motion out = motion;
  const auto n = std::ptrdiff_t(first) * motion.joints();
  out.frames = motion.frames - first;
  out.rotations.erase(out.rotations.begin(), out.rotations.begin() + n);
  out.translations.erase(out.translations.begin(), out.translations.begin() + n);
  return out;
}

Motion resample(const Motion& motion, double fps) {
  motion.validate();
  if (!(fps > 0) || !std::isfinite(fps) || fps > 10000) throw Error("target frame rate must be in (0, 10000]");
  // A BVH file prints its frame time to six decimals (CMU's 0.008333 for 120 fps, 0.0333333 for
  // 30), a relative error up to ~1e-4: a clip at the target rate within that is taken frame for
  // frame, and the count tolerates it (at most half a frame), or 1,197 frames at "120" fps would
  // give 299 at 30, not 300, and 10,000 at "30" lose their last one.
  constexpr double kPrinted = 1e-4;
  if (std::abs(fps * motion.frame_time - 1.0) < kPrinted) {
    Motion out = motion;
    out.frame_time = 1.0 / fps;
    return out;
  }
  const double steps = motion.duration() * fps;
  const long out_frames = long(std::floor(steps + std::min(0.5, kPrinted * steps) + 1e-6)) + 1;
  if (out_frames > 50'000'000 / std::max(1, motion.joints()))
    throw Error("resampling to " + (std::ostringstream() << fps).str() + " fps gives too many frames");
  Motion out;
  out.skeleton = motion.skeleton;
  out.frame_time = 1.0 / fps;
  out.frames = int(out_frames);
  const int J = motion.joints();
  out.rotations.resize(std::size_t(out.frames) * J);
  out.translations.resize(std::size_t(out.frames) * J);
  for (int k = 0; k < out.frames; ++k) {
    const double src = std::min(k / fps / motion.frame_time, double(motion.frames - 1));
    const int f0 = int(std::floor(src));
    const int f1 = std::min(f0 + 1, motion.frames - 1);
    const double u = src - f0;
    for (int j = 0; j < J; ++j) {
      out.rotations[std::size_t(k) * J + j] = motion.rotation(f0, j).slerp(u, motion.rotation(f1, j)).normalized();
      out.translations[std::size_t(k) * J + j] = (1 - u) * motion.translation(f0, j) + u * motion.translation(f1, j);
    }
  }
  return out;
}

}  // namespace drape
