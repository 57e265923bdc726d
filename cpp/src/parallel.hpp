// Batches over threads: samples grouped into SIMD lane groups (longest first), and a parallel-for
// whose threads take the next item from a shared counter, so a ragged batch sorted longest first
// spreads its long samples over every thread instead of handing them all to the first one.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <numeric>
#include <thread>
#include <type_traits>
#include <vector>

namespace dmptools {

// Number of threads worth using for `n` independent items of roughly `work` flops each.
inline int effective_threads(int requested, std::ptrdiff_t n, double work_per_item) {
  if (requested <= 0) requested = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  // Starting a thread costs tens of microseconds: do not split tiny batches.
  const double min_work_per_thread = 2e5;
  const auto useful = static_cast<std::ptrdiff_t>(n * work_per_item / min_work_per_thread);
  return static_cast<int>(std::max<std::ptrdiff_t>(1, std::min<std::ptrdiff_t>({requested, n, useful})));
}

// Calls fn(i) for i in [0, n) on `threads` threads, each taking the next i in order (dynamic
// scheduling). After an exception no new item starts; the exception of the smallest failing i is
// rethrown, which is the first failing item whatever the timing: items are handed out in order,
// so it was handed out (and ran) before any later one could fail.
template <class F>
void parallel_for(std::ptrdiff_t n, int threads, F&& fn) {
  if (threads <= 1 || n <= 1) {
    for (std::ptrdiff_t i = 0; i < n; ++i) fn(i);
    return;
  }
  threads = static_cast<int>(std::min<std::ptrdiff_t>(threads, n));
  std::atomic<std::ptrdiff_t> next{0};
  std::vector<std::exception_ptr> errors(threads);
  std::vector<std::ptrdiff_t> failed_at(threads, n);
  auto work = [&](int t) {
    std::ptrdiff_t i = 0;
    try {
      while ((i = next.fetch_add(1, std::memory_order_relaxed)) < n) fn(i);
    } catch (...) {
      errors[t] = std::current_exception();
      failed_at[t] = i;
      next.store(n, std::memory_order_relaxed);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);  // the calling thread works too
  for (auto& th : pool) th.join();
  const auto first = std::min_element(failed_at.begin(), failed_at.end()) - failed_at.begin();
  if (errors[first]) std::rethrow_exception(errors[first]);
}

// Samples grouped W at a time, longest first and, among equal lengths, in the order of `key` (the
// DMP kernels give tau), so that lanes of a group have similar lengths and, with tau, similar
// phases: the group's basis window, the union of its lanes' (basis.hpp), then stays narrow
// (10.0 instead of 12.6 of 25 basis functions for 32 lanes of the benchmark's taus). Lanes past
// the end of the batch repeat the group's last sample; their results are dropped.
struct LaneGroups {
  std::vector<std::ptrdiff_t> order;  // sample index per slot, size n_groups * W
  std::vector<int> valid;             // real lanes per group
  std::ptrdiff_t n_groups = 0;

  LaneGroups(std::ptrdiff_t batch, int W, const std::int64_t* lengths = nullptr, const double* key = nullptr) {
    std::vector<std::ptrdiff_t> idx(batch);
    std::iota(idx.begin(), idx.end(), 0);
    if (lengths || key)
      std::stable_sort(idx.begin(), idx.end(), [&](std::ptrdiff_t a, std::ptrdiff_t b) {
        if (lengths && lengths[a] != lengths[b]) return lengths[a] > lengths[b];
        return key && key[a] < key[b];
      });
    n_groups = (batch + W - 1) / W;
    order.resize(n_groups * W);
    valid.resize(n_groups);
    for (std::ptrdiff_t g = 0; g < n_groups; ++g) {
      valid[g] = static_cast<int>(std::min<std::ptrdiff_t>(W, batch - g * W));
      for (int j = 0; j < W; ++j) order[g * W + j] = idx[g * W + std::min(j, valid[g] - 1)];
    }
  }
  const std::ptrdiff_t* group(std::ptrdiff_t g, int W) const { return order.data() + g * W; }
};

// Runs kernel(width, idx, n_valid) over the batch: full groups of W lanes, and a short tail either
// as one padded group or, when it would fill at most half of one, one sample at a time
// (width 1), so that small batches do not pay for W lanes. `width` is a std::integral_constant.
// lengths and key (either may be null) order the samples into groups, see LaneGroups.
template <int W, class Kernel>
void run_lanes(std::ptrdiff_t batch, const std::int64_t* lengths, const double* key, int threads,
               double work_per_sample, Kernel&& kernel) {
  const LaneGroups groups(batch, W, lengths, key);
  const std::ptrdiff_t full = batch / W, rest = batch % W;
  const bool pad_tail = rest * 2 > W;
  const std::ptrdiff_t n_tasks = full + (pad_tail ? 1 : rest);
  const double work_per_task = work_per_sample * double(batch) / double(n_tasks);
  parallel_for(n_tasks, effective_threads(threads, n_tasks, work_per_task), [&](std::ptrdiff_t t) {
    if (t < full || pad_tail)
      kernel(std::integral_constant<int, W>{}, groups.group(t, W), groups.valid[t]);
    else
      kernel(std::integral_constant<int, 1>{}, groups.order.data() + full * W + (t - full), 1);
  });
}

}  // namespace dmptools
