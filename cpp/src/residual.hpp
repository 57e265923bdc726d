// What the sensitivity passes contract with: dL/dy at every step for W lanes at once.
#pragma once

#include <cstdint>

#include "lanes.hpp"

namespace dmptools {

// Squared error against padded targets (batch, t_max, d) with lengths: per lane
// e = (y - target) / T_b and a loss contribution 1 / (2 T_b) |y - target|^2 while i < T_b,
// nothing past a lane's length (the loss (2.36) and (2.60)).
template <class S, int W>
struct SquaredError {
  using V = Lane<S, W>;
  const S* targets;
  std::ptrdiff_t t_max;
  const std::int64_t* lengths;
  const std::ptrdiff_t* idx;
  int d;
  V scale;

  SquaredError(const S* targets_, std::ptrdiff_t t_max_, const std::int64_t* lengths_, const std::ptrdiff_t* idx_, int d_)
      : targets(targets_), t_max(t_max_), lengths(lengths_), idx(idx_), d(d_) {
    for (int j = 0; j < W; ++j) scale[j] = S(1) / S(lengths[idx[j]]);
  }

  template <class Ys, class Es>  // LaneVec or PerDim
  V operator()(std::ptrdiff_t i, const Ys& y, Es& e) const {
    V sq = V::Zero();
    for (int l = 0; l < d; ++l) {
      V t;
      for (int j = 0; j < W; ++j) t[j] = i < lengths[idx[j]] ? targets[(idx[j] * t_max + i) * d + l] : y[l][j];
      const V r = y[l] - t;  // 0 past a lane's length: no contribution
      e[l] = scale * r;
      sq += r * r;
    }
    return S(0.5) * scale * sq;
  }
};

// A given dL/dy, padded (batch, t_max, d); zero past a lane's length when lengths are given
// (a vector-Jacobian product).
template <class S, int W>
struct GivenGradient {
  const S* grad_y;
  std::ptrdiff_t t_max;
  const std::int64_t* lengths;  // may be null: every lane has t_max steps
  const std::ptrdiff_t* idx;
  int d;

  template <class Ys, class Es>
  Lane<S, W> operator()(std::ptrdiff_t i, const Ys&, Es& e) const {
    for (int l = 0; l < d; ++l)
      for (int j = 0; j < W; ++j)
        e[l][j] = (!lengths || i < lengths[idx[j]]) ? grad_y[(idx[j] * t_max + i) * d + l] : S(0);
    return Lane<S, W>::Zero();
  }
};

}  // namespace dmptools
