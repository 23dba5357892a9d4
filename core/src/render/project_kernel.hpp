#pragma once
// Stage 1's kernel, the projection of a range of Gaussians, built once per instruction set
// (project_kernel.cpp with DRAPE_KERNEL_NS and that set's flags) and chosen at run time
// (project.cpp). Only plain data crosses this boundary.
#include <cstddef>

#include "project_one.hpp"

namespace drape::splat {

struct ProjectArgs {
  const float *means, *rotations, *scales, *opacities, *sh;  // n x 3, 4, 3, 1, 3 (degree + 1)^2
  int sh_degree;
  const CameraConstants* camera;
  float dilation;
  bool antialiased;
  // Out, per Gaussian (the Projected arrays, stages.hpp); an extent of 0 means culled.
  float *x, *y, *depth, *conic_a, *conic_b, *conic_c, *opacity, *rgb;
  int *extent_x, *extent_y;
};

// Projects Gaussians [begin, end) and returns how many are visible, or -1 where one of them has
// a value that is not finite or out of range (the caller finds it and names it).
using ProjectRange = long (*)(const ProjectArgs& args, std::size_t begin, std::size_t end);

// The backward pass: the projected gradients (kProjectedGrads per Gaussian, blend_kernel.hpp)
// pulled back through project_one to each Gaussian's own; culled ones get 0.
struct ProjectBackwardArgs {
  const float *means, *rotations, *scales, *opacities, *sh;
  int sh_degree;
  const CameraConstants* camera;
  float dilation;
  bool antialiased;
  const int* extent_x;          // the forward's: 0 for culled
  const float* projected_grads;
  float *d_means, *d_rotations, *d_scales, *d_opacities, *d_sh;  // out, shaped as the inputs
};
using ProjectBackwardRange = void (*)(const ProjectBackwardArgs& args, std::size_t begin, std::size_t end);

struct ProjectKernels {
  ProjectRange project;
  ProjectBackwardRange backward;
};

}  // namespace drape::splat
