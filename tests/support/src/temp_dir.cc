#include "sltune/testing/temp_dir.h"

#include <stdlib.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <system_error>

namespace sltune::testing {

std::filesystem::path TempRoot() { return "/tmp"; }

TempDir::TempDir(const std::string& prefix) {
  const std::string pattern = (TempRoot() / (prefix + "-XXXXXX")).string();
  std::string name = pattern;  // mkdtemp fills in the Xs, even when it fails
  if (::mkdtemp(name.data()) == nullptr)
    throw std::runtime_error("cannot make a test folder " + pattern + ": " + std::strerror(errno));
  path_ = name;
}

TempDir::~TempDir() {
  if (std::getenv("SLTUNE_KEEP_TEST_DIR")) return;
  std::error_code ignored;  // a destructor: a folder left behind is not worth a crash
  std::filesystem::remove_all(path_, ignored);
}

}  // namespace sltune::testing
