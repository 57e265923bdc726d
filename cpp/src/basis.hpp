// Normalized Gaussian basis of the forcing term (2.4)-(2.5) and its phase derivative.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "exp.hpp"
#include "lanes.hpp"
#include "dmptools/spec.hpp"

namespace dmptools {

// Evaluates phi_k(x) = x psi_k(x) / sum_j psi_j(x), the factor of w_k in F(x) (2.4), and
// optionally d phi_k / dx, for W phases at once (one per lane; W = 1 for a single phase).
//
// The exponents are shifted by their maximum before exp(): the ratio psi_k / sum psi is
// unchanged, and it stays defined for phases beyond the span of the centers (where every psi
// underflows). Shifted exponents are clamped at -rbf_cutoff (or at exp()'s lowest argument, -708
// / -87, if that is higher), so exp() only ever sees arguments in [lower_, 0] and never
// underflows. A clamped term
// is exp(-50) ~ 2e-22 of the largest one: its value and the derivative formula's omission of
// the clamp both lie below double rounding, so the derivative is exact to rounding. Every
// operation is a packet operation (Eigen 3.4's select() is not, hence max() for the clamp).
template <class S, int W>
class Basis {
 public:
  using V = Lane<S, W>;

  explicit Basis(const Spec& spec)
      : n_(spec.n_basis()), cutoff_(S(spec.rbf_cutoff)),
        lower_(S(std::max(-spec.rbf_cutoff, double(ExpTraits<S>::lowest)))),
        floor_(exp_from_lowest(V(V::Constant(lower_)))),
        windowed_(double(n_) * std::exp(-spec.rbf_cutoff) < std::numeric_limits<S>::epsilon() / 4),
        c_(n_), nh_(n_), n2h_(n_), r_(n_), de_(n_) {
    for (int k = 0; k < n_; ++k) {
      c_[k] = S(spec.centers[k]);
      nh_[k] = -S(spec.widths[k]), n2h_[k] = S(-2) * S(spec.widths[k]);
    }
  }

  // Computes what phi(k) and dphi(k) need for the phases x: the loops that use the values one
  // basis function at a time call these instead of eval() and keep no arrays of them.
  void prepare(const V& x, bool derivative) {
    // Local pointers: stores through r_'s own pointer would make the compiler reload every
    // member after each store.
    V* __restrict r = r_.data();
    const S* __restrict c = c_.data();
    const S* __restrict nh = nh_.data();  // -h_k and -2 h_k: broadcast operands from memory, no negation
    const int n = n_;
    V m0 = V::Constant(-std::numeric_limits<S>::max()), m1 = m0;  // two chains of max()
    int k = 0;
    for (; k + 2 <= n; k += 2) {  // in pairs: choosing the chain by k % 2 made GCC branch on it
      r[k] = nh[k] * (x - c[k]).square();
      r[k + 1] = nh[k + 1] * (x - c[k + 1]).square();
      m0 = m0.max(r[k]);
      m1 = m1.max(r[k + 1]);
    }
    if (k < n) r[k] = nh[k] * (x - c[k]).square(), m0 = m0.max(r[k]);
    const V m = m0.max(m1);
    const S cutoff = cutoff_, lower = lower_;
    int lo = n, hi = 0;
    for (int k = 0; k < n; ++k) {
      const V t = r[k] - m;
      // Most basis functions are clamped in every lane (about 9 of 25 are not, per phase):
      // they get the clamp's exp without computing it, bit for bit the same value.
      if (any_above_or_nan(t, -cutoff)) {
        r[k] = t.max(lower);
        exp_from_lowest_in_place(r[k]);
        lo = std::min(lo, k), hi = k + 1;
      } else {
        r[k] = floor_;
      }
    }
    // The whole range where the window may not leave terms out (see windowed_), or where no term
    // passed the test (every lane's phase overflowed: the non-finite values then reach every sum,
    // as without a window).
    if (!windowed_ || hi <= lo) lo = 0, hi = n;
    lo_ = lo, hi_ = hi;
    // The sums leave out the clamped terms outside the window (all of them below rounding).
    inv_ = lane_sum(r + lo, hi - lo).inverse();
    xs_ = x * inv_;
    if (!derivative) return;
    V* __restrict de = de_.data();
    const S* __restrict n2h = n2h_.data();
    for (int k = lo; k < hi; ++k) de[k] = n2h[k] * (x - c[k]);  // d/dx of the exponent
    mean_de_ = lane_dot(r + lo, de + lo, hi - lo) * inv_;  // d/dx log sum psi
  }

  // The window [lo(), hi()) of the prepared phases: every basis function outside it is clamped in
  // every lane, so its psi_k is exp(-cutoff) of the largest term's, and all of them together
  // below a quarter of S's rounding of the sum (windowed_: at the default cutoff 50, n exp(-50) =
  // 5e-21 for 25 functions). The sums and the sensitivity and rollout loops leave them out. A
  // smaller cutoff, where they would count, makes the window the whole range. Which functions
  // lie in the window depends on the lane group, so a sample's result can differ with its
  // lane-mates in the last bits (the order of the sums), not more.
  int lo() const { return lo_; }
  int hi() const { return hi_; }

  // phi_k(x) of the prepared phases, and d phi_k / dx from it (after prepare(x, true)).
  V phi(int k) const { return xs_ * r_[k]; }
  V dphi(int k, const V& phi_k) const { return r_[k] * inv_ + phi_k * (de_[k] - mean_de_); }

  void eval(const V& x, V* phi_out, V* dphi_out = nullptr) {
    prepare(x, dphi_out != nullptr);
    for (int k = 0; k < n_; ++k) {
      phi_out[k] = phi(k);
      if (!dphi_out) continue;
      if (k < lo_ || k >= hi_) de_[k] = n2h_[k] * (x - c_[k]);  // prepare() left it out
      dphi_out[k] = dphi(k, phi_out[k]);
    }
  }

 private:
  int n_;
  S cutoff_;
  S lower_;  // the clamp of the shifted exponents: -cutoff, or exp()'s lowest argument if higher
  V floor_;  // exp(lower_) in every lane, from the same vector exp as the unclamped terms
  bool windowed_;  // the clamped terms together lie below rounding: the window may leave them out
  std::vector<S> c_, nh_, n2h_;  // the centers c_k, -h_k and -2 h_k
  LaneVec<S, W> r_, de_;  // psi_k / max psi (then the exps), d/dx of the exponents
  V inv_, xs_, mean_de_;
  int lo_ = 0, hi_ = 0;
};

}  // namespace dmptools
