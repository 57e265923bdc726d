#include "dmptools/dmp.hpp"

#include <algorithm>
#include <vector>

#include "basis.hpp"
#include "lanes.hpp"
#include "parallel.hpp"
#include "residual.hpp"
#include "unit_response.hpp"  // unit_response_goal
#include "dmptools/validate.hpp"

namespace dmptools {

namespace {

// The parameters of W samples, one per lane (see lanes.hpp).
template <class S, int W>
struct DmpLanes {
  using V = Lane<S, W>;
  int d, N;
  LaneVec<S, W> w;  // (d, N)
  V tau, inv_tau, step;
  LaneVec<S, W> g, y0, a;  // a: multiplier of F per dimension, g - y0 (scaled) or 1

  DmpLanes(const Spec& spec, const S* params, const std::ptrdiff_t* idx, S dt)
      : d(spec.n_dims), N(spec.n_basis()), w(std::size_t(d) * N), g(d), y0(d), a(d) {
    const int P = spec.dmp_n_params();
    for (int j = 0; j < W; ++j) {
      const S* p = params + idx[j] * P;
      for (int m = 0; m < d * N; ++m) w[m][j] = p[m];
      tau[j] = p[spec.dmp_tau_index()];
      for (int l = 0; l < d; ++l) g[l][j] = p[spec.dmp_g_index() + l], y0[l][j] = p[spec.dmp_y0_index() + l];
    }
    for (int l = 0; l < d; ++l) a[l] = spec.scale_forcing ? V(g[l] - y0[l]) : V::Ones();
    inv_tau = tau.inverse();
    step = dt * inv_tau;
  }
};

// Calls body(std::integral_constant<int, D>) with D = d for the planar case, else D = 0.
template <class Body>
void with_dims(int d, Body&& body) {
  if (d == 2)
    body(std::integral_constant<int, 2>{});
  else
    body(std::integral_constant<int, 0>{});
}

// D > 0 fixes the dimensions at compile time (see sensitivity_group), D = 0 takes them from the spec.
template <class S, int W, int D>
void rollout_group(const Spec& spec, const S* params, const std::ptrdiff_t* idx, int n_valid,
                   std::ptrdiff_t n_steps, S dt, S* y_out, S* yd_out, S* ydd_out) {
  using V = Lane<S, W>;
  const S az = S(spec.alpha_z), bz = S(spec.beta_z), ax = S(spec.alpha_x);
  const DmpLanes<S, W> q(spec, params, idx, dt);
  const int d = D > 0 ? D : q.d, N = q.N;
  Basis<S, W> basis(spec);
  PerDim<S, W, D> y(d), z(d, V::Zero()), f(d);  // f: sum_k w_lk phi_k
  for (int l = 0; l < d; ++l) y[l] = q.y0[l];
  const V decay = S(1) - ax * q.step;  // (2.3): x_{i+1} = x_i (1 - alpha_x dt / tau)
  V x = V::Ones();
  for (std::ptrdiff_t i = 0; i < n_steps; ++i) {
    basis.prepare(x, false);
    for (int l = 0; l < d; ++l) f[l] = V::Zero();
    for (int k = basis.lo(); k < basis.hi(); ++k) {
      const V phi = basis.phi(k);
      for (int l = 0; l < d; ++l) f[l] += q.w[l * N + k] * phi;
    }
    for (int l = 0; l < d; ++l) {
      const V zdot = (az * (bz * (q.g[l] - y[l]) - z[l]) + q.a[l] * f[l]) * q.inv_tau;  // (2.1)
      for (int j = 0; j < n_valid; ++j) {
        const std::ptrdiff_t o = (idx[j] * n_steps + i) * d + l;
        y_out[o] = y[l][j];
        if (yd_out) yd_out[o] = z[l][j] * q.inv_tau[j];  // (2.2)
        if (ydd_out) ydd_out[o] = zdot[j] * q.inv_tau[j];
      }
      y[l] += q.step * z[l];
      z[l] += dt * zdot;
    }
    x *= decay;
  }
}

// Integrates W samples with their sensitivities for n_steps samples. At each step i,
// residual(i, y, e) writes the lane vectors e_l = dL/dy_l and returns the lanes' loss
// contributions; the gradient sum_i e_i . dy_i/dp of lane j is written to grad_of(j) (P values)
// for the first n_valid lanes. Returns the summed loss per lane.
//
// Every derivative is the exact derivative of the explicit Euler map the state follows:
//   weights   by the discrete adjoint. With s_i = (y_i, z_i) per dimension, s_{i+1} = A s_i +
//             (0, step a_l F_i) and A = [[1, step], [-step az bz, 1 - step az]], so
//             dL/dw_lk = a_l step sum_i lz_{i+1} phi_k(x_i), where (ly, lz)_i = (e_i, 0) + A^T (ly,
//             lz)_{i+1} runs backwards from (e_{n-1}, 0). This is sum_i e_i U_k,i of the forward
//             unit responses (2.43)-(2.45) summed in the other order: the backward pass costs d
//             FMAs per basis function inside the basis window and a step, against a unit
//             response per basis function (inside the window or not) and step forwards.
//   G, Gz     d(y_l, z_l)/d g_l from the attractor term only (2.46)-(2.47); the response to
//             y0 is 1 - G (2.48)-(2.52); in the scaled form both also get +-sum_k w_lk U_k
//   x_tau, y_tau, z_tau  d(x, y, z)/d tau (2.54)-(2.58), forwards
//
// The forward pass keeps e_i and the basis values phi_k(x_i) inside each step's window
// (Basis::lo, hi) for the backward pass. D > 0 fixes the dimensions at compile time (the
// per-dimension sums then stay in registers); D = 0 takes them from the spec.
template <class S, int W, int D, class Residual, class GradOf>
Lane<S, W> sensitivity_group(const Spec& spec, const S* params, const std::ptrdiff_t* idx, int n_valid,
                             std::ptrdiff_t n_steps, S dt, Residual&& residual, GradOf&& grad_of) {
  using V = Lane<S, W>;
  const S az = S(spec.alpha_z), bz = S(spec.beta_z), ax = S(spec.alpha_x);
  const DmpLanes<S, W> q(spec, params, idx, dt);
  const int d = D > 0 ? D : q.d, N = q.N;
  const V step = q.step, inv_tau = q.inv_tau;
  // The per-dimension states in registers where D fixes their count (PerDim): in heap vectors the
  // compiler must reload them after every store through the buffers below.
  PerDim<S, W, D> y(d), z(d, V::Zero()), y_tau(d, V::Zero()), z_tau(d, V::Zero()), e(d);
  PerDim<S, W, D> eG(d, V::Zero()), e_sum(d, V::Zero());
  for (int l = 0; l < d; ++l) y[l] = q.y0[l];
  // Pass 1, the basis along the phases. The phase follows x_{i+1} = x_i decay whatever the states
  // do, so the basis values and the forcing sums f_l = sum_k w_lk phi_k and ft_l = sum_k w_lk dphi_k
  // of every step come first: the steps' long chains (max, exp, sum, inverse, forcing sums) do not
  // depend on each other, and pass 2's recurrences are a short chain through the stored sums (the
  // split made the fused loss 5-13 % faster at v4, docs/performance.md).
  // phi_k(x_i) is kept inside each step's window for the backward pass (grown as needed: a window
  // is about half the basis functions at the default cutoff).
  const std::ptrdiff_t n_moves = n_steps - 1;  // the steps that move the state
  ScratchVec<S, W>& E = scratch<S, W, Scratch::Errors>(std::size_t(n_steps) * d);
  ScratchVec<S, W>& Fs = scratch<S, W, Scratch::Forcing>(std::size_t(n_moves) * 2 * d);
  ScratchVec<S, W>& Phi = scratch<S, W, Scratch::Basis>(std::size_t(n_steps) * std::min(N, 16));
  std::vector<int> lo(n_steps), hi(n_steps);
  std::size_t at = 0;
  const V decay = S(1) - ax * step;
  {
    Basis<S, W> basis(spec);
    PerDim<S, W, D> f(d), ft(d);
    V x = V::Ones();
    for (std::ptrdiff_t i = 0; i < n_moves; ++i) {
      basis.prepare(x, true);
      // The window in locals: the stores through phi_i would make the compiler reload lo[i] and
      // hi[i] at every basis function.
      const int lo_i = basis.lo(), hi_i = basis.hi();
      lo[i] = lo_i, hi[i] = hi_i;
      for (int l = 0; l < d; ++l) f[l] = V::Zero(), ft[l] = V::Zero();
      if (at + std::size_t(N) > Phi.size()) Phi.resize(std::max(2 * Phi.size(), at + std::size_t(N)));
      V* __restrict phi_i = Phi.data() + at;  // phi_i[k - lo_i]: phi_k(x_i)
      at += std::size_t(hi_i - lo_i);
      for (int k = lo_i; k < hi_i; ++k) {
        const V phi = basis.phi(k), dphi = basis.dphi(k, phi);
        phi_i[k - lo_i] = phi;
        for (int l = 0; l < d; ++l) {
          const V& w = q.w[l * N + k];
          f[l] += w * phi;
          ft[l] += w * dphi;
        }
      }
      for (int l = 0; l < d; ++l) Fs[(i * 2 + 0) * d + l] = f[l], Fs[(i * 2 + 1) * d + l] = ft[l];
      x *= decay;  // (2.3)
    }
  }
  // Pass 2, the states and their tau sensitivities.
  V x = V::Ones(), x_tau = V::Zero(), G = V::Zero(), Gz = V::Zero(), e_tau = V::Zero(), loss = V::Zero();
  for (std::ptrdiff_t i = 0;; ++i) {
    loss += residual(i, y, e);
    for (int l = 0; l < d; ++l) {
      E[i * d + l] = e[l];
      eG[l] += G * e[l];
      e_sum[l] += e[l];
      e_tau += e[l] * y_tau[l];
    }
    if (i + 1 == n_steps) break;  // the last sample: its error meets the sensitivities, nothing moves on

    for (int l = 0; l < d; ++l) {
      const V& f = Fs[(i * 2 + 0) * d + l];
      const V f_tau = Fs[(i * 2 + 1) * d + l] * x_tau;
      const V zdot = (az * (bz * (q.g[l] - y[l]) - z[l]) + q.a[l] * f) * inv_tau;
      // d/dtau: (2.54)-(2.55)
      const V z_tau_next = z_tau[l] + step * (az * (-bz * y_tau[l] - z_tau[l]) + q.a[l] * f_tau - zdot);
      y_tau[l] += step * (z_tau[l] - inv_tau * z[l]);
      z_tau[l] = z_tau_next;
      // state (2.1)-(2.2)
      y[l] += step * z[l];
      z[l] += dt * zdot;
    }
    x_tau = x_tau * decay + ax * step * inv_tau * x;  // (2.57)
    unit_response_goal(G, Gz, step, az, bz);  // to g: (2.46)-(2.47)
    x *= decay;  // (2.3)
  }

  // Backwards: M_lk = sum_i lz_{l,i+1} phi_k(x_i), times step at the end.
  LaneVec<S, W> M(std::size_t(d) * N, V::Zero());
  PerDim<S, W, D> ly(d), lz(d, V::Zero());
  for (int l = 0; l < d; ++l) ly[l] = E[(n_steps - 1) * d + l];
  const V c_yz = step * (az * bz), c_zz = S(1) - step * az;
  V* __restrict Mp = M.data();  // stores through M itself would reload M.data() at every basis function
  for (std::ptrdiff_t i = n_steps - 2; i >= 0; --i) {
    const int lo_i = lo[i], hi_i = hi[i];
    at -= std::size_t(hi_i - lo_i);
    const V* __restrict phi = Phi.data() + at;  // phi[k - lo_i]: phi_k(x_i)
    for (int k = lo_i; k < hi_i; ++k)
      for (int l = 0; l < d; ++l) Mp[l * N + k] += lz[l] * phi[k - lo_i];
    for (int l = 0; l < d; ++l) {
      const V ly_next = E[i * d + l] + ly[l] - c_yz * lz[l];
      lz[l] = step * ly[l] + c_zz * lz[l];
      ly[l] = ly_next;
    }
  }
  for (auto& m : M) m *= step;

  for (int j = 0; j < n_valid; ++j) {
    S* grad = grad_of(j);
    for (int l = 0; l < d; ++l) {
      S wM = 0;
      for (int k = 0; k < N; ++k) {
        grad[l * N + k] = q.a[l][j] * M[l * N + k][j];
        wM += q.w[l * N + k][j] * M[l * N + k][j];
      }
      S gg = eG[l][j], gy0 = e_sum[l][j] - eG[l][j];
      if (spec.scale_forcing) {  // a = g - y0 multiplies F: d/dg and -d/dy0 gain sum_k w_lk M_lk
        gg += wM;
        gy0 -= wM;
      }
      grad[spec.dmp_g_index() + l] = gg;
      grad[spec.dmp_y0_index() + l] = gy0;
    }
    grad[spec.dmp_tau_index()] = e_tau[j];
  }
  return loss;
}

// The samples' taus: lanes of similar tau share a narrow basis window (see LaneGroups).
template <class S>
std::vector<double> taus(const Spec& spec, const S* params, std::ptrdiff_t batch) {
  std::vector<double> t(batch);
  for (std::ptrdiff_t b = 0; b < batch; ++b) t[b] = double(params[b * spec.dmp_n_params() + spec.dmp_tau_index()]);
  return t;
}

double work_per_sample(const Spec& spec, std::ptrdiff_t n_steps) {
  return double(n_steps) * (12.0 * spec.n_basis() + 8.0 * spec.n_dims * spec.n_basis());
}

}  // namespace

template <class S>
void dmp_rollout(const Spec& spec, const S* params, std::ptrdiff_t batch, std::ptrdiff_t n_steps,
                 double dt, S* y, S* yd, S* ydd, int threads) {
  check_batch(batch);
  check_n_steps(n_steps);
  check_dt(dt);
  check_dmp_params(spec, params, batch);
  const std::vector<double> key = taus(spec, params, batch);
  run_lanes<lane_width<S>()>(batch, nullptr, key.data(), threads, work_per_sample(spec, n_steps) / 4,
                             [&](auto width, const std::ptrdiff_t* idx, int n_valid) {
                               with_dims(spec.n_dims, [&](auto dims) {
                                 rollout_group<S, decltype(width)::value, decltype(dims)::value>(
                                     spec, params, idx, n_valid, n_steps, S(dt), y, yd, ydd);
                               });
                             });
}

template <class S>
void dmp_rollout_vjp(const Spec& spec, const S* params, std::ptrdiff_t batch, std::ptrdiff_t n_steps,
                     double dt, const S* grad_y, S* grad_params, int threads) {
  check_batch(batch);
  check_n_steps(n_steps);
  check_dt(dt);
  check_dmp_params(spec, params, batch);
  check_finite_padded(grad_y, batch, n_steps, spec.n_dims, nullptr, "grad_y");
  const int P = spec.dmp_n_params(), d = spec.n_dims;
  const std::vector<double> key = taus(spec, params, batch);
  run_lanes<lane_width<S>()>(batch, nullptr, key.data(), threads, work_per_sample(spec, n_steps),
                             [&](auto width, const std::ptrdiff_t* idx, int n_valid) {
    constexpr int W = decltype(width)::value;
    const GivenGradient<S, W> residual(grad_y, n_steps, nullptr, idx, d);
    with_dims(d, [&](auto dims) {
      sensitivity_group<S, W, decltype(dims)::value>(spec, params, idx, n_valid, n_steps, S(dt), residual,
                                                     [&](int j) { return grad_params + idx[j] * P; });
    });
  });
}

template <class S>
void dmp_trajectory_loss(const Spec& spec, const S* params, std::ptrdiff_t batch, const S* targets,
                         std::ptrdiff_t t_max, const std::int64_t* lengths, double dt, S* loss,
                         S* grad_params, int threads) {
  check_batch(batch);
  check_dt(dt);
  check_dmp_params(spec, params, batch);
  check_lengths(lengths, batch, t_max, 1, "lengths");
  check_finite_padded(targets, batch, t_max, spec.n_dims, lengths, "targets");
  const int P = spec.dmp_n_params(), d = spec.n_dims;
  std::vector<S> unused_grads(grad_params ? 0 : std::size_t(batch) * P);
  S* grads = grad_params ? grad_params : unused_grads.data();
  const std::vector<double> key = taus(spec, params, batch);
  run_lanes<lane_width<S>()>(batch, lengths, key.data(), threads, work_per_sample(spec, t_max),
                             [&](auto width, const std::ptrdiff_t* idx, int n_valid) {
    constexpr int W = decltype(width)::value;
    std::ptrdiff_t n = 0;
    for (int j = 0; j < W; ++j) n = std::max<std::ptrdiff_t>(n, lengths[idx[j]]);
    const SquaredError<S, W> residual(targets, t_max, lengths, idx, d);
    Lane<S, W> lane_loss;
    with_dims(d, [&](auto dims) {
      lane_loss = sensitivity_group<S, W, decltype(dims)::value>(spec, params, idx, n_valid, n, S(dt), residual,
                                                                 [&](int j) { return grads + idx[j] * P; });
    });
    for (int j = 0; j < n_valid; ++j) loss[idx[j]] = lane_loss[j];
  });
}

#define DMPTOOLS_INSTANTIATE(S)                                                                        \
  template void dmp_rollout<S>(const Spec&, const S*, std::ptrdiff_t, std::ptrdiff_t, double, S*, S*, \
                               S*, int);                                                              \
  template void dmp_rollout_vjp<S>(const Spec&, const S*, std::ptrdiff_t, std::ptrdiff_t, double,     \
                                   const S*, S*, int);                                                \
  template void dmp_trajectory_loss<S>(const Spec&, const S*, std::ptrdiff_t, const S*,              \
                                       std::ptrdiff_t, const std::int64_t*, double, S*, S*, int);
DMPTOOLS_INSTANTIATE(float)
DMPTOOLS_INSTANTIATE(double)
#undef DMPTOOLS_INSTANTIATE

}  // namespace dmptools
