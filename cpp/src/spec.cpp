#include "dmptools/spec.hpp"

#include <cmath>
#include <utility>

#include "fail.hpp"

namespace dmptools {

Spec::Spec(int n_dims_, std::vector<double> centers_, std::vector<double> widths_, double alpha_z_,
           double beta_z_, double alpha_x_, bool scale_forcing_, double rbf_cutoff_)
    : n_dims(n_dims_),
      centers(std::move(centers_)),
      widths(std::move(widths_)),
      alpha_z(alpha_z_),
      beta_z(beta_z_),
      alpha_x(alpha_x_),
      scale_forcing(scale_forcing_),
      rbf_cutoff(rbf_cutoff_) {
  if (n_dims < 1) fail("n_dims must be >= 1, got ", n_dims);
  if (centers.empty()) fail("at least one basis function is needed, got 0 centers");
  if (centers.size() != widths.size())
    fail("centers and widths must have the same length, got ", centers.size(), " and ", widths.size());
  for (std::size_t k = 0; k < centers.size(); ++k) {
    if (!std::isfinite(centers[k])) fail("centers[", k, "] = ", centers[k], " is not finite");
    if (!(widths[k] > 0) || !std::isfinite(widths[k]))
      fail("widths[", k, "] = ", widths[k], " must be positive and finite");
  }
  for (double v : {alpha_z, beta_z, alpha_x})
    if (!(v > 0) || !std::isfinite(v))
      fail("alpha_z, beta_z and alpha_x must be positive and finite, got ", alpha_z, ", ", beta_z, ", ",
           alpha_x);
  if (!(rbf_cutoff > 0)) fail("rbf_cutoff must be positive, got ", rbf_cutoff);
}

}  // namespace dmptools
