// Dynamic time warping with a Euclidean local cost between point sequences (2.5.3).
#pragma once

#include <cstddef>
#include <cstdint>

namespace dmptools {

// How the accumulated cost D of the optimal warping path is normalised.
enum class DtwNorm : int {
  none = 0,         // D itself
  lengths = 1,      // D / (n + m): the dissertation authors' evaluation code
  path_mean = 2,    // D / K, K the number of cells on the optimal path: mean distance along it
};

// Many pairs at once. Pair p compares a_points[a_offsets[p] : a_offsets[p + 1]] with
// b_points[b_offsets[p] : b_offsets[p + 1]], rows of d coordinates (row-major). band < 0: no band;
// else the Sakoe-Chiba band |i - j| <= max(band, |n - m|). Writes out[p]; threads over pairs.
void dtw_distances(const double* a_points, const std::int64_t* a_offsets, const double* b_points,
                   const std::int64_t* b_offsets, std::ptrdiff_t n_pairs, int d, std::int64_t band,
                   DtwNorm norm, double* out, int threads);

}  // namespace dmptools
