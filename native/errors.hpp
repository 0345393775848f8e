// Errors raised by the native core; bound to suture._native.FormatError.
#pragma once
#include <stdexcept>
#include <string>

namespace suture {

struct FormatError : std::runtime_error {
  explicit FormatError(const std::string &what) : std::runtime_error(what) {}
};

}  // namespace suture
