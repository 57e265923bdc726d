#include "dmptools/validate.hpp"

#include <cmath>
#include <cstring>
#include <type_traits>

#include "fail.hpp"

namespace dmptools {

namespace {

// Whether all n values are finite, by an integer test of their exponent bits that the compiler
// vectorises (a loop that stops at the first failure does not): checked value by value, the
// targets' check took about 14 % of a float32 loss call at v4 (perf, docs/performance.md). The
// callers look for the offending value only when it fails.
template <class S>
bool all_finite(const S* data, std::ptrdiff_t n) {
  using B = std::conditional_t<sizeof(S) == 4, std::uint32_t, std::uint64_t>;
  static_assert(sizeof(B) == sizeof(S));
  constexpr B exponent = sizeof(S) == 4 ? B(0x7f800000u) : B(0x7ff0000000000000ull);
  B bad = 0;
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    B bits;
    std::memcpy(&bits, data + i, sizeof bits);
    bad |= B((bits & exponent) == exponent);
  }
  return bad == 0;
}

}  // namespace

void check_batch(std::ptrdiff_t batch) {
  if (batch <= 0) fail("empty batch: expected at least one sample, got ", batch);
}

void check_dt(double dt) {
  if (!(dt > 0) || !std::isfinite(dt)) fail("dt must be positive and finite, got ", dt);
}

void check_n_steps(std::ptrdiff_t n_steps) {
  if (n_steps < 1) fail("n_steps must be >= 1, got ", n_steps);
}

void check_lengths(const std::int64_t* lengths, std::ptrdiff_t batch, std::ptrdiff_t t_max,
                   std::ptrdiff_t min_length, const std::string& name) {
  for (std::ptrdiff_t b = 0; b < batch; ++b)
    if (lengths[b] < min_length || lengths[b] > t_max)
      fail(name, "[", b, "] = ", lengths[b], " is outside [", min_length, ", ", t_max,
           "] (the padded length)");
}

template <class S>
void check_finite(const S* data, std::ptrdiff_t rows, std::ptrdiff_t cols, const std::string& name) {
  if (all_finite(data, rows * cols)) return;
  for (std::ptrdiff_t i = 0; i < rows * cols; ++i)
    if (!std::isfinite(data[i]))
      fail(name, "[", i / cols, ", ", i % cols, "] = ", data[i], ": values must be finite");
}

template <class S>
void check_finite_padded(const S* data, std::ptrdiff_t batch, std::ptrdiff_t t_max, std::ptrdiff_t d,
                         const std::int64_t* lengths, const std::string& name) {
  for (std::ptrdiff_t b = 0; b < batch; ++b) {
    const S* row = data + b * t_max * d;
    const std::ptrdiff_t n = (lengths ? lengths[b] : t_max) * d;
    if (all_finite(row, n)) continue;
    for (std::ptrdiff_t i = 0; i < n; ++i)
      if (!std::isfinite(row[i]))
        fail(name, "[", b, ", ", i / d, ", ", i % d, "] = ", row[i], ": values must be finite");
  }
}

template <class S>
void check_dmp_params(const Spec& spec, const S* params, std::ptrdiff_t batch) {
  const int P = spec.dmp_n_params();
  check_finite(params, batch, P, "params");
  for (std::ptrdiff_t b = 0; b < batch; ++b) {
    const S tau = params[b * P + spec.dmp_tau_index()];
    if (!(tau > 0))
      fail("tau must be positive, got params[", b, ", ", spec.dmp_tau_index(), "] = ", tau);
  }
}

template <class S>
void check_grid(const S* grid, std::ptrdiff_t batch, std::ptrdiff_t n_max, const std::int64_t* lengths) {
  for (std::ptrdiff_t b = 0; b < batch; ++b) {
    const S* s = grid + b * n_max;
    if (s[0] != S(0)) fail("grid[", b, ", 0] = ", s[0], ": a normalized arc-length grid starts at 0");
    for (std::ptrdiff_t i = 0; i < lengths[b]; ++i) {
      if (!std::isfinite(s[i])) fail("grid[", b, ", ", i, "] = ", s[i], ": values must be finite");
      if (i > 0 && s[i] < s[i - 1])
        fail("grid[", b, "] decreases at index ", i, " (", s[i - 1], " -> ", s[i],
             "): the grid must be non-decreasing");
    }
  }
}

#define DMPTOOLS_INSTANTIATE(S)                                                                      \
  template void check_finite<S>(const S*, std::ptrdiff_t, std::ptrdiff_t, const std::string&);     \
  template void check_finite_padded<S>(const S*, std::ptrdiff_t, std::ptrdiff_t, std::ptrdiff_t,    \
                                       const std::int64_t*, const std::string&);                    \
  template void check_dmp_params<S>(const Spec&, const S*, std::ptrdiff_t);                         \
  template void check_grid<S>(const S*, std::ptrdiff_t, std::ptrdiff_t, const std::int64_t*);
DMPTOOLS_INSTANTIATE(float)
DMPTOOLS_INSTANTIATE(double)
#undef DMPTOOLS_INSTANTIATE

}  // namespace dmptools
