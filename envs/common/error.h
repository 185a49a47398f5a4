// The project's one error type: a message that names the file, field or line and what was expected.
#pragma once

#include <stdexcept>
#include <string>

namespace mimicpool {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace mimicpool
