// SIMD across samples: W samples of a batch are integrated together, one per lane of a
// fixed-size Eigen array, so every operation of the (scalar, per-sample) recurrences is one
// vector instruction and no reduction ever crosses lanes.
#pragma once

#include <Eigen/Core>
#include <array>
#include <new>
#include <type_traits>
#include <vector>

// -DDMPTOOLS_NO_MMAP keeps the kernels' scratch on the malloc heap (the comparison of
// docs/performance.md).
#if (defined(__unix__) || defined(__APPLE__)) && !defined(DMPTOOLS_NO_MMAP)
#include <sys/mman.h>
#define DMPTOOLS_MMAP 1
#endif

#if defined(__SSE2__)
#include <immintrin.h>
#endif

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

// Memory for the kernels' scratch, mapped from the system directly where it can be (POSIX):
// page-aligned, so aligned for any packet, and outside the malloc heap, so that keeping it does
// not change where the caller's own allocations land. (On the heap, kept buffers made the numpy
// output of a later rollout the heap's top chunk, trimmed and faulted in again at every call
// under a non-adaptive malloc: 1.6x slower float64 rollouts at v4, docs/performance.md.)
template <class T>
struct PageAllocator {
  using value_type = T;
  PageAllocator() = default;
  template <class U>
  PageAllocator(const PageAllocator<U>&) {}
  T* allocate(std::size_t n) {
#if defined(DMPTOOLS_MMAP)
    void* p = mmap(nullptr, n * sizeof(T), PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    return static_cast<T*>(p);
#else
    return Eigen::aligned_allocator<T>().allocate(n);
#endif
  }
  void deallocate(T* p, std::size_t n) {
#if defined(DMPTOOLS_MMAP)
    munmap(p, n * sizeof(T));
#else
    Eigen::aligned_allocator<T>().deallocate(p, n);
#endif
  }
  template <class U>
  bool operator==(const PageAllocator<U>&) const { return true; }
  template <class U>
  bool operator!=(const PageAllocator<U>&) const { return false; }
};

template <class S, int W>
using ScratchVec = std::vector<Lane<S, W>, PageAllocator<Lane<S, W>>>;

// Scratch lane vectors of the calling thread, one per Slot, reused by every lane group the thread
// integrates, and from call to call on a thread that outlives its calls (a one-thread call runs
// on the caller's; a multi-threaded call's workers are new threads). Grown, never shrunk: a
// thread holds what its largest call needed. The contents are stale, so a kernel writes every
// element it reads, and no two users of one Slot are alive at once (one LaneRows per residual).
// Allocated per lane group instead (about 0.9 MB per group of the DMP loss at T = 300), they
// were given back to the system whenever malloc trimmed its heap, and every group then paid a
// page fault per page: the float64 loss 2.6x slower at v4 under a non-adaptive malloc
// (MALLOC_MMAP_THRESHOLD_ set), docs/performance.md.
enum class Scratch { Errors, Forcing, Basis, Targets };

template <class S, int W, Scratch Slot>
ScratchVec<S, W>& scratch(std::size_t n) {
  thread_local ScratchVec<S, W> buffer;
  if (buffer.size() < n) buffer.resize(n);
  return buffer;
}

// One lane vector per dimension: on the stack when the count D is fixed at compile time (the
// compiler then keeps them in registers), else d of them on the heap (D = 0).
template <class S, int W, int D>
class PerDim {
 public:
  explicit PerDim(int d) : dyn_(D > 0 ? 0 : d) {}
  PerDim(int d, const Lane<S, W>& value) : PerDim(d) {
    for (int l = 0; l < d; ++l) (*this)[l] = value;
  }
  Lane<S, W>& operator[](int l) {
    if constexpr (D > 0) return fixed_[l]; else return dyn_[l];
  }
  const Lane<S, W>& operator[](int l) const {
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

// Whether some lane of v is above c or NaN: one compare and a mask test per register. The
// alternative, a cross-lane maximum, costs log2(lanes per register) dependent shuffles and maxima
// (four for 16 floats) and leaves NaN to the order of the reduction.
template <class S, int W>
inline bool any_above_or_nan(const Lane<S, W>& v, S c) {
  static_assert(std::is_same_v<S, float> || std::is_same_v<S, double>);
  [[maybe_unused]] constexpr bool f32 = std::is_same_v<S, float>;
  [[maybe_unused]] const S* p = v.data();
#if defined(__AVX512F__)
  if constexpr (W * sizeof(S) % 64 == 0) {
    unsigned m = 0;
    for (int r = 0; r < int(W * sizeof(S) / 64); ++r) {
      if constexpr (f32)
        m |= _mm512_cmp_ps_mask(_mm512_loadu_ps(p + 16 * r), _mm512_set1_ps(c), _CMP_NLE_UQ);
      else
        m |= _mm512_cmp_pd_mask(_mm512_loadu_pd(p + 8 * r), _mm512_set1_pd(c), _CMP_NLE_UQ);
    }
    return m != 0;
  }
#endif
#if defined(__AVX__)
  if constexpr (W * sizeof(S) % 32 == 0) {
    int m = 0;
    for (int r = 0; r < int(W * sizeof(S) / 32); ++r) {
      if constexpr (f32)
        m |= _mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(p + 8 * r), _mm256_set1_ps(c), _CMP_NLE_UQ));
      else
        m |= _mm256_movemask_pd(_mm256_cmp_pd(_mm256_loadu_pd(p + 4 * r), _mm256_set1_pd(c), _CMP_NLE_UQ));
    }
    return m != 0;
  }
#endif
#if defined(__SSE2__)
  if constexpr (W * sizeof(S) % 16 == 0) {
    int m = 0;
    for (int r = 0; r < int(W * sizeof(S) / 16); ++r) {
      if constexpr (f32)
        m |= _mm_movemask_ps(_mm_cmpnle_ps(_mm_loadu_ps(p + 4 * r), _mm_set1_ps(c)));
      else
        m |= _mm_movemask_pd(_mm_cmpnle_pd(_mm_loadu_pd(p + 2 * r), _mm_set1_pd(c)));
    }
    return m != 0;
  }
#endif
  return !(v <= c).all();
}

}  // namespace dmptools
