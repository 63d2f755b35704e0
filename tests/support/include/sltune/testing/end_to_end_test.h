// The base fixture of the end-to-end tests, which run sltuned and sltune as
// processes.
#pragma once

#include <gtest/gtest.h>

#include "sltune/testing/temp_dir.h"

namespace sltune::testing {

// Skips the test, naming what to build, when build/bin has no sltuned or
// sltune; each test gets its own folder dir_ (for the daemon's socket, state
// and log, the CLI's output and scene files), removed after the test.
// A derived SetUp calls EndToEndTest::SetUp() first and returns when
// IsSkipped().
class EndToEndTest : public ::testing::Test {
 protected:
  void SetUp() override;

  TempDir dir_{"sltune-e2e"};
};

}  // namespace sltune::testing
