// pybind11 module dmptools._core: converts NumPy buffers to pointers, checks shapes, releases
// the GIL and calls the integrators. No numerics live here.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "dmptools/aldmp.hpp"
#include "dmptools/dmp.hpp"
#include "dmptools/dtw.hpp"
#include "dmptools/fit.hpp"
#include "dmptools/peak.hpp"
#include "dmptools/validate.hpp"

namespace py = pybind11;
using dmptools::Spec;

namespace {

template <class S>
using Arr = py::array_t<S, py::array::c_style>;
using Lengths = py::array_t<std::int64_t, py::array::c_style>;

std::string shape_str(const py::array& a) {
  std::ostringstream os;
  os << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) os << (i ? ", " : "") << a.shape(i);
  os << (a.ndim() == 1 ? ",)" : ")");
  return os.str();
}

// expected: -1 matches any size.
void check_shape(const py::array& a, const char* name, std::vector<py::ssize_t> expected,
                 const char* meaning) {
  bool ok = a.ndim() == static_cast<py::ssize_t>(expected.size());
  for (std::size_t i = 0; ok && i < expected.size(); ++i) ok = expected[i] < 0 || a.shape(i) == expected[i];
  if (!ok) {
    std::ostringstream os;
    os << name << " must have shape " << meaning << ", got " << shape_str(a);
    throw std::invalid_argument(os.str());
  }
}

std::string params_meaning(int P) { return "(batch, " + std::to_string(P) + ")"; }

// A binding's docstring, given once: the float overload repeats the double one's signature only.
template <class S>
const char* doc(const char* text) {
  return std::is_same_v<S, double> ? text : "";
}

template <class S>
void bind(py::module_& m) {
  m.def(
      "dmp_rollout",
      [](const Spec& spec, Arr<S> params, std::int64_t n_steps, double dt, bool derivatives,
         int threads) -> py::object {
        const int P = spec.dmp_n_params(), d = spec.n_dims;
        check_shape(params, "params", {-1, P}, params_meaning(P).c_str());
        const auto B = params.shape(0);
        if (n_steps < 1) throw std::invalid_argument("n_steps must be >= 1, got " + std::to_string(n_steps));
        Arr<S> y({B, static_cast<py::ssize_t>(n_steps), static_cast<py::ssize_t>(d)});
        Arr<S> yd, ydd;
        if (derivatives) yd = Arr<S>(y.request().shape), ydd = Arr<S>(y.request().shape);
        S *py = y.mutable_data(), *pyd = derivatives ? yd.mutable_data() : nullptr,
          *pydd = derivatives ? ydd.mutable_data() : nullptr;
        {
          py::gil_scoped_release nogil;
          dmptools::dmp_rollout<S>(spec, params.data(), B, n_steps, dt, py, pyd, pydd, threads);
        }
        if (derivatives) return py::make_tuple(y, yd, ydd);
        return std::move(y);
      },
      doc<S>("dmp_rollout(spec, params (B, P), n_steps, dt, derivatives=False, threads=0) -> y (B, n_steps, d), or (y, dy/dt, d2y/dt2): explicit Euler rollout (2.1)-(2.3)."),
      py::arg("spec"), py::arg("params").noconvert(), py::arg("n_steps"), py::arg("dt"),
      py::arg("derivatives") = false, py::arg("threads") = 0);

  m.def(
      "dmp_rollout_vjp",
      [](const Spec& spec, Arr<S> params, double dt, Arr<S> grad_y, int threads) {
        const int P = spec.dmp_n_params(), d = spec.n_dims;
        check_shape(params, "params", {-1, P}, params_meaning(P).c_str());
        const auto B = params.shape(0);
        check_shape(grad_y, "grad_y", {B, -1, d}, "(batch, n_steps, n_dims)");
        Arr<S> grad({B, static_cast<py::ssize_t>(P)});
        S* pg = grad.mutable_data();
        {
          py::gil_scoped_release nogil;
          dmptools::dmp_rollout_vjp<S>(spec, params.data(), B, grad_y.shape(1), dt, grad_y.data(), pg,
                                       threads);
        }
        return grad;
      },
      doc<S>("dmp_rollout_vjp(spec, params (B, P), dt, grad_y (B, T, d), threads=0) -> (B, P): sum_i grad_y[:, i] . dy_i/dparams: the weights by the discrete adjoint, the rest by forward sensitivities (2.46)-(2.58)."),
      py::arg("spec"), py::arg("params").noconvert(), py::arg("dt"), py::arg("grad_y").noconvert(),
      py::arg("threads") = 0);

  m.def(
      "dmp_trajectory_loss",
      [](const Spec& spec, Arr<S> params, Arr<S> targets, Lengths lengths, double dt, bool with_grad,
         int threads) -> py::object {
        const int P = spec.dmp_n_params(), d = spec.n_dims;
        check_shape(params, "params", {-1, P}, params_meaning(P).c_str());
        const auto B = params.shape(0);
        check_shape(targets, "targets", {B, -1, d}, "(batch, t_max, n_dims)");
        check_shape(lengths, "lengths", {B}, "(batch,)");
        Arr<S> loss({B});
        Arr<S> grad = with_grad ? Arr<S>({B, static_cast<py::ssize_t>(P)}) : Arr<S>();
        S *pl = loss.mutable_data(), *pg = with_grad ? grad.mutable_data() : nullptr;
        {
          py::gil_scoped_release nogil;
          dmptools::dmp_trajectory_loss<S>(spec, params.data(), B, targets.data(), targets.shape(1),
                                           lengths.data(), dt, pl, pg, threads);
        }
        if (with_grad) return py::make_tuple(loss, grad);
        return std::move(loss);
      },
      doc<S>("dmp_trajectory_loss(spec, params (B, P), targets (B, T, d), lengths (B,), dt, with_grad=True, threads=0) -> (loss (B,), grad (B, P)): the loss (2.36) and its gradient in one pass."),
      py::arg("spec"), py::arg("params").noconvert(), py::arg("targets").noconvert(),
      py::arg("lengths").noconvert(), py::arg("dt"), py::arg("with_grad") = true, py::arg("threads") = 0);

  m.def(
      "aldmp_rollout",
      [](const Spec& spec, Arr<S> params, Arr<S> grid, Lengths lengths, bool derivatives,
         int threads) -> py::object {
        const int P = spec.aldmp_n_params(), d = spec.n_dims;
        check_shape(params, "params", {-1, P}, params_meaning(P).c_str());
        const auto B = params.shape(0);
        check_shape(grid, "grid", {B, -1}, "(batch, n_max)");
        check_shape(lengths, "lengths", {B}, "(batch,)");
        std::vector<py::ssize_t> shape{B, grid.shape(1), d};
        Arr<S> y(shape), dy, ddy;
        if (derivatives) dy = Arr<S>(shape), ddy = Arr<S>(shape);
        S *py = y.mutable_data(), *pdy = derivatives ? dy.mutable_data() : nullptr,
          *pddy = derivatives ? ddy.mutable_data() : nullptr;
        for (Arr<S>* a : {&y, &dy, &ddy})
          if (a->size()) std::fill(a->mutable_data(), a->mutable_data() + a->size(), S(0));
        {
          py::gil_scoped_release nogil;
          dmptools::aldmp_rollout<S>(spec, params.data(), B, grid.data(), grid.shape(1), lengths.data(),
                                     py, pdy, pddy, threads);
        }
        if (derivatives) return py::make_tuple(y, dy, ddy);
        return std::move(y);
      },
      doc<S>("aldmp_rollout(spec, params (B, P), grid (B, n), lengths (B,), derivatives=False, threads=0) -> y (B, n, d), or (y, y', y''): normalized AL-DMP rollout (2.17)-(2.19)."),
      py::arg("spec"), py::arg("params").noconvert(), py::arg("grid").noconvert(),
      py::arg("lengths").noconvert(), py::arg("derivatives") = false, py::arg("threads") = 0);

  m.def(
      "aldmp_rollout_vjp",
      [](const Spec& spec, Arr<S> params, Arr<S> grid, Lengths lengths, Arr<S> grad_y, int threads) {
        const int P = spec.aldmp_n_params(), d = spec.n_dims;
        check_shape(params, "params", {-1, P}, params_meaning(P).c_str());
        const auto B = params.shape(0);
        check_shape(grid, "grid", {B, -1}, "(batch, n_max)");
        check_shape(lengths, "lengths", {B}, "(batch,)");
        check_shape(grad_y, "grad_y", {B, grid.shape(1), d}, "(batch, n_max, n_dims)");
        Arr<S> grad({B, static_cast<py::ssize_t>(P)});
        S* pg = grad.mutable_data();
        {
          py::gil_scoped_release nogil;
          dmptools::aldmp_rollout_vjp<S>(spec, params.data(), B, grid.data(), grid.shape(1),
                                         lengths.data(), grad_y.data(), pg, threads);
        }
        return grad;
      },
      doc<S>("aldmp_rollout_vjp(spec, params (B, P), grid (B, n), lengths (B,), grad_y (B, n, d), threads=0) -> (B, P): sum_i grad_y[:, i] . dy_i/dparams (2.62)-(2.73)."),
      py::arg("spec"), py::arg("params").noconvert(), py::arg("grid").noconvert(),
      py::arg("lengths").noconvert(), py::arg("grad_y").noconvert(), py::arg("threads") = 0);

  m.def(
      "aldmp_path_loss",
      [](const Spec& spec, Arr<S> params, Arr<S> grid, Lengths lengths, Arr<S> targets, bool with_grad,
         int threads) -> py::object {
        const int P = spec.aldmp_n_params(), d = spec.n_dims;
        check_shape(params, "params", {-1, P}, params_meaning(P).c_str());
        const auto B = params.shape(0);
        check_shape(grid, "grid", {B, -1}, "(batch, n_max)");
        check_shape(lengths, "lengths", {B}, "(batch,)");
        check_shape(targets, "targets", {B, grid.shape(1), d}, "(batch, n_max, n_dims)");
        Arr<S> loss({B});
        Arr<S> grad = with_grad ? Arr<S>({B, static_cast<py::ssize_t>(P)}) : Arr<S>();
        S *pl = loss.mutable_data(), *pg = with_grad ? grad.mutable_data() : nullptr;
        {
          py::gil_scoped_release nogil;
          dmptools::aldmp_path_loss<S>(spec, params.data(), B, grid.data(), grid.shape(1), lengths.data(),
                                       targets.data(), pl, pg, threads);
        }
        if (with_grad) return py::make_tuple(loss, grad);
        return std::move(loss);
      },
      doc<S>("aldmp_path_loss(spec, params (B, P), grid (B, n), lengths (B,), targets (B, n, d), with_grad=True, threads=0) -> (loss (B,), grad (B, P)): the path loss (2.60) and its gradient."),
      py::arg("spec"), py::arg("params").noconvert(), py::arg("grid").noconvert(),
      py::arg("lengths").noconvert(), py::arg("targets").noconvert(), py::arg("with_grad") = true,
      py::arg("threads") = 0);

  m.def(
      "aldmp_path_loss_shared",
      [](const Spec& spec, Arr<S> params, Arr<S> basis_matrix, Arr<S> targets, bool with_grad, int threads) -> py::object {
        const int P = spec.aldmp_n_params(), d = spec.n_dims;
        check_shape(params, "params", {-1, P}, params_meaning(P).c_str());
        const auto B = params.shape(0);
        check_shape(basis_matrix, "basis_matrix", {-1, spec.n_basis() + 3}, "(n, n_basis + 3)");
        const auto n = basis_matrix.shape(0);
        check_shape(targets, "targets", {B, n, d}, "(batch, n, n_dims)");
        Arr<S> loss({B});
        Arr<S> grad = with_grad ? Arr<S>({B, static_cast<py::ssize_t>(P)}) : Arr<S>();
        S *pl = loss.mutable_data(), *pg = with_grad ? grad.mutable_data() : nullptr;
        {
          py::gil_scoped_release nogil;
          dmptools::aldmp_path_loss_shared<S>(spec, params.data(), B, basis_matrix.data(), n, targets.data(),
                                              pl, pg, threads);
        }
        if (with_grad) return py::make_tuple(loss, grad);
        return std::move(loss);
      },
      doc<S>("aldmp_path_loss_shared(spec, params (B, P), basis_matrix (n, N + 3), targets (B, n, d), with_grad=True, threads=0) -> (loss (B,), grad (B, P)): the path loss on one shared grid, as matrix products."),
      py::arg("spec"), py::arg("params").noconvert(), py::arg("basis_matrix").noconvert(),
      py::arg("targets").noconvert(), py::arg("with_grad") = true, py::arg("threads") = 0);

  m.def(
      "aldmp_basis_matrix",
      [](const Spec& spec, Arr<S> grid) {
        check_shape(grid, "grid", {-1}, "(n,)");
        Arr<S> A({grid.shape(0), static_cast<py::ssize_t>(spec.n_basis() + 3)});
        S* pa = A.mutable_data();
        {
          py::gil_scoped_release nogil;
          dmptools::aldmp_basis_matrix<S>(spec, grid.data(), grid.shape(0), pa);
        }
        return A;
      },
      doc<S>("aldmp_basis_matrix(spec, grid (n,)) -> A (n, N + 3) with y_l(s_i) = A[i] . [w_l, g_l, y0_l, y'0_l]."),
      py::arg("spec"), py::arg("grid").noconvert());

  m.def(
      "dmp_fit",
      [](const Spec& spec, Arr<S> demos, Lengths lengths, double dt, double ridge, double goal_floor,
         bool trajectory_fit, int threads) {
        const int P = spec.dmp_n_params(), d = spec.n_dims;
        check_shape(demos, "demos", {-1, -1, d}, "(batch, t_max, n_dims)");
        const auto B = demos.shape(0);
        check_shape(lengths, "lengths", {B}, "(batch,)");
        Arr<S> params({B, static_cast<py::ssize_t>(P)});
        S* pp = params.mutable_data();
        {
          py::gil_scoped_release nogil;
          dmptools::dmp_fit<S>(spec, demos.data(), B, demos.shape(1), lengths.data(), dt, ridge,
                               goal_floor, trajectory_fit, pp, threads);
        }
        return params;
      },
      doc<S>("dmp_fit(spec, demos (B, T, d), lengths (B,), dt, ridge, goal_floor, trajectory_fit=False, threads=0) -> params (B, P); demonstrations need at least Spec.min_demo_samples samples."),
      py::arg("spec"), py::arg("demos").noconvert(), py::arg("lengths").noconvert(), py::arg("dt"),
      py::arg("ridge"), py::arg("goal_floor"), py::arg("trajectory_fit") = false, py::arg("threads") = 0);

  m.def(
      "aldmp_fit",
      [](const Spec& spec, Arr<S> paths, Lengths lengths, double ridge, double rel_tol, int threads) {
        const int P = spec.aldmp_n_params(), d = spec.n_dims;
        check_shape(paths, "paths", {-1, -1, d}, "(batch, n_max, n_dims)");
        const auto B = paths.shape(0), n_max = paths.shape(1);
        check_shape(lengths, "lengths", {B}, "(batch,)");
        Arr<S> params({B, static_cast<py::ssize_t>(P)}), s({B, n_max}), L({B});
        std::vector<py::ssize_t> shape{B, n_max, d};
        Arr<S> y(shape), dy(shape), ddy(shape);
        Lengths n_out({B});
        for (Arr<S>* a : {&s, &y, &dy, &ddy}) std::fill(a->mutable_data(), a->mutable_data() + a->size(), S(0));
        S *pp = params.mutable_data(), *ps = s.mutable_data(), *pL = L.mutable_data(), *py = y.mutable_data(),
          *pdy = dy.mutable_data(), *pddy = ddy.mutable_data();
        std::int64_t* pn = n_out.mutable_data();
        {
          py::gil_scoped_release nogil;
          dmptools::aldmp_fit<S>(spec, paths.data(), B, n_max, lengths.data(), ridge, rel_tol, pp, py, ps,
                                 pdy, pddy, pL, pn, threads);
        }
        return py::make_tuple(params, y, s, dy, ddy, L, n_out);
      },
      doc<S>("aldmp_fit(spec, paths (B, n, d), lengths (B,), ridge, rel_tol, threads=0) -> (params, points, grid, dy, ddy, arc_length, lengths): normalized AL-DMPs from point sequences (2.22)-(2.26)."),
      py::arg("spec"), py::arg("paths").noconvert(), py::arg("lengths").noconvert(), py::arg("ridge"),
      py::arg("rel_tol"), py::arg("threads") = 0);
}

// Offsets (n_pairs + 1,) into (n_points, d): non-decreasing, within the array.
void check_offsets(const Lengths& offsets, py::ssize_t n_points, const char* name) {
  const auto* o = offsets.data();
  for (py::ssize_t p = 0; p + 1 < offsets.shape(0); ++p)
    if (o[p] < 0 || o[p + 1] < o[p] || o[p + 1] > n_points)
      throw std::invalid_argument(std::string(name) + " do not index the points: offsets[" + std::to_string(p) +
                                  ":" + std::to_string(p + 2) + "] = " + std::to_string(o[p]) + ", " +
                                  std::to_string(o[p + 1]) + " with " + std::to_string(n_points) + " points");
}

void bind_dtw(py::module_& m) {
  m.def(
      "dtw_distances",
      [](Arr<double> a_points, Lengths a_offsets, Arr<double> b_points, Lengths b_offsets, std::int64_t band,
         int norm, int threads) {
        check_shape(a_points, "a_points", {-1, -1}, "(n_points, n_dims)");
        const auto d = a_points.shape(1);
        check_shape(b_points, "b_points", {-1, d}, "(n_points, n_dims) like a_points");
        check_shape(a_offsets, "a_offsets", {-1}, "(n_pairs + 1,)");
        const auto n_pairs = a_offsets.shape(0) - 1;
        if (n_pairs < 0) throw std::invalid_argument("a_offsets must have n_pairs + 1 >= 1 entries");
        check_shape(b_offsets, "b_offsets", {n_pairs + 1}, "(n_pairs + 1,) like a_offsets");
        check_offsets(a_offsets, a_points.shape(0), "a_offsets");
        check_offsets(b_offsets, b_points.shape(0), "b_offsets");
        if (norm < 0 || norm > 2) throw std::invalid_argument("norm must be 0, 1 or 2, got " + std::to_string(norm));
        dmptools::check_finite(a_points.data(), a_points.shape(0), d, "paths_a");
        dmptools::check_finite(b_points.data(), b_points.shape(0), d, "paths_b");
        Arr<double> out({n_pairs});
        double* po = out.mutable_data();
        {
          py::gil_scoped_release nogil;
          dmptools::dtw_distances(a_points.data(), a_offsets.data(), b_points.data(), b_offsets.data(), n_pairs,
                                  static_cast<int>(d), band, static_cast<dmptools::DtwNorm>(norm), po, threads);
        }
        return out;
      },
      "dtw_distances(a_points (n, d), a_offsets (pairs + 1,), b_points, b_offsets, band=-1, norm=1, threads=0) -> (pairs,): DTW distance of each pair of ragged paths (norm 0: the accumulated cost D, 1: D / (n + m), 2: D per cell of the warping path); band < 0: none.",
      py::arg("a_points").noconvert(), py::arg("a_offsets").noconvert(), py::arg("b_points").noconvert(),
      py::arg("b_offsets").noconvert(), py::arg("band") = -1, py::arg("norm") = 1, py::arg("threads") = 0);
}

// The x86-64 levels this CPU runs, lowest first ("x86-64-v2", "x86-64-v3", "x86-64-v4"); empty on
// other architectures. This file is compiled once, for the baseline, and linked into every level.
std::vector<std::string> cpu_levels() {
  std::vector<std::string> levels;
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  __builtin_cpu_init();
  if (__builtin_cpu_supports("x86-64-v2")) levels.push_back("x86-64-v2");
  if (__builtin_cpu_supports("x86-64-v3")) levels.push_back("x86-64-v3");
  if (__builtin_cpu_supports("x86-64-v4")) levels.push_back("x86-64-v4");
#endif
  return levels;
}

}  // namespace

namespace dmptools {

void bind_module(py::module_& m, const char* level) {
  m.doc() = "dmptools C++ core: DMP / normalized AL-DMP integration with exact sensitivities.";
  m.attr("kernel_level") = level;
  m.def("cpu_levels", &cpu_levels, "cpu_levels() -> [str]: the x86-64 levels (x86-64-v2 ... v4) this CPU runs.");
  // module_local: several levels may be imported side by side (tests compare them), each with its own Spec
  py::class_<Spec>(m, "Spec", py::module_local())
      .def(py::init<int, std::vector<double>, std::vector<double>, double, double, double, bool, double>(),
           py::arg("n_dims"), py::arg("centers"), py::arg("widths"), py::arg("alpha_z"), py::arg("beta_z"),
           py::arg("alpha_x"), py::arg("scale_forcing"), py::arg("rbf_cutoff"))
      .def_readonly("n_dims", &Spec::n_dims)
      .def_property_readonly("n_basis", &Spec::n_basis)
      .def_property_readonly("dmp_n_params", &Spec::dmp_n_params)
      .def_property_readonly("aldmp_n_params", &Spec::aldmp_n_params)
      .def_property_readonly("min_demo_samples", &dmptools::min_demo_samples,
                             "Fewest samples of a demonstration DMP.fit accepts (tau above alpha_z dt / 4).");
  bind<double>(m);
  bind<float>(m);
  bind_dtw(m);
  m.def(
      "fma_peak",
      [](std::int64_t iterations, bool float32) {
        if (iterations < 0) throw std::invalid_argument("iterations must be >= 0, got " + std::to_string(iterations));
        py::gil_scoped_release nogil;
        return float32 ? double(dmptools::fma_peak<float>(iterations)) : dmptools::fma_peak<double>(iterations);
      },
      "fma_peak(iterations, float32=False) -> float: runs iterations x fma_peak_chains independent vector FMAs "
      "of this level's register width (time it for the FMA rate of this core now); returns their sum.",
      py::arg("iterations"), py::arg("float32") = false);
  m.attr("fma_peak_chains") = dmptools::fma_peak_chains();
  m.attr("lanes_per_register") =
      py::dict(py::arg("float32") = dmptools::lanes_per_register<float>(),
               py::arg("float64") = dmptools::lanes_per_register<double>());
}

}  // namespace dmptools
