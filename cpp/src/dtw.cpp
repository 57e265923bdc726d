// DTW: two rows of the cost table, the local costs of a row computed first (vectorisable), then
// the scalar recurrence D(i, j) = c(i, j) + min(D(i-1, j-1), D(i-1, j), D(i, j-1)).
#include "dmptools/dtw.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "parallel.hpp"

namespace dmptools {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Workspace {
  std::vector<double> bt, cost, prev, cur;    // b transposed (d, m); costs of a row; table rows
  std::vector<std::int32_t> prev_k, cur_k;     // cells on the best path to each cell
};

// One pair. Table rows are shifted by one: index j + 1 holds column j, index 0 the column -1.
template <bool Count>
double dtw_pair(const double* a, std::int64_t n, const double* b, std::int64_t m, int d, std::int64_t band,
                DtwNorm norm, Workspace& w) {
  w.bt.resize(static_cast<std::size_t>(d) * m);
  for (std::int64_t j = 0; j < m; ++j)
    for (int k = 0; k < d; ++k) w.bt[k * m + j] = b[j * d + k];
  w.cost.assign(m, 0.0);
  w.prev.assign(m + 2, kInf);
  w.cur.assign(m + 2, kInf);
  if (Count) w.prev_k.assign(m + 2, 0), w.cur_k.assign(m + 2, 0);
  const std::int64_t half = band < 0 ? std::max(n, m) : std::max<std::int64_t>(band, n > m ? n - m : m - n);
  w.prev[0] = 0.0;  // the virtual cell (-1, -1): D(0, 0) = c(0, 0)
  std::int64_t lo = 0, hi = -1;
  for (std::int64_t i = 0; i < n; ++i) {
    lo = std::max<std::int64_t>(0, i - half);
    hi = std::min<std::int64_t>(m - 1, i + half);
    double* c = w.cost.data();
    std::fill(c + lo, c + hi + 1, 0.0);
    for (int k = 0; k < d; ++k) {
      const double ak = a[i * d + k];
      const double* bk = w.bt.data() + k * m;
      for (std::int64_t j = lo; j <= hi; ++j) {
        const double diff = ak - bk[j];
        c[j] += diff * diff;
      }
    }
    for (std::int64_t j = lo; j <= hi; ++j) c[j] = std::sqrt(c[j]);
    double* D = w.cur.data();
    const double* P = w.prev.data();
    D[lo] = kInf;  // column lo - 1 is outside the band (or the virtual column -1)
    double left = kInf;
    if (Count) {
      const std::int32_t* PK = w.prev_k.data();
      std::int32_t* K = w.cur_k.data();
      std::int32_t left_k = 0;
      for (std::int64_t j = lo; j <= hi; ++j) {  // ties go to the diagonal, then up: the shorter path
        const double diag = P[j], up = P[j + 1];
        const bool take_up = up < diag;
        double best = take_up ? up : diag;
        std::int32_t k = take_up ? PK[j + 1] : PK[j];
        const bool take_left = left < best;
        best = take_left ? left : best;
        k = take_left ? left_k : k;
        left = c[j] + best;
        left_k = k + 1;
        D[j + 1] = left;
        K[j + 1] = left_k;
      }
    } else {
      for (std::int64_t j = lo; j <= hi; ++j) {
        // min(diag, up) does not depend on the previous column: one min and one add per cell on the chain
        left = c[j] + std::min(left, std::min(P[j], P[j + 1]));
        D[j + 1] = left;
      }
    }
    D[hi + 2] = kInf;  // column hi + 1, read by the next row
    std::swap(w.prev, w.cur);
    if (Count) std::swap(w.prev_k, w.cur_k);
    w.cur[0] = kInf;  // after row 0, the column -1 is outside the table
  }
  const double total = w.prev[m];
  switch (norm) {
    case DtwNorm::lengths: return total / static_cast<double>(n + m);
    case DtwNorm::path_mean: return total / static_cast<double>(w.prev_k[m]);
    default: return total;
  }
}

}  // namespace

void dtw_distances(const double* a_points, const std::int64_t* a_offsets, const double* b_points,
                   const std::int64_t* b_offsets, std::ptrdiff_t n_pairs, int d, std::int64_t band,
                   DtwNorm norm, double* out, int threads) {
  if (d < 1) throw std::invalid_argument("points must have at least one coordinate");
  double work = 0;
  for (std::ptrdiff_t p = 0; p < n_pairs; ++p) {
    const auto n = a_offsets[p + 1] - a_offsets[p], m = b_offsets[p + 1] - b_offsets[p];
    if (n < 1 || m < 1)
      throw std::invalid_argument("pair " + std::to_string(p) + " has an empty path (" + std::to_string(n) +
                                  " and " + std::to_string(m) + " points)");
    work += static_cast<double>(n) * static_cast<double>(m);
  }
  const int t = effective_threads(threads, n_pairs, n_pairs ? 4 * work / n_pairs : 0);
  const int chunks = std::max(1, t);
  // one workspace per chunk of pairs: parallel_for gives each thread one contiguous chunk
  std::vector<Workspace> spaces(chunks);
  const std::ptrdiff_t per = (n_pairs + chunks - 1) / chunks;
  parallel_for(chunks, chunks, [&](std::ptrdiff_t c) {
    Workspace& w = spaces[c];
    const std::ptrdiff_t end = std::min<std::ptrdiff_t>(n_pairs, (c + 1) * per);
    for (std::ptrdiff_t p = c * per; p < end; ++p) {
      const double* a = a_points + a_offsets[p] * d;
      const double* b = b_points + b_offsets[p] * d;
      const auto n = a_offsets[p + 1] - a_offsets[p], m = b_offsets[p + 1] - b_offsets[p];
      out[p] = norm == DtwNorm::path_mean ? dtw_pair<true>(a, n, b, m, d, band, norm, w)
                                          : dtw_pair<false>(a, n, b, m, d, band, norm, w);
    }
  });
}

}  // namespace dmptools
