// Files checked and read through one descriptor (docs/daemon.md, "What a
// client may name"). A path a client names is resolved once, then opened
// beneath the descriptor of the served folder that holds it with no symlink
// followed from there (openat2 RESOLVE_BENEATH | RESOLVE_NO_SYMLINKS, or one
// openat(O_NOFOLLOW) per component where openat2 is missing); that descriptor
// is checked with fstat (type, size) and read, at most a cap. A symlink or
// file swapped in by rename(2) after the check can never be what is read.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace sltune::devices {

inline constexpr std::uintmax_t kMaxSceneFileBytes = 16u << 20;    // a scene file (sim:PATH)
inline constexpr std::uintmax_t kMaxMeshFileBytes = 64u << 20;     // a mesh file a scene names
inline constexpr std::uintmax_t kMaxReplayImageBytes = 64u << 20;  // one image of a replay folder

// An owned file descriptor, closed once.
class UniqueFd {
 public:
  UniqueFd() = default;
  explicit UniqueFd(int fd) : fd_(fd) {}
  ~UniqueFd();
  UniqueFd(UniqueFd&& other) noexcept : fd_(other.Release()) {}
  UniqueFd& operator=(UniqueFd&& other) noexcept;
  UniqueFd(const UniqueFd&) = delete;
  UniqueFd& operator=(const UniqueFd&) = delete;

  int get() const { return fd_; }
  explicit operator bool() const { return fd_ >= 0; }
  int Release() {
    const int fd = fd_;
    fd_ = -1;
    return fd;
  }
  UniqueFd Dup() const;  // invalid when this is, or dup fails

 private:
  int fd_ = -1;
};

// How OpenBeneath resolves: openat2 when the kernel has it (else the
// fallback), or always component by component (tests of the fallback).
enum class BeneathResolve { kAuto, kComponents };

// Opens `relative` (no "..", not absolute) beneath the folder `dir_fd`,
// following no symlink in any component. `flags` as for open(2) (O_CLOEXEC
// and O_NOCTTY are added). Invalid with errno set on failure (ELOOP or
// ENOTDIR for a symlink, EXDEV for an escape).
UniqueFd OpenBeneath(int dir_fd, const std::filesystem::path& relative, int flags,
                     BeneathResolve resolve = BeneathResolve::kAuto);

// What a checked open or read found.
enum class CheckedResult {
  kOk,
  kOutside,    // not absolute, or not inside any of the folders once resolved
  kMissing,    // inside, but nothing there (or a symlink appeared, or it cannot be opened)
  kWrongKind,  // inside, but not a regular file (ReadFile) / a folder (OpenFolder)
  kTooLarge,   // inside, a regular file of more than the cap
};

struct CheckedFile {
  CheckedResult result = CheckedResult::kOutside;
  std::filesystem::path path;  // kOk: the resolved path
  std::string bytes;           // ReadFile, kOk: the whole file, at most the cap
  UniqueFd fd;                 // OpenFolder, kOk: the folder (O_RDONLY | O_DIRECTORY)
};

// Reads the regular file open at `fd`: fstat for the type and size, then at
// most max_bytes from it (a file that grows past the cap meanwhile is
// kTooLarge too).
CheckedFile ReadOpenFile(UniqueFd fd, std::uintmax_t max_bytes);

// The folders files may be read beneath (the daemon's scene_dirs), resolved
// and opened (O_PATH) once. A path is inside one of them when it is once
// symlinks and ".." are resolved; it is then opened beneath that folder's
// descriptor, so the check and the read are of the same file.
class ServedFolders {
 public:
  // Folders that do not exist (or cannot be opened) hold nothing.
  explicit ServedFolders(const std::vector<std::filesystem::path>& folders);

  CheckedFile ReadFile(const std::filesystem::path& path, std::uintmax_t max_bytes) const;
  CheckedFile OpenFolder(const std::filesystem::path& path) const;
  std::size_t size() const { return folders_.size(); }

 private:
  struct Folder {
    std::filesystem::path path;  // canonical
    UniqueFd fd;                 // O_PATH | O_DIRECTORY
  };
  // kOk with the opened descriptor, or why not.
  CheckedResult Open(const std::filesystem::path& path, int flags, UniqueFd* fd,
                     std::filesystem::path* resolved) const;

  std::vector<Folder> folders_;
};

// A rig spec's file or folder as the opener checked it (the daemon's
// scene_dirs rule, server/src/rig_access.h): the rig is made from these and
// never opens the spec's path again by name.
struct CheckedRigSource {
  std::string scene_text;    // sim:PATH: the bytes read from the checked descriptor
  std::string scene_folder;  // sim:PATH: its folder, resolved (relative mesh paths start there)
  // sim:PATH: where its meshes may lie; each is read beneath one of them.
  std::shared_ptr<const ServedFolders> folders;
  UniqueFd replay_folder;  // replay:FOLDER: the folder, opened as a directory
};

}  // namespace sltune::devices
