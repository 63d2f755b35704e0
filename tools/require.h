// What the doc generators of tools/ do with a failed step: they are programs a
// maintainer runs by hand, so a failure ends the run with the step's name and
// the status's message (exit code 1), and the page is not written.
#pragma once

#include <cstdlib>
#include <iostream>
#include <string>
#include <utility>

#include "sltune/core/status.h"

namespace sltune::tools {

// The value, or the program ends with `what` and the status's message.
template <typename T>
T Require(core::StatusOr<T> v, const std::string& what) {
  if (!v.ok()) {
    std::cerr << what << ": " << v.status().ToString() << "\n";
    std::exit(1);
  }
  return std::move(*v);
}

inline void Require(const core::Status& s, const std::string& what) {
  if (!s.ok()) {
    std::cerr << what << ": " << s.ToString() << "\n";
    std::exit(1);
  }
}

}  // namespace sltune::tools
