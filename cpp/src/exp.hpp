// exp(x) for x <= 0, lane by lane and without a division (Eigen's double exp divides): the
// Gaussians of the basis only ever take exp of a shifted, clamped exponent in
// [max(-cutoff, -708 / -87), 0].
//
// exp(x) = 2^n exp(f), n = round(x / ln 2), f = x - n ln 2 in [-ln2 / 2, ln2 / 2] (Cody-Waite
// split of ln 2), exp(f) by its Taylor polynomial of degree 13 (double; truncation below 1e-17)
// or 7 (float; below 6e-9), and 2^n built in the exponent bits. n is rounded by the 1.5 * 2^52
// (2^23) shift, so no rounding instruction is needed and the loop vectorises on every x86-64
// level (SSE2 included). Arguments must be at least the smallest normal result's (-708 / -87):
// the basis clamps its exponents at -rbf_cutoff or there, whichever is higher (terms below exp(-87)
// of its largest one lie far under its rounding).
#pragma once

#include <cstdint>
#include <cstring>

#include "lanes.hpp"

namespace dmptools {

template <class S>
struct ExpTraits;

template <>
struct ExpTraits<double> {
  using Bits = std::int64_t;
  static constexpr double lowest = -708.0, shift = 6755399441055744.0;  // 1.5 * 2^52
  static constexpr int mantissa = 52, bias = 1023, degree = 13;
};

template <>
struct ExpTraits<float> {
  using Bits = std::int32_t;
  static constexpr float lowest = -87.0f, shift = 12582912.0f;  // 1.5 * 2^23
  static constexpr int mantissa = 23, bias = 127, degree = 7;
};

// 1 / k!, k = 0..13, evaluated by the compiler.
struct InverseFactorials {
  double c[14];
  constexpr InverseFactorials() : c() {
    c[0] = 1.0;
    for (int k = 1; k < 14; ++k) c[k] = c[k - 1] / k;
  }
};
inline constexpr InverseFactorials kInverseFactorials{};

// The arithmetic, in place, for a scalar S (VB: its bit pattern) or a GCC / Clang vector of
// them; x must already be clamped at ExpTraits::lowest. (In place: a vector type passed or
// returned by value makes GCC warn of the ABI on the levels without that vector width.)
template <class S, class VS, class VB>
inline void exp_clamped(VS& x) {
  using T = ExpTraits<S>;
  const VS t = x * S(1.4426950408889634074) + S(T::shift);  // n in the low mantissa bits
  const VS n = t - S(T::shift);
  const VS f = (x - n * S(0.693145751953125)) - n * S(1.42860682030941723212e-6);
  VS p = f * S(kInverseFactorials.c[T::degree]) + S(kInverseFactorials.c[T::degree - 1]);
  for (int k = T::degree - 2; k >= 0; --k) p = p * f + S(kInverseFactorials.c[k]);  // Horner, 1 / k!
  const auto shift_bits = __builtin_bit_cast(typename T::Bits, S(T::shift));
  const VB scale_bits = (__builtin_bit_cast(VB, t) - (shift_bits - T::bias)) << T::mantissa;
  x = p * __builtin_bit_cast(VS, scale_bits);
}

// W lanes at once in vector types (lowered to the target's registers: four SSE2 or two AVX2
// operations for 8 doubles), since the bit manipulation of 2^n does not auto-vectorise through
// Eigen arrays. x must be at least ExpTraits<S>::lowest (the basis clamps its exponents higher
// and so saves the clamp here). In place, one register of the target at a time: the value's own
// memory is each vector's source and destination (a vector of all W lanes, returned by value, went
// through two more stack slots per register at v4).
template <class S, int W>
inline void exp_from_lowest_in_place(Lane<S, W>& x) {
  constexpr int P = Eigen::internal::packet_traits<S>::size;
  static_assert(W == 1 || W % P == 0, "lane groups are one sample or whole registers (lane_width)");
  if constexpr (W == 1) {
    exp_clamped<S, S, typename ExpTraits<S>::Bits>(x[0]);
  } else {
    typedef S VS __attribute__((vector_size(sizeof(S) * P)));
    typedef typename ExpTraits<S>::Bits VB __attribute__((vector_size(sizeof(S) * P)));
    for (int r = 0; r < W / P; ++r) {
      VS v;
      std::memcpy(&v, x.data() + r * P, sizeof v);
      exp_clamped<S, VS, VB>(v);
      std::memcpy(x.data() + r * P, &v, sizeof v);
    }
  }
}

// The same, into a copy (for values computed once, as the basis's clamp).
template <class S, int W>
inline Lane<S, W> exp_from_lowest(const Lane<S, W>& x) {
  Lane<S, W> out = x;
  exp_from_lowest_in_place(out);
  return out;
}

}  // namespace dmptools
