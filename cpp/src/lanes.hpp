// SIMD across samples: W samples of a batch are integrated together, one per lane of a
// fixed-size Eigen array, so every operation of the (scalar, per-sample) recurrences is one
// vector instruction and no reduction ever crosses lanes.
#pragma once

#include <Eigen/Core>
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

}  // namespace dmptools
