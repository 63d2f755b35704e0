#include "sltune/devices/checked_files.h"

#include <fcntl.h>
#include <linux/openat2.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <system_error>

namespace sltune::devices {

namespace fs = std::filesystem;

UniqueFd::~UniqueFd() {
  if (fd_ >= 0) ::close(fd_);
}

UniqueFd& UniqueFd::operator=(UniqueFd&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = other.Release();
  }
  return *this;
}

UniqueFd UniqueFd::Dup() const { return UniqueFd(fd_ < 0 ? -1 : ::fcntl(fd_, F_DUPFD_CLOEXEC, 0)); }

namespace {

// Remembered once openat2 is found missing (ENOSYS, or a seccomp filter's EPERM).
std::atomic<bool> openat2_missing{false};

UniqueFd OpenByComponents(int dir_fd, const fs::path& relative, int flags) {
  UniqueFd current(::fcntl(dir_fd, F_DUPFD_CLOEXEC, 0));
  if (!current) return current;
  auto part = relative.begin();
  for (auto next = part; part != relative.end(); part = next) {
    ++next;
    const std::string name = part->string();
    const bool last = next == relative.end();
    const int step_flags = last ? flags | O_NOFOLLOW | O_CLOEXEC | O_NOCTTY
                                : O_PATH | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC;
    UniqueFd opened(::openat(current.get(), name.c_str(), step_flags));
    if (!opened) return opened;
    if (!last) {
      // O_PATH | O_NOFOLLOW would open a symlink itself: it must be a folder.
      struct stat info {};
      if (::fstat(opened.get(), &info) != 0 || !S_ISDIR(info.st_mode)) {
        errno = ENOTDIR;
        return UniqueFd();
      }
    }
    current = std::move(opened);
  }
  return current;
}

}  // namespace

UniqueFd OpenBeneath(int dir_fd, const fs::path& relative, int flags, BeneathResolve resolve) {
  // Resolved paths have no "." or "..": refused rather than resolved, alike
  // with openat2 (which would allow a ".." that stays beneath) and without.
  bool plain = !relative.empty() && !relative.is_absolute();
  for (const fs::path& part : relative)
    plain = plain && !part.empty() && part != "." && part != "..";
  if (!plain) {
    errno = EXDEV;
    return UniqueFd();
  }
  if (resolve == BeneathResolve::kAuto && !openat2_missing.load(std::memory_order_relaxed)) {
    open_how how{};
    how.flags = static_cast<std::uint64_t>(flags | O_CLOEXEC | O_NOCTTY);
    how.resolve = RESOLVE_BENEATH | RESOLVE_NO_SYMLINKS | RESOLVE_NO_MAGICLINKS;
    const long fd = ::syscall(SYS_openat2, dir_fd, relative.c_str(), &how, sizeof how);
    if (fd >= 0) return UniqueFd(static_cast<int>(fd));
    if (errno != ENOSYS && errno != EPERM) return UniqueFd();
    openat2_missing.store(true, std::memory_order_relaxed);
  }
  return OpenByComponents(dir_fd, relative, flags);
}

CheckedFile ReadOpenFile(UniqueFd fd, std::uintmax_t max_bytes) {
  CheckedFile out;
  struct stat info {};
  if (!fd || ::fstat(fd.get(), &info) != 0) {
    out.result = CheckedResult::kMissing;
    return out;
  }
  if (!S_ISREG(info.st_mode)) {
    out.result = CheckedResult::kWrongKind;
    return out;
  }
  if (info.st_size < 0 || static_cast<std::uintmax_t>(info.st_size) > max_bytes) {
    out.result = CheckedResult::kTooLarge;
    return out;
  }
  // Up to one byte past the cap: a file that grew since fstat is refused, not cut.
  std::string bytes(static_cast<std::size_t>(info.st_size) + 1, '\0');
  std::size_t used = 0;
  while (true) {
    if (used == bytes.size()) {
      if (used > max_bytes) break;
      bytes.resize(std::min<std::uintmax_t>(max_bytes + 1, 2 * bytes.size() + 4096));
    }
    const ssize_t got = ::read(fd.get(), bytes.data() + used, bytes.size() - used);
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) {
      out.result = CheckedResult::kMissing;
      return out;
    }
    if (got == 0) break;
    used += static_cast<std::size_t>(got);
  }
  if (used > max_bytes) {
    out.result = CheckedResult::kTooLarge;
    return out;
  }
  bytes.resize(used);
  out.result = CheckedResult::kOk;
  out.bytes = std::move(bytes);
  return out;
}

namespace {

// `inner` lies strictly inside `dir` (both canonical).
bool LiesInside(const fs::path& inner, const fs::path& dir) {
  auto d = dir.begin(), i = inner.begin();
  for (; d != dir.end(); ++d, ++i)
    if (i == inner.end() || *i != *d) return false;
  return i != inner.end();
}

}  // namespace

ServedFolders::ServedFolders(const std::vector<fs::path>& folders) {
  for (const fs::path& folder : folders) {
    std::error_code error;
    fs::path canonical = fs::weakly_canonical(folder, error);
    if (error || !canonical.is_absolute()) continue;
    UniqueFd fd(::open(canonical.c_str(), O_PATH | O_DIRECTORY | O_CLOEXEC));
    if (fd) folders_.push_back({std::move(canonical), std::move(fd)});
  }
}

CheckedResult ServedFolders::Open(const fs::path& path, int flags, UniqueFd* fd,
                                  fs::path* resolved) const {
  if (!path.is_absolute()) return CheckedResult::kOutside;
  // Resolved by name to decide where it lies (the same answer whether or not
  // it exists); opened by descriptor, so a later swap cannot lead elsewhere.
  std::error_code error;
  const fs::path canonical = fs::weakly_canonical(path, error);
  if (error) return CheckedResult::kOutside;
  for (const Folder& folder : folders_) {
    if (!LiesInside(canonical, folder.path)) continue;
    *fd = OpenBeneath(folder.fd.get(), canonical.lexically_relative(folder.path), flags);
    if (!*fd) return errno == ENOTDIR ? CheckedResult::kWrongKind : CheckedResult::kMissing;
    *resolved = canonical;
    return CheckedResult::kOk;
  }
  return CheckedResult::kOutside;
}

CheckedFile ServedFolders::ReadFile(const fs::path& path, std::uintmax_t max_bytes) const {
  UniqueFd fd;
  fs::path resolved;
  // O_NONBLOCK: opening a FIFO must not wait for a writer (fstat then refuses it).
  const CheckedResult opened = Open(path, O_RDONLY | O_NONBLOCK, &fd, &resolved);
  if (opened != CheckedResult::kOk) {
    CheckedFile out;
    out.result = opened;
    return out;
  }
  CheckedFile out = ReadOpenFile(std::move(fd), max_bytes);
  if (out.result == CheckedResult::kOk) out.path = std::move(resolved);
  return out;
}

CheckedFile ServedFolders::OpenFolder(const fs::path& path) const {
  CheckedFile out;
  out.result = Open(path, O_RDONLY | O_DIRECTORY, &out.fd, &out.path);
  if (out.result != CheckedResult::kOk) out.path.clear();
  return out;
}

}  // namespace sltune::devices
