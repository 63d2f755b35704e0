#include "sltune/testing/end_to_end_test.h"

#include <filesystem>

#include "sltune/testing/daemon_process.h"

namespace sltune::testing {

void EndToEndTest::SetUp() {
  for (const char* program : {"sltuned", "sltune"})
    if (!std::filesystem::exists(BinDir() / program))
      GTEST_SKIP() << (BinDir() / program).string()
                   << " is not built (build the sltuned and sltune targets)";
}

}  // namespace sltune::testing
