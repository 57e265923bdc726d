// The vector FMA rate of a build's lane vectors, measured: benchmarks/bench_losses.py states the
// kernels' arithmetic bound at the rate the core delivers in the same run, besides the nominal one
// (a shared or throttled core issues fewer FMAs per nanosecond than its reported clock suggests).
#pragma once

#include <cstdint>

namespace dmptools {

// Runs `iterations` rounds of fma_peak_chains() independent FMA chains, each one vector register
// of S wide (the kernels' register width at this level), and returns their sum (to keep them).
template <class S>
S fma_peak(std::int64_t iterations);

// Vector FMAs per round of fma_peak, and the lanes of S in one register at this level.
int fma_peak_chains();
template <class S>
int lanes_per_register();

}  // namespace dmptools
