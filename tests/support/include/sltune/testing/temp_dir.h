// Temporary folders for tests.
#pragma once

#include <filesystem>
#include <string>

namespace sltune::testing {

// Where every test folder goes: /tmp, not $TMPDIR, because a unix socket path
// (sltuned.sock inside a test folder) must fit in 107 bytes. Server tests name
// it as the daemon's scene folder.
std::filesystem::path TempRoot();

// A fresh folder TempRoot()/PREFIX-XXXXXX (mkdtemp), owned by this object: the
// destructor removes it with everything inside, unless SLTUNE_KEEP_TEST_DIR is
// set (to look at what a failed test left). Throws std::runtime_error, naming
// the pattern and the reason, when the folder cannot be made (a gtest fixture
// member: the test fails with that message).
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "sltune-test");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace sltune::testing
