// The entry point of one build of the core: the same bindings (module.cpp) over the kernels compiled
// for one instruction-set level. CMake compiles this file once per level, naming the module
// (DMPTOOLS_MODULE, e.g. _core_x86_64_v3) and its level (DMPTOOLS_LEVEL, e.g. "x86-64-v3");
// python/dmptools/_core.py imports the highest level the CPU runs.
#include <pybind11/pybind11.h>

namespace dmptools {
void bind_module(pybind11::module_& m, const char* level);
}

PYBIND11_MODULE(DMPTOOLS_MODULE, m) { dmptools::bind_module(m, DMPTOOLS_LEVEL); }
