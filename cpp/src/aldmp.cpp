#include "dmptools/aldmp.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <vector>

#include "basis.hpp"
#include "lanes.hpp"
#include "parallel.hpp"
#include "residual.hpp"
#include "unit_response.hpp"
#include "dmptools/validate.hpp"

namespace dmptools {

namespace {

template <class S>
using RowMat = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// ---- W samples at once (lanes.hpp), each on its own grid --------------------------------------

template <class S, int W>
struct AlLanes {
  using V = Lane<S, W>;
  int d, N;
  LaneVec<S, W> w, g, y0, dy0;  // w: (d, N)
  std::ptrdiff_t n = 0;         // longest grid of the group
  AlLanes(const Spec& spec, const S* params, const std::ptrdiff_t* idx, const std::int64_t* lengths)
      : d(spec.n_dims), N(spec.n_basis()), w(std::size_t(d) * N), g(d), y0(d), dy0(d) {
    const int P = spec.aldmp_n_params();
    for (int j = 0; j < W; ++j) {
      const S* p = params + idx[j] * P;
      for (int m = 0; m < d * N; ++m) w[m][j] = p[m];
      for (int l = 0; l < d; ++l) {
        g[l][j] = p[spec.aldmp_g_index() + l];
        y0[l][j] = p[spec.aldmp_y0_index() + l];
        dy0[l][j] = p[spec.aldmp_dy0_index() + l];
      }
      n = std::max<std::ptrdiff_t>(n, lengths[idx[j]]);
    }
  }
  V dot_w(int l, const V* v) const { return lane_dot(w.data() + l * N, v, N); }
};

// Step s_{i+1} - s_i of every lane; 0 past a lane's length (its state then stays put).
template <class S, int W>
Lane<S, W> lane_steps(const S* grid, std::ptrdiff_t n_max, const std::int64_t* lengths, const std::ptrdiff_t* idx,
                      std::ptrdiff_t i) {
  Lane<S, W> ds;
  for (int j = 0; j < W; ++j) {
    const S* s = grid + idx[j] * n_max;
    ds[j] = i + 1 < lengths[idx[j]] ? s[i + 1] - s[i] : S(0);
  }
  return ds;
}

// Unit responses along the grids of W lanes, handed to visit(i, U, G, Z) at every point:
//   U_k  d y_l / d w_lk (2.62)-(2.64), G  d y_l / d g_l (2.65)-(2.66),
//   Z    d y_l / d y'0_l (2.69)-(2.70); d y_l / d y0_l = 1 - G (2.67)-(2.68).
// They do not depend on the parameters: the map from parameters to path is affine.
// step(i) gives the lanes' steps s_{i+1} - s_i.
template <class S, int W, class Step, class Visit>
void unit_responses(const Spec& spec, std::ptrdiff_t n, Step&& step, Visit&& visit) {
  using V = Lane<S, W>;
  const S az = S(spec.alpha_z), bz = S(spec.beta_z), ax = S(spec.alpha_x);
  const int N = spec.n_basis();
  Basis<S, W> basis(spec);
  LaneVec<S, W> phi(N), U(N, V::Zero()), Uz(N, V::Zero());
  V x = V::Ones(), G = V::Zero(), Gz = V::Zero(), Z = V::Zero(), Zz = V::Ones();
  for (std::ptrdiff_t i = 0;; ++i) {
    visit(i, static_cast<const LaneVec<S, W>&>(U), static_cast<const V&>(G), static_cast<const V&>(Z));
    if (i + 1 == n) break;
    const V ds = step(i);
    basis.eval(x, phi.data());
    unit_response_step(U, Uz, G, Gz, phi, ds, az, bz);
    const V Z_next = Z + ds * Zz;
    Zz += ds * az * (-bz * Z - Zz);
    Z = Z_next;
    x *= S(1) - ax * ds;
  }
}

template <class S, int W>
void rollout_group(const Spec& spec, const S* params, const S* grid, std::ptrdiff_t n_max,
                   const std::int64_t* lengths, const std::ptrdiff_t* idx, int n_valid, S* y_out, S* dy_out,
                   S* ddy_out) {
  using V = Lane<S, W>;
  const S az = S(spec.alpha_z), bz = S(spec.beta_z), ax = S(spec.alpha_x);
  const AlLanes<S, W> q(spec, params, idx, lengths);
  const int d = q.d;
  Basis<S, W> basis(spec);
  LaneVec<S, W> phi(q.N), y(q.y0), z(q.dy0);
  V x = V::Ones();
  for (std::ptrdiff_t i = 0; i < q.n; ++i) {
    basis.eval(x, phi.data());
    const V ds = lane_steps<S, W>(grid, n_max, lengths, idx, i);
    for (int l = 0; l < d; ++l) {
      const V zp = az * (bz * (q.g[l] - y[l]) - z[l]) + q.dot_w(l, phi.data());  // (2.17)
      for (int j = 0; j < n_valid; ++j) {
        if (i >= lengths[idx[j]]) continue;
        const std::ptrdiff_t o = (idx[j] * n_max + i) * d + l;
        y_out[o] = y[l][j];
        if (dy_out) dy_out[o] = z[l][j];  // (2.18)
        if (ddy_out) ddy_out[o] = zp[j];
      }
      y[l] += ds * z[l];
      z[l] += ds * zp;
    }
    x *= S(1) - ax * ds;  // (2.19)
  }
}

// Sensitivities for W samples: the path rebuilt from the unit responses, residual(i, y, e) ->
// loss per lane, and the gradient contraction sum_i e_i . dy_i/dp written to grad_of(j).
template <class S, int W, class Residual, class GradOf>
Lane<S, W> sensitivity_group(const Spec& spec, const S* params, const S* grid, std::ptrdiff_t n_max,
                             const std::int64_t* lengths, const std::ptrdiff_t* idx, int n_valid,
                             Residual&& residual, GradOf&& grad_of) {
  using V = Lane<S, W>;
  const AlLanes<S, W> q(spec, params, idx, lengths);
  const int d = q.d, N = q.N;
  LaneVec<S, W> M(std::size_t(d) * N, V::Zero()), y(d), e(d), eG(d, V::Zero()), eZ(d, V::Zero()),
      e_sum(d, V::Zero());
  V loss = V::Zero();
  unit_responses<S, W>(
      spec, q.n, [&](std::ptrdiff_t i) { return lane_steps<S, W>(grid, n_max, lengths, idx, i); },
      [&](std::ptrdiff_t i, const LaneVec<S, W>& U, const V& G, const V& Z) {
        for (int l = 0; l < d; ++l) y[l] = q.dot_w(l, U.data()) + G * q.g[l] + (S(1) - G) * q.y0[l] + Z * q.dy0[l];
        loss += residual(i, y, e);
        for (int l = 0; l < d; ++l) {
          for (int k = 0; k < N; ++k) M[l * N + k] += e[l] * U[k];
          eG[l] += G * e[l];
          eZ[l] += Z * e[l];
          e_sum[l] += e[l];
        }
      });
  for (int j = 0; j < n_valid; ++j) {
    S* grad = grad_of(j);
    for (int l = 0; l < d; ++l) {
      for (int k = 0; k < N; ++k) grad[l * N + k] = M[l * N + k][j];
      grad[spec.aldmp_g_index() + l] = eG[l][j];
      grad[spec.aldmp_y0_index() + l] = e_sum[l][j] - eG[l][j];
      grad[spec.aldmp_dy0_index() + l] = eZ[l][j];
    }
  }
  return loss;
}

void check_inputs(const Spec&, std::ptrdiff_t batch, std::ptrdiff_t n_max, const std::int64_t* lengths) {
  check_batch(batch);
  check_n_steps(n_max);
  check_lengths(lengths, batch, n_max, 1, "lengths");
}

double work_per_sample(const Spec& spec, std::ptrdiff_t n) {
  return double(n) * (12.0 * spec.n_basis() + 6.0 * spec.n_dims * spec.n_basis());
}

}  // namespace

template <class S>
void aldmp_rollout(const Spec& spec, const S* params, std::ptrdiff_t batch, const S* grid,
                   std::ptrdiff_t n_max, const std::int64_t* lengths, S* y, S* dy, S* ddy, int threads) {
  check_inputs(spec, batch, n_max, lengths);
  check_finite(params, batch, spec.aldmp_n_params(), "params");
  check_grid(grid, batch, n_max, lengths);
  run_lanes<lane_width<S>()>(batch, lengths, nullptr, threads, work_per_sample(spec, n_max) / 4,
                             [&](auto width, const std::ptrdiff_t* idx, int n_valid) {
                               rollout_group<S, decltype(width)::value>(spec, params, grid, n_max, lengths, idx,
                                                                        n_valid, y, dy, ddy);
                             });
}

template <class S>
void aldmp_rollout_vjp(const Spec& spec, const S* params, std::ptrdiff_t batch, const S* grid,
                       std::ptrdiff_t n_max, const std::int64_t* lengths, const S* grad_y,
                       S* grad_params, int threads) {
  check_inputs(spec, batch, n_max, lengths);
  check_finite(params, batch, spec.aldmp_n_params(), "params");
  check_grid(grid, batch, n_max, lengths);
  check_finite_padded(grad_y, batch, n_max, spec.n_dims, lengths, "grad_y");
  const int P = spec.aldmp_n_params(), d = spec.n_dims;
  run_lanes<lane_width<S>()>(batch, lengths, nullptr, threads, work_per_sample(spec, n_max),
                             [&](auto width, const std::ptrdiff_t* idx, int n_valid) {
    constexpr int W = decltype(width)::value;
    const GivenGradient<S, W> residual(grad_y, n_max, lengths, idx, d);
    sensitivity_group<S, W>(spec, params, grid, n_max, lengths, idx, n_valid, residual,
                            [&](int j) { return grad_params + idx[j] * P; });
  });
}

template <class S>
void aldmp_path_loss(const Spec& spec, const S* params, std::ptrdiff_t batch, const S* grid,
                     std::ptrdiff_t n_max, const std::int64_t* lengths, const S* targets, S* loss,
                     S* grad_params, int threads) {
  check_inputs(spec, batch, n_max, lengths);
  check_finite(params, batch, spec.aldmp_n_params(), "params");
  check_grid(grid, batch, n_max, lengths);
  check_finite_padded(targets, batch, n_max, spec.n_dims, lengths, "targets");
  const int P = spec.aldmp_n_params(), d = spec.n_dims;
  std::vector<S> unused_grads(grad_params ? 0 : std::size_t(batch) * P);
  S* grads = grad_params ? grad_params : unused_grads.data();
  run_lanes<lane_width<S>()>(batch, lengths, nullptr, threads, work_per_sample(spec, n_max),
                             [&](auto width, const std::ptrdiff_t* idx, int n_valid) {
    constexpr int W = decltype(width)::value;
    const SquaredError<S, W> residual(targets, n_max, lengths, idx, d);
    const Lane<S, W> lane_loss = sensitivity_group<S, W>(spec, params, grid, n_max, lengths, idx, n_valid, residual,
                                                [&](int j) { return grads + idx[j] * P; });
    for (int j = 0; j < n_valid; ++j) loss[idx[j]] = lane_loss[j];
  });
}

template <class S>
void aldmp_basis_matrix(const Spec& spec, const S* grid, std::ptrdiff_t n, S* A) {
  check_n_steps(n);
  const std::int64_t len = n;
  check_grid(grid, 1, n, &len);
  const int N = spec.n_basis();
  using V = Lane<S, 1>;
  unit_responses<S, 1>(
      spec, n, [&](std::ptrdiff_t i) { return V::Constant(grid[i + 1] - grid[i]); },
      [&](std::ptrdiff_t i, const LaneVec<S, 1>& U, const V& G, const V& Z) {
        S* row = A + i * (N + 3);
        for (int k = 0; k < N; ++k) row[k] = U[k][0];
        row[N] = G[0];
        row[N + 1] = S(1) - G[0];
        row[N + 2] = Z[0];
      });
}

template <class S>
void aldmp_path_loss_shared(const Spec& spec, const S* params, std::ptrdiff_t batch, const S* basis_matrix,
                            std::ptrdiff_t n, const S* targets, S* loss, S* grad_params, int threads) {
  check_batch(batch);
  check_finite(params, batch, spec.aldmp_n_params(), "params");
  check_finite_padded(targets, batch, n, spec.n_dims, nullptr, "targets");
  using Mat = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
  const int N = spec.n_basis(), K = N + 3, d = spec.n_dims, P = spec.aldmp_n_params();
  check_finite(basis_matrix, n, K, "basis_matrix");
  const Eigen::Map<const RowMat<S>> A(basis_matrix, n, K);
  const Mat At = A.transpose();
  const std::ptrdiff_t chunk = 64;  // samples per matrix product
  const std::ptrdiff_t n_chunks = (batch + chunk - 1) / chunk;
  parallel_for(n_chunks, effective_threads(threads, n_chunks, double(chunk) * n * K * d * 4),
               [&](std::ptrdiff_t c) {
                 const std::ptrdiff_t b0 = c * chunk, nb = std::min(chunk, batch - b0);
                 Mat Pm(K, nb * d);  // column b * d + l = [w_bl; g_bl; y0_bl; y'0_bl]
                 for (std::ptrdiff_t b = 0; b < nb; ++b) {
                   const S* p = params + (b0 + b) * P;
                   for (int l = 0; l < d; ++l) {
                     auto col = Pm.col(b * d + l);
                     for (int k = 0; k < N; ++k) col[k] = p[l * N + k];
                     col[N] = p[spec.aldmp_g_index() + l];
                     col[N + 1] = p[spec.aldmp_y0_index() + l];
                     col[N + 2] = p[spec.aldmp_dy0_index() + l];
                   }
                 }
                 Mat R = A * Pm;  // (n, nb * d): the paths
                 const S scale = S(1) / S(n);
                 for (std::ptrdiff_t b = 0; b < nb; ++b) {
                   const S* t = targets + (b0 + b) * n * d;
                   S sq = 0;
                   for (int l = 0; l < d; ++l) {
                     S* r = R.col(b * d + l).data();
                     for (std::ptrdiff_t i = 0; i < n; ++i) {
                       r[i] -= t[i * d + l];
                       sq += r[i] * r[i];
                     }
                   }
                   loss[b0 + b] = S(0.5) * scale * sq;
                 }
                 if (!grad_params) return;
                 const Mat Gm = scale * (At * R);  // (K, nb * d)
                 for (std::ptrdiff_t b = 0; b < nb; ++b) {
                   S* g = grad_params + (b0 + b) * P;
                   for (int l = 0; l < d; ++l) {
                     auto col = Gm.col(b * d + l);
                     for (int k = 0; k < N; ++k) g[l * N + k] = col[k];
                     g[spec.aldmp_g_index() + l] = col[N];
                     g[spec.aldmp_y0_index() + l] = col[N + 1];
                     g[spec.aldmp_dy0_index() + l] = col[N + 2];
                   }
                 }
               });
}

#define DMPTOOLS_INSTANTIATE(S)                                                                     \
  template void aldmp_rollout<S>(const Spec&, const S*, std::ptrdiff_t, const S*, std::ptrdiff_t,  \
                                 const std::int64_t*, S*, S*, S*, int);                            \
  template void aldmp_rollout_vjp<S>(const Spec&, const S*, std::ptrdiff_t, const S*,              \
                                     std::ptrdiff_t, const std::int64_t*, const S*, S*, int);      \
  template void aldmp_path_loss<S>(const Spec&, const S*, std::ptrdiff_t, const S*, std::ptrdiff_t, \
                                   const std::int64_t*, const S*, S*, S*, int);                    \
  template void aldmp_basis_matrix<S>(const Spec&, const S*, std::ptrdiff_t, S*);                 \
  template void aldmp_path_loss_shared<S>(const Spec&, const S*, std::ptrdiff_t, const S*,         \
                                          std::ptrdiff_t, const S*, S*, S*, int);
DMPTOOLS_INSTANTIATE(float)
DMPTOOLS_INSTANTIATE(double)
#undef DMPTOOLS_INSTANTIATE

}  // namespace dmptools
