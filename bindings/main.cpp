// drape._core: the compiled core. One file per core module; this one ties them together.
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "drape/error.hpp"

PYBIND11_MODULE(_core, m) {
  m.doc() = "Drape's compiled core (C++). Use the `drape` package rather than this module directly.";
  m.attr("__version__") = DRAPE_VERSION;
  m.attr("BUILD_ARCH") = DRAPE_BUILD_ARCH;  // the -march the core was compiled for
  auto error = pybind11::register_exception<drape::Error>(m, "DrapeError", PyExc_ValueError);
  pybind11::register_exception<drape::NonFiniteError>(m, "NonFiniteError", error.ptr());
  drape::bind_math(m);
  drape::bind_motion(m);
  drape::bind_rig(m);
  drape::bind_dynamics(m);
  drape::bind_io(m);
  drape::bind_render(m);
  drape::bind_avatar(m);
  drape::bind_gaussian_avatar(m);
  drape::bind_scene(m);
  drape::bind_system(m);
}
