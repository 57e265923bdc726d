// The unit responses shared by every sensitivity and fit: one explicit Euler step, written once.
#pragma once

#include <cstddef>

namespace dmptools {

// Advances, by one explicit Euler step of size `step`, the responses of (y, z) to a unit weight
// w_k per basis function (U_k, Uz_k) and to a unit goal (G, Gz), from the basis values phi_k of
// the same step:
//   U_k' = Uz_k,  Uz_k' = alpha_z (-beta_z U_k - Uz_k) + phi_k     (2.43)-(2.44), (2.62)-(2.64)
//   G'   = Gz,    Gz'   = alpha_z (beta_z (1 - G) - Gz)            (2.46)-(2.47), (2.65)-(2.66)
// The trajectory fit (fit.cpp), the AL-DMP basis matrix (aldmp.cpp) and the DMP goal sensitivity
// (dmp.cpp, whose weights take the adjoint instead) call this, so their gradients are the exact
// derivatives of the state's own Euler map; torch_impl.unit_response_step is its twin. T is a
// lane vector or a scalar lane.
// One basis function's pair (U_k, Uz_k).
template <class T, class S>
inline void unit_response_k(T& U, T& Uz, const T& phi, const T& step, S az, S bz) {
  const T u_next = U + step * Uz;  // computed, not copied: a copy of a lane vector through the
  Uz += step * (az * (-bz * U - Uz) + phi);  // stack can cost a failed store forward per step
  U = u_next;
}

// The goal's pair (G, Gz).
template <class T, class S>
inline void unit_response_goal(T& G, T& Gz, const T& step, S az, S bz) {
  const T G_next = G + step * Gz;
  Gz += step * az * (bz * (S(1) - G) - Gz);
  G = G_next;
}

template <class T, class Vec, class S>
inline void unit_response_step(Vec& U, Vec& Uz, T& G, T& Gz, const Vec& phi, const T& step, S az, S bz) {
  for (std::size_t k = 0; k < U.size(); ++k) unit_response_k(U[k], Uz[k], phi[k], step, az, bz);
  unit_response_goal(G, Gz, step, az, bz);
}

}  // namespace dmptools
