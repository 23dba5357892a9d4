#pragma once
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

namespace drape {

void bind_motion(pybind11::module_& m);
void bind_dynamics(pybind11::module_& m);
void bind_io(pybind11::module_& m);
void bind_rig(pybind11::module_& m);
void bind_math(pybind11::module_& m);
void bind_render(pybind11::module_& m);
void bind_avatar(pybind11::module_& m);
void bind_gaussian_avatar(pybind11::module_& m);
void bind_scene(pybind11::module_& m);
void bind_system(pybind11::module_& m);

}  // namespace drape
