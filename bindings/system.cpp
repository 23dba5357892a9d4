// The machine and the paths the dispatched kernels take on it (drape/common/isa.hpp).
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "drape/avatar/decoder.hpp"
#include "drape/common/isa.hpp"
#include "drape/dynamics/dense_kernel.hpp"
#include "drape/render/splat.hpp"

namespace py = pybind11;

namespace drape {

void bind_system(py::module_& m) {
  m.def("system", [] {
        py::dict d;
        d["cpu"] = cpu_model();
        d["cpu_path"] = isa_name(cpu_isa());
        py::list paths;  // every path this CPU can run, lowest first
        for (int k = 0; k <= int(cpu_isa()); ++k) paths.append(isa_name(Isa(k)));
        d["cpu_paths"] = paths;
        d["active_path"] = isa_name(active_isa());
        d["build_arch"] = DRAPE_BUILD_ARCH;
        py::dict kernels;
        kernels["splat projection"] = project_path();
        kernels["splat blending"] = blend_path();
        kernels["dense layers (dynamics)"] = dense_layers_path();
        kernels["decoder loops"] = decoder_loops_path();
        d["kernels"] = kernels;
        return d;
      },
      "The CPU, the best instruction-set path it allows (and every one it can run), the one in use (DRAPE_ISA can lower it) and "
      "the path each kernel takes.");
  m.def("force_isa", [](const std::string& name) { return std::string(isa_name(force_isa(isa_from_name(name)))); },
        py::arg("path"),
        "Use the given path (portable, avx2, avx512, amx) from now on, for tests and benchmarks (not while kernels "
        "run); returns the path used before. A path this CPU lacks is an error.");
}

}  // namespace drape
