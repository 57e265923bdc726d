// Throwing std::invalid_argument with a message assembled from its parts (Python: ValueError).
#pragma once

#include <sstream>
#include <stdexcept>

namespace dmptools {

template <class... Args>
[[noreturn]] void fail(Args&&... args) {
  std::ostringstream os;
  (os << ... << args);
  throw std::invalid_argument(os.str());
}

}  // namespace dmptools
