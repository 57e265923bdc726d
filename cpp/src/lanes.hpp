// SIMD across samples: W samples of a batch are integrated together, one per lane of a
// fixed-size Eigen array, so every operation of the (scalar, per-sample) recurrences is one
// vector instruction and no reduction ever crosses lanes.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

namespace dmptools {

// Two packets per lane vector: enough independent work to hide the latency of exp().
template <class S>
constexpr int lane_width() {
  return 2 * Eigen::internal::packet_traits<S>::size;
}

template <class S, int W>
using Lane = Eigen::Array<S, W, 1>;

template <class S, int W>
using LaneVec = std::vector<Lane<S, W>, Eigen::aligned_allocator<Lane<S, W>>>;

// One lane vector per dimension: on the stack when the count D is fixed at compile time (the
// compiler then keeps them in registers), else d of them on the heap (D = 0).
template <class S, int W, int D>
class PerDim {
 public:
  explicit PerDim(int d) : dyn_(D > 0 ? 0 : d) {}
  Lane<S, W>& operator[](int l) {
    if constexpr (D > 0) return fixed_[l]; else return dyn_[l];
  }

 private:
  std::array<Lane<S, W>, (D > 0 ? D : 1)> fixed_;
  LaneVec<S, W> dyn_;
};

// sum_k a_k and sum_k a_k b_k over n lane vectors with four partial sums, ((s0 + s1) + (s2 + s3)):
// a single accumulator makes the sum a chain of n dependent additions, each waiting for the last
// (4 cycles for an FMA), which the recurrences' per-step work cannot hide.
template <class V>
inline V lane_sum(const V* a, int n) {
  V s0 = V::Zero(), s1 = V::Zero(), s2 = V::Zero(), s3 = V::Zero();
  int k = 0;
  for (; k + 4 <= n; k += 4) s0 += a[k], s1 += a[k + 1], s2 += a[k + 2], s3 += a[k + 3];
  for (; k < n; ++k) s0 += a[k];
  return (s0 + s1) + (s2 + s3);
}

template <class V>
inline V lane_dot(const V* a, const V* b, int n) {
  V s0 = V::Zero(), s1 = V::Zero(), s2 = V::Zero(), s3 = V::Zero();
  int k = 0;
  for (; k + 4 <= n; k += 4)
    s0 += a[k] * b[k], s1 += a[k + 1] * b[k + 1], s2 += a[k + 2] * b[k + 2], s3 += a[k + 3] * b[k + 3];
  for (; k < n; ++k) s0 += a[k] * b[k];
  return (s0 + s1) + (s2 + s3);
}

}  // namespace dmptools
