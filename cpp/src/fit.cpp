#include "dmptools/fit.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <stdexcept>
#include <vector>

#include "basis.hpp"
#include "fail.hpp"
#include "parallel.hpp"
#include "unit_response.hpp"
#include "dmptools/validate.hpp"

namespace dmptools {

namespace {

using MatXd = Eigen::MatrixXd;
using VecXd = Eigen::VectorXd;
using RowMatXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Solves min_w |a_l Phi w - f_l|^2 + lambda_l |w|^2 for every column f_l of F, with
// Phi^T Phi = A and Phi^T F = B given; a_l = 1 unless the forcing is scaled by (g - y0).
// lambda_l = rel_ridge[l] * mean(diag A), so rel_ridge is dimensionless relative to a_l^2.
RowMatXd solve_weights(const MatXd& A, const MatXd& B, const VecXd& a, const VecXd& rel_ridge) {
  const int N = static_cast<int>(A.rows()), d = static_cast<int>(B.cols());
  const double mean_diag = A.diagonal().mean();
  RowMatXd W(d, N);
  for (int l = 0; l < d; ++l) {
    const double lam = rel_ridge[l] * mean_diag;
    MatXd H = a[l] * a[l] * A;
    H.diagonal().array() += lam > 0 ? lam : 1e-300;
    W.row(l) = Eigen::LDLT<MatXd>(H).solve(a[l] * B.col(l)).transpose();
  }
  return W;
}

// Rows phi_k(x_i) of the least-squares problem, one per phase.
MatXd design_matrix(const Spec& spec, const VecXd& x) {
  const int N = spec.n_basis();
  Basis<double, 1> basis(spec);
  LaneVec<double, 1> phi(N);
  MatXd Phi(x.size(), N);
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    basis.eval(Lane<double, 1>::Constant(x[i]), phi.data());
    for (int k = 0; k < N; ++k) Phi(i, k) = phi[k][0];
  }
  return Phi;
}

VecXd extent_of(const RowMatXd& Y) {
  VecXd e = (Y.colwise().maxCoeff() - Y.colwise().minCoeff()).transpose();
  for (int l = 0; l < e.size(); ++l)
    if (!(e[l] > 0)) e[l] = 1;
  return e;
}

template <class S>
void dmp_fit_one(const Spec& spec, const S* demo, std::ptrdiff_t T, double dt, double ridge,
                 double goal_floor, bool trajectory_fit, S* p) {
  const int d = spec.n_dims, N = spec.n_basis();
  const double az = spec.alpha_z, bz = spec.beta_z, ax = spec.alpha_x;
  const RowMatXd Y = Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
                         demo, T, d).template cast<double>();
  const double tau = double(T - 1) * dt;
  const VecXd y0 = Y.row(0).transpose(), g = Y.row(T - 1).transpose();
  // z_i = tau (y_{i+1} - y_i) / dt, the velocity that the Euler step y_{i+1} = y_i + dt z_i / tau needs
  const RowMatXd Z = tau / dt * (Y.bottomRows(T - 1) - Y.topRows(T - 1));
  const std::ptrdiff_t R = T - 2;  // rows with a defined forcing value
  MatXd F(R, d);
  VecXd x(R);  // Euler phase, as in the rollout
  for (std::ptrdiff_t i = 0; i < R; ++i) {
    // tau zdot_i - alpha_z (beta_z (g - y_i) - z_i) = a * F(x_i), from (2.1)
    F.row(i) = tau / dt * (Z.row(i + 1) - Z.row(i)) -
               az * (bz * (g.transpose() - Y.row(i)) - Z.row(i));
    x[i] = i ? x[i - 1] * (1 - ax * dt / tau) : 1.0;
  }
  const MatXd Phi = design_matrix(spec, x);
  // Scaled form: a_l = g_l - y0_l -> 0 for a curve that closes in dimension l, where the weights
  // f / a_l diverge. Tikhonov regularisation of strength (goal_floor * extent_l)^2 keeps them
  // bounded; it is negligible where |a_l| >> goal_floor * extent_l.
  VecXd a = VecXd::Ones(d), rel_ridge = VecXd::Constant(d, ridge);
  if (spec.scale_forcing) {
    a = g - y0;
    rel_ridge = (ridge + goal_floor * goal_floor) * extent_of(Y).array().square();  // both relative to a^2
  }
  RowMatXd W;
  if (!trajectory_fit) {
    W = solve_weights(Phi.transpose() * Phi, Phi.transpose() * F, a, rel_ridge);
  } else {
    // y_l = a_l U w_l + g_l G + y0_l (1 - G) on the Euler grid (docs/math.md): least squares on
    // the trajectory itself, i.e. the minimiser of the loss (2.36) over the weights.
    using L = Lane<double, 1>;
    const L step = L::Constant(dt / tau);
    MatXd Um(T, N);
    VecXd Gv(T);
    LaneVec<double, 1> phi(N), U(N, L::Zero()), Uz(N, L::Zero());
    L G = L::Zero(), Gz = L::Zero();
    Basis<double, 1> basis(spec);
    double phase = 1;
    for (std::ptrdiff_t i = 0; i < T; ++i) {
      for (int k = 0; k < N; ++k) Um(i, k) = U[k][0];
      Gv[i] = G[0];
      basis.eval(L::Constant(phase), phi.data());
      unit_response_step(U, Uz, G, Gz, phi, step, az, bz);
      phase *= 1 - ax * step[0];
    }
    const RowMatXd Rm = Y - Gv * g.transpose() - (VecXd::Ones(T) - Gv) * y0.transpose();
    W = solve_weights(Um.transpose() * Um, Um.transpose() * Rm, a, rel_ridge);
  }
  Eigen::Map<Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(p, d, N) = W.cast<S>();
  p[spec.dmp_tau_index()] = S(tau);
  for (int l = 0; l < d; ++l) {
    p[spec.dmp_g_index() + l] = S(g[l]);
    p[spec.dmp_y0_index() + l] = S(y0[l]);
  }
}

template <class S>
void aldmp_fit_one(const Spec& spec, const S* path, std::ptrdiff_t n_in, double ridge, double rel_tol,
                   std::ptrdiff_t b, S* p, S* y_out, S* s_out, S* dy_out, S* ddy_out, S* L_out,
                   std::int64_t* n_out) {
  const int d = spec.n_dims, N = spec.n_basis();
  const double az = spec.alpha_z, bz = spec.beta_z, ax = spec.alpha_x;
  const RowMatXd P0 = Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
                          path, n_in, d).template cast<double>();
  // Distances are squared below: a path must span a range where that neither overflows nor
  // underflows (1e300 would read as one point, for squares of inf; 1e-300 for squares of 0).
  const double extent = (P0.colwise().maxCoeff() - P0.colwise().minCoeff()).maxCoeff();
  const double largest = P0.cwiseAbs().maxCoeff();
  if (largest > 1e150 || (extent > 0 && extent < 1e-150))
    fail("paths[", b, "] spans ", extent, " with coordinates up to ", largest,
         ": a fit squares distances, so a path must span more than 1e-150 with coordinates below 1e150; "
         "rescale it");
  double total = 0;
  for (std::ptrdiff_t i = 1; i < n_in; ++i) total += (P0.row(i) - P0.row(i - 1)).norm();
  // Drop repeated points: the arc-length parametrisation needs y_i != y_{i-1}. The tolerance is
  // relative to the path length and to the coordinates' magnitude (their rounding level).
  const double tol = rel_tol * std::max(total, P0.cwiseAbs().maxCoeff());
  std::vector<std::ptrdiff_t> keep{0};
  for (std::ptrdiff_t i = 1; i < n_in; ++i)
    if ((P0.row(i) - P0.row(keep.back())).norm() > tol) keep.push_back(i);
  const std::ptrdiff_t n = static_cast<std::ptrdiff_t>(keep.size());
  if (n < 3) {
    std::ostringstream os;
    os << "paths[" << b << "] has " << n << " distinct point(s); a normalized AL-DMP fit needs at least 3";
    throw std::invalid_argument(os.str());
  }
  RowMatXd Y(n, d);
  for (std::ptrdiff_t i = 0; i < n; ++i) Y.row(i) = P0.row(keep[i]);
  VecXd s(n);
  s[0] = 0;
  double L = 0;
  for (std::ptrdiff_t i = 1; i < n; ++i) s[i] = (L += (Y.row(i) - Y.row(i - 1)).norm());  // (2.22)
  s /= L;                                                                                   // (2.23)
  s[n - 1] = 1;
  RowMatXd D1(n, d), D2(n, d);
  for (std::ptrdiff_t i = 0; i + 1 < n; ++i) D1.row(i) = (Y.row(i + 1) - Y.row(i)) / (s[i + 1] - s[i]);  // (2.24)
  D1.row(n - 1) = D1.row(n - 2);
  for (std::ptrdiff_t i = 0; i + 2 < n; ++i) D2.row(i) = (D1.row(i + 1) - D1.row(i)) / (s[i + 1] - s[i]);  // (2.25)
  D2.row(n - 2) = D2.row(n - 3);
  D2.row(n - 1) = D2.row(n - 3);
  const VecXd g = Y.row(n - 1).transpose();
  const std::ptrdiff_t R = n - 2;
  MatXd F(R, d);
  VecXd x(R);  // Euler phase on the grid, as in the rollout
  for (std::ptrdiff_t i = 0; i < R; ++i) {
    F.row(i) = D2.row(i) - az * (bz * (g.transpose() - Y.row(i)) - D1.row(i));  // (2.26)
    x[i] = i ? x[i - 1] * (1 - ax * (s[i] - s[i - 1])) : 1.0;
  }
  const MatXd Phi = design_matrix(spec, x);
  const RowMatXd W = solve_weights(Phi.transpose() * Phi, Phi.transpose() * F, VecXd::Ones(d),
                                   VecXd::Constant(d, ridge));
  Eigen::Map<Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(p, d, N) = W.cast<S>();
  for (int l = 0; l < d; ++l) {
    p[spec.aldmp_g_index() + l] = S(g[l]);
    p[spec.aldmp_y0_index() + l] = S(Y(0, l));
    p[spec.aldmp_dy0_index() + l] = S(D1(0, l));
  }
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    s_out[i] = S(s[i]);
    for (int l = 0; l < d; ++l) {
      y_out[i * d + l] = S(Y(i, l));
      dy_out[i * d + l] = S(D1(i, l));
      ddy_out[i * d + l] = S(D2(i, l));
    }
  }
  *L_out = S(L);
  *n_out = n;
}

template <class S>
void check_fit_inputs(const Spec& spec, const S* data, std::ptrdiff_t batch, std::ptrdiff_t t_max,
                      const std::int64_t* lengths, double ridge, const char* name) {
  check_batch(batch);
  if (t_max < 3)
    throw std::invalid_argument(std::string(name) + " has " + std::to_string(t_max) +
                                " samples per sequence; a fit needs at least 3");
  check_lengths(lengths, batch, t_max, 3, "lengths");
  check_finite_padded(data, batch, t_max, spec.n_dims, lengths, name);
  if (!(ridge >= 0)) throw std::invalid_argument("ridge must be >= 0, got " + std::to_string(ridge));
}

// tau = (T - 1) dt must exceed alpha_z dt / 4, where the explicit Euler step of the critically
// damped attractor stops being stable: a shorter demonstration is reproduced over its own samples
// but its rollout diverges right after them (by thousands of pixels for 12 samples).
void check_euler_stable(const Spec& spec, const std::int64_t* lengths, std::ptrdiff_t batch, double dt) {
  const double limit = spec.alpha_z * dt / 4;
  for (std::ptrdiff_t b = 0; b < batch; ++b) {
    const double tau = double(lengths[b] - 1) * dt;
    if (lengths[b] < min_demo_samples(spec))  // compared in samples: no rounding of (T - 1) dt
      fail("demos[", b, "] has ", lengths[b], " samples: tau = (T - 1) dt = ", tau,
           " is not above the explicit Euler stability limit alpha_z dt / 4 = ", limit,
           ", so its rollout would diverge; give at least ", min_demo_samples(spec), " samples (or a smaller dt)");
  }
}

}  // namespace

template <class S>
void dmp_fit(const Spec& spec, const S* demos, std::ptrdiff_t batch, std::ptrdiff_t t_max,
             const std::int64_t* lengths, double dt, double ridge, double goal_floor, bool trajectory_fit,
             S* params, int threads) {
  check_dt(dt);
  check_fit_inputs(spec, demos, batch, t_max, lengths, ridge, "demos");
  if (!(goal_floor >= 0)) throw std::invalid_argument("goal_floor must be >= 0");
  check_euler_stable(spec, lengths, batch, dt);
  const int P = spec.dmp_n_params(), d = spec.n_dims;
  parallel_for(batch, effective_threads(threads, batch, double(t_max) * 40 * spec.n_basis()),
               [&](std::ptrdiff_t b) {
                 dmp_fit_one<S>(spec, demos + b * t_max * d, lengths[b], dt, ridge, goal_floor, trajectory_fit,
                                params + b * P);
               });
}

template <class S>
void aldmp_fit(const Spec& spec, const S* paths, std::ptrdiff_t batch, std::ptrdiff_t n_max,
               const std::int64_t* lengths, double ridge, double rel_tol, S* params, S* y, S* s,
               S* dy, S* ddy, S* arc_length, std::int64_t* out_lengths, int threads) {
  check_fit_inputs(spec, paths, batch, n_max, lengths, ridge, "paths");
  if (!(rel_tol >= 0)) throw std::invalid_argument("rel_tol must be >= 0");
  const int P = spec.aldmp_n_params(), d = spec.n_dims;
  parallel_for(batch, effective_threads(threads, batch, double(n_max) * 40 * spec.n_basis()),
               [&](std::ptrdiff_t b) {
                 const std::ptrdiff_t o = b * n_max * d;
                 aldmp_fit_one<S>(spec, paths + o, lengths[b], ridge, rel_tol, b, params + b * P, y + o,
                                  s + b * n_max, dy + o, ddy + o, arc_length + b, out_lengths + b);
               });
}

#define DMPTOOLS_INSTANTIATE(S)                                                                    \
  template void dmp_fit<S>(const Spec&, const S*, std::ptrdiff_t, std::ptrdiff_t,                 \
                           const std::int64_t*, double, double, double, bool, S*, int);           \
  template void aldmp_fit<S>(const Spec&, const S*, std::ptrdiff_t, std::ptrdiff_t,               \
                             const std::int64_t*, double, double, S*, S*, S*, S*, S*, S*,         \
                             std::int64_t*, int);
DMPTOOLS_INSTANTIATE(float)
DMPTOOLS_INSTANTIATE(double)
#undef DMPTOOLS_INSTANTIATE

}  // namespace dmptools
