#pragma once
// A skeleton and its animation: what the BVH reader produces and what pose features consume.
#include <string>
#include <vector>

#include "drape/math/so3.hpp"

namespace drape {

struct EndSite {
  int parent;   // joint index
  Vec3 offset;  // from the parent joint, file units
};

struct Skeleton {
  std::vector<std::string> joint_names;
  std::vector<int> parents;   // -1 for a root; a parent always precedes its children
  std::vector<Vec3> offsets;  // rest translation from the parent, file units
  std::vector<EndSite> end_sites;

  int joint_count() const { return static_cast<int>(joint_names.size()); }
  int find(const std::string& name) const;  // -1 if absent
};

// Local joint transforms per frame, relative to the parent joint. At rest every rotation is
// identity and every translation equals the skeleton offset (the BVH convention).
struct Motion {
  Skeleton skeleton;
  double frame_time = 0;  // seconds
  int frames = 0;
  std::vector<Quat> rotations;     // frames x joints, frame-major
  std::vector<Vec3> translations;  // frames x joints, frame-major

  int joints() const { return skeleton.joint_count(); }
  const Quat& rotation(int frame, int joint) const { return rotations[std::size_t(frame) * joints() + joint]; }
  const Vec3& translation(int frame, int joint) const { return translations[std::size_t(frame) * joints() + joint]; }
  double fps() const { return 1.0 / frame_time; }
  double duration() const { return (frames - 1) * frame_time; }
  void validate() const;  // throws drape::Error on inconsistent sizes or non-finite values
};

// True when frame 0 looks like the reference pose some converters (CMU's MotionBuilder-friendly
// BVH among them) put before the clip: some joint jumps by more than 20 degrees from frame 0 to
// frame 1, over five times the largest step between any of the next ten frames.
bool starts_with_reference_frame(const Motion& motion);

// Frames [first, frames) of the motion.
Motion drop_leading_frames(const Motion& motion, int first);

// Resamples to `fps` over the same duration: rotations by slerp, translations linearly.
// Frame k of the result lies at time k / fps; the last one at or before the clip's end.
Motion resample(const Motion& motion, double fps);

}  // namespace drape
