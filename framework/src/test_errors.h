// For tests: the message of what a call throws.
#pragma once

#include <exception>
#include <functional>
#include <string>

namespace mocap::testing {

// The message of whatever `f` throws ("" when it throws nothing).
inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace mocap::testing
