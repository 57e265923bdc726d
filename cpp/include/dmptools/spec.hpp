// Constants and parameter layout shared by DMPs and normalized AL-DMPs.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace dmptools {

// Everything the integrators need besides the per-sample parameters.
// Built once (Python: dmptools.DMP / dmptools.ALDMP) and validated on construction.
struct Spec {
  int n_dims = 2;               // d_m
  std::vector<double> centers;  // c_k, k = 1..N (2.5)
  std::vector<double> widths;   // h_k, k = 1..N (2.5)
  double alpha_z = 48.0;
  double beta_z = 12.0;
  double alpha_x = 2.0;
  bool scale_forcing = false;   // DMP only: multiply F by (g - y0) as in (2.1)
  double rbf_cutoff = 50.0;     // psi_k / max_j psi_j below exp(-rbf_cutoff) is set to 0

  Spec(int n_dims, std::vector<double> centers, std::vector<double> widths, double alpha_z,
       double beta_z, double alpha_x, bool scale_forcing, double rbf_cutoff);

  int n_basis() const { return static_cast<int>(centers.size()); }
  // DMP layout: w (d x N, row-major), tau, g (d), y0 (d).
  int dmp_n_params() const { return n_dims * n_basis() + 1 + 2 * n_dims; }
  int dmp_tau_index() const { return n_dims * n_basis(); }
  int dmp_g_index() const { return n_dims * n_basis() + 1; }
  int dmp_y0_index() const { return n_dims * n_basis() + 1 + n_dims; }
  // Normalized AL-DMP layout: w (d x N, row-major), g (d), y0 (d), y'0 (d).
  int aldmp_n_params() const { return n_dims * n_basis() + 3 * n_dims; }
  int aldmp_g_index() const { return n_dims * n_basis(); }
  int aldmp_y0_index() const { return n_dims * n_basis() + n_dims; }
  int aldmp_dy0_index() const { return n_dims * n_basis() + 2 * n_dims; }
};

// The fewest samples T of a demonstration whose tau = (T - 1) dt exceeds the explicit Euler
// stability limit alpha_z dt / 4 (independent of dt): 14 for alpha_z = 48.
inline std::int64_t min_demo_samples(const Spec& spec) {
  return static_cast<std::int64_t>(std::floor(spec.alpha_z / 4)) + 2;
}

}  // namespace dmptools
