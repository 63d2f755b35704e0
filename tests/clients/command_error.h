// Tests: the message of the CommandError a call throws.
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "sltune/client/exit_codes.h"

namespace sltune::client {

// Runs `f`, which must throw a CommandError with exit code `expected`; returns its message.
template <typename F>
std::string ErrorOf(F&& f, ExitCode expected = ExitCode::kInvalid) {
  try {
    f();
  } catch (const CommandError& e) {
    EXPECT_EQ(e.code(), expected) << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no CommandError";
  return "";
}

}  // namespace sltune::client
