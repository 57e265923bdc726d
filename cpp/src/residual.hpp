// What the sensitivity passes contract with: dL/dy at every step for W lanes at once.
#pragma once

#include <algorithm>
#include <cstdint>

#include "lanes.hpp"

namespace dmptools {

// The rows of a padded (batch, t_max, d) array that a lane group reads, one lane per sample.
// The values at the steps below every lane's length are copied into lane vectors once, by
// transposing blocks in registers (`staged`); the later steps, where some lanes are past their
// length, are read lane by lane (`tail`). Read lane by lane at every step, as before 1a7333f, the
// fused loss took 13-19 % longer in float32 at v3 and v4 (docs/performance.md).
template <class S, int W>
struct LaneRows {
  using V = Lane<S, W>;
  const S* a;
  std::ptrdiff_t t_max;
  const std::int64_t* lengths;  // may be null: every lane has t_max steps
  const std::ptrdiff_t* idx;
  int d;
  std::ptrdiff_t common;  // the steps i < common are below every lane's length
  ScratchVec<S, W>& staged;  // (common, d): a at those steps (the thread's scratch)

  LaneRows(const S* a_, std::ptrdiff_t t_max_, const std::int64_t* lengths_, const std::ptrdiff_t* idx_, int d_)
      : a(a_), t_max(t_max_), lengths(lengths_), idx(idx_), d(d_), common(common_steps(t_max_, lengths_, idx_)),
        staged(scratch<S, W, Scratch::Targets>(std::size_t(common) * d_)) {
    // Blocks of P lanes x P values (P: the packet size): P rows' contiguous values loaded, then
    // transposed into P lane vectors.
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wignored-attributes"  // a vector type as a template argument
#endif
    using Packet = typename Eigen::internal::packet_traits<S>::type;
    constexpr int P = Eigen::internal::packet_traits<S>::size;
    const std::ptrdiff_t n = common * d;
    std::ptrdiff_t m0 = 0;
    if constexpr (P > 1 && W % P == 0) {
      for (; m0 + P <= n; m0 += P)
        for (int j0 = 0; j0 < W; j0 += P) {
          Eigen::internal::PacketBlock<Packet, P> block;
          for (int q = 0; q < P; ++q) block.packet[q] = Eigen::internal::ploadu<Packet>(a + idx[j0 + q] * t_max * d + m0);
          Eigen::internal::ptranspose(block);
          for (int k = 0; k < P; ++k) Eigen::internal::pstoreu(staged[m0 + k].data() + j0, block.packet[k]);
        }
    }
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
    for (std::ptrdiff_t m = m0; m < n; ++m)
      for (int j = 0; j < W; ++j) staged[m][j] = a[idx[j] * t_max * d + m];
  }

  // the steps below every lane's length
  static std::ptrdiff_t common_steps(std::ptrdiff_t t_max, const std::int64_t* lengths, const std::ptrdiff_t* idx) {
    if (lengths)
      for (int j = 0; j < W; ++j) t_max = std::min<std::ptrdiff_t>(t_max, lengths[idx[j]]);
    return t_max;
  }

  // a[:, i, l] of the lanes at a step below every lane's length
  const V& at(std::ptrdiff_t i, int l) const { return staged[i * d + l]; }

  // a[:, i, l] of the lanes at a later step, and fallback's lanes past their length. Out of line:
  // it runs only at the steps past the group's shortest lane.
  __attribute__((noinline)) V tail(std::ptrdiff_t i, int l, const V& fallback) const {
    V v;
    for (int j = 0; j < W; ++j) v[j] = !lengths || i < lengths[idx[j]] ? a[(idx[j] * t_max + i) * d + l] : fallback[j];
    return v;
  }
};

// Squared error against padded targets (batch, t_max, d) with lengths: per lane
// e = (y - target) / T_b and a loss contribution 1 / (2 T_b) |y - target|^2 while i < T_b,
// nothing past a lane's length (the loss (2.36) and (2.60)).
template <class S, int W>
struct SquaredError {
  using V = Lane<S, W>;
  LaneRows<S, W> targets;
  V scale;

  SquaredError(const S* targets_, std::ptrdiff_t t_max, const std::int64_t* lengths, const std::ptrdiff_t* idx, int d)
      : targets(targets_, t_max, lengths, idx, d) {
    for (int j = 0; j < W; ++j) scale[j] = S(1) / S(lengths[idx[j]]);
  }

  template <class Ys, class Es>  // LaneVec or PerDim
  V operator()(std::ptrdiff_t i, const Ys& y, Es& e) const {
    V sq = V::Zero();
    for (int l = 0; l < targets.d; ++l) {
      // past a lane's length the target is y itself: no contribution
      const V r = y[l] - (__builtin_expect(i < targets.common, 1) ? targets.at(i, l) : targets.tail(i, l, y[l]));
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
  LaneRows<S, W> grad_y;

  GivenGradient(const S* grad_y_, std::ptrdiff_t t_max, const std::int64_t* lengths, const std::ptrdiff_t* idx, int d)
      : grad_y(grad_y_, t_max, lengths, idx, d) {}

  template <class Ys, class Es>
  Lane<S, W> operator()(std::ptrdiff_t i, const Ys&, Es& e) const {
    for (int l = 0; l < grad_y.d; ++l)
      e[l] = __builtin_expect(i < grad_y.common, 1) ? grad_y.at(i, l) : grad_y.tail(i, l, Lane<S, W>::Zero());
    return Lane<S, W>::Zero();
  }
};

}  // namespace dmptools
