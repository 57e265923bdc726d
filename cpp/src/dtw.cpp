// DTW on anti-diagonals: the cells (i, j) with i + j = s depend only on the diagonals s - 1 and
// s - 2, so each diagonal is one loop without a dependence between its cells, which the compiler
// vectorises (local costs and the recurrence D(i, j) = c(i, j) + min(D(i-1, j-1), D(i-1, j),
// D(i, j-1)) alike). Along a row, each cell waits for its left neighbour (an add and a min, ~4
// cycles a cell); along a diagonal, only the throughput of sqrt and min bounds it. Ties of the
// path count go to the diagonal, then up, as in the textbook programme.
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
  std::vector<double> at, br;         // a transposed (d, n); b reversed and transposed (d, m)
  std::vector<double> cost, d0, d1, d2;  // local costs of a diagonal; diagonals s - 2, s - 1, s
  std::vector<std::int32_t> k0, k1, k2;  // cells on the best path to each cell of those diagonals
};

// One pair. Diagonal buffers are indexed by row + 1 (index 0: the row -1). Each diagonal's cells
// lie in rows [lo, hi]; the entries at lo - 1 and hi + 1 are set to infinity, and the range only
// moves forward, so no later diagonal reads a value that is not on the table.
template <bool Count>
double dtw_pair(const double* a, std::int64_t n, const double* b, std::int64_t m, int d, std::int64_t band,
                DtwNorm norm, Workspace& w) {
  w.at.resize(static_cast<std::size_t>(d) * n);
  w.br.resize(static_cast<std::size_t>(d) * m);
  for (std::int64_t i = 0; i < n; ++i)
    for (int k = 0; k < d; ++k) w.at[k * n + i] = a[i * d + k];
  for (std::int64_t j = 0; j < m; ++j)
    for (int k = 0; k < d; ++k) w.br[k * m + (m - 1 - j)] = b[j * d + k];
  w.cost.resize(n + 2);
  for (auto* v : {&w.d0, &w.d1, &w.d2}) v->assign(n + 2, kInf);
  if (Count)
    for (auto* v : {&w.k0, &w.k1, &w.k2}) v->assign(n + 2, 0);
  const std::int64_t half = band < 0 ? std::max(n, m) : std::max<std::int64_t>(band, n > m ? n - m : m - n);
  w.d0[0] = 0.0;  // the virtual cell (-1, -1) on the diagonal -2: D(0, 0) = c(0, 0)
  double *D0 = w.d0.data(), *D1 = w.d1.data(), *D2 = w.d2.data();
  std::int32_t *K0 = w.k0.data(), *K1 = w.k1.data(), *K2 = w.k2.data();
  for (std::int64_t s = 0; s <= n + m - 2; ++s) {
    // rows of the table and of the band |i - j| = |2i - s| <= half (an empty range is possible)
    const std::int64_t lo = std::max({std::int64_t(0), s - m + 1, (s - half + 1) / 2});
    const std::int64_t hi = std::min({n - 1, s, (s + half) / 2});
    // local costs of rows lo..hi, columns s - lo..s - hi: b's reversed index is row + (m - 1 - s)
    double* c = w.cost.data();
    const std::int64_t shift = m - 1 - s;
    std::fill(c + lo, c + hi + 1, 0.0);
    for (int k = 0; k < d; ++k) {
      const double* ak = w.at.data() + k * n;
      const double* bk = w.br.data() + k * m;
      for (std::int64_t i = lo; i <= hi; ++i) {
        const double diff = ak[i] - bk[i + shift];
        c[i] += diff * diff;
      }
    }
    if (Count) {
      for (std::int64_t i = lo; i <= hi; ++i) {
        const double diag = D0[i], up = D1[i], left = D1[i + 1];  // (i-1, j-1), (i-1, j), (i, j-1)
        const bool take_up = up < diag;
        double best = take_up ? up : diag;
        std::int32_t k = take_up ? K1[i] : K0[i];
        const bool take_left = left < best;
        best = take_left ? left : best;
        k = take_left ? K1[i + 1] : k;
        D2[i + 1] = std::sqrt(c[i]) + best;
        K2[i + 1] = k + 1;
      }
    } else {
      for (std::int64_t i = lo; i <= hi; ++i)
        D2[i + 1] = std::sqrt(c[i]) + std::min(D0[i], std::min(D1[i], D1[i + 1]));
    }
    D2[lo] = kInf;  // row lo - 1 and row hi + 1 of this diagonal are off the band or the table
    D2[hi + 2] = kInf;
    std::swap(D0, D1);
    std::swap(D1, D2);  // D0: diagonal s - 1, D1: s, D2: free for s + 1
    if (Count) std::swap(K0, K1), std::swap(K1, K2);
  }
  const double total = D1[n];  // D(n - 1, m - 1), on the last diagonal
  switch (norm) {
    case DtwNorm::lengths: return total / static_cast<double>(n + m);
    case DtwNorm::path_mean: return total / static_cast<double>(K1[n]);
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
