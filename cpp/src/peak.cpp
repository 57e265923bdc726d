#include "dmptools/peak.hpp"

#include "lanes.hpp"

namespace dmptools {

namespace {
// Six lane vectors of two registers: 12 independent chains, enough to fill two FMA pipes of 4
// cycles' latency, and with the two constants 14 of the 16 registers of AVX2 (no spills).
constexpr int kVectors = 6;
}  // namespace

template <class S>
S fma_peak(std::int64_t iterations) {
  constexpr int W = lane_width<S>();
  using V = Lane<S, W>;
  const V a = V::Constant(S(0.999999)), b = V::Constant(S(1e-7));
  V acc[kVectors];
  for (int j = 0; j < kVectors; ++j) acc[j] = V::Constant(S(j + 1));
  for (std::int64_t i = 0; i < iterations; ++i)
    for (int j = 0; j < kVectors; ++j) acc[j] = acc[j] * a + b;  // one FMA per register
  S sum = 0;
  for (int j = 0; j < kVectors; ++j) sum += acc[j].sum();
  return sum;
}

int fma_peak_chains() { return kVectors * lane_width<double>() / lanes_per_register<double>(); }

template <class S>
int lanes_per_register() {
  return Eigen::internal::packet_traits<S>::size;
}

template float fma_peak<float>(std::int64_t);
template double fma_peak<double>(std::int64_t);
template int lanes_per_register<float>();
template int lanes_per_register<double>();

}  // namespace dmptools
