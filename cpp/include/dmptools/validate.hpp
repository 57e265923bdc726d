// Input checks shared by all entry points. Each throws std::invalid_argument with a message
// that names the offending array, index and value.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "dmptools/spec.hpp"

namespace dmptools {

void check_batch(std::ptrdiff_t batch);
void check_dt(double dt);
void check_n_steps(std::ptrdiff_t n_steps);
void check_lengths(const std::int64_t* lengths, std::ptrdiff_t batch, std::ptrdiff_t t_max,
                   std::ptrdiff_t min_length, const std::string& name);

template <class S>
void check_finite(const S* data, std::ptrdiff_t rows, std::ptrdiff_t cols, const std::string& name);
// Finite values in the first lengths[b] rows (all rows without lengths) of each (t_max, d) block
// of a padded array; a failure names [b, i, l].
template <class S>
void check_finite_padded(const S* data, std::ptrdiff_t batch, std::ptrdiff_t t_max, std::ptrdiff_t d,
                         const std::int64_t* lengths, const std::string& name);
// DMP parameters: finite and tau > 0.
template <class S>
void check_dmp_params(const Spec& spec, const S* params, std::ptrdiff_t batch);
// Normalized arc-length grids: finite, start at 0, non-decreasing within lengths[b].
template <class S>
void check_grid(const S* grid, std::ptrdiff_t batch, std::ptrdiff_t n_max, const std::int64_t* lengths);

}  // namespace dmptools
