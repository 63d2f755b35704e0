#include "state_store.h"

#include <fcntl.h>
#include <google/protobuf/util/json_util.h>
#include <openssl/evp.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "shown.h"
#include "sltune/core/json_input.h"

namespace sltune::server {
namespace fs = std::filesystem;
namespace {

constexpr const char* kSessionFile = "session.json";
constexpr const char* kStatusFile = "status.json";
constexpr const char* kProgressFile = "progress.jsonl";
constexpr const char* kCheckpointDir = "checkpoints";
constexpr const char* kReserveFile = "reserve";
constexpr int kSessionFormat = 1;

// How a failure names a file or folder of a session: by what it is and its
// own name, never by its path, so that the message may reach a client
// (Session.warning, a refused call). Whoever logs the failure adds the
// session's folder (SessionStore::dir()), so the daemon's log has the path.
std::string Named(const fs::path& path) {
  const std::string name = path.filename().string();
  if (name.find(".ckpt") == std::string::npos) return name;
  return (name.find(".sha256") != std::string::npos ? "checksum file " : "checkpoint file ") + name;
}

// "cannot create checkpoint file c-00000040.ckpt.tmp: No space left on device
// (errno 28)". A full disk is RESOURCE_EXHAUSTED (a client can tell it from
// our bugs); other errors are INTERNAL.
core::Status ErrnoStatus(const std::string& what, const fs::path& path) {
  const int error = errno;
  const std::string message = what + " " + Named(path) + ": " + std::strerror(error) + " (errno " +
                              std::to_string(error) + ")";
  return error == ENOSPC || error == EDQUOT ? core::ResourceExhausted(message)
                                            : core::Internal(message);
}

core::Status WriteAll(int fd, std::string_view bytes, const fs::path& path) {
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd, bytes.data(), bytes.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      return ErrnoStatus("cannot write", path);
    }
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  return core::Status::Ok();
}

core::Status SyncDirectory(const fs::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return ErrnoStatus("cannot open folder", dir);
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) return ErrnoStatus("cannot fsync folder", dir);
  return core::Status::Ok();
}

core::StatusOr<std::string> ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return core::NotFound("cannot read '" + path.string() + "'");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return core::Internal("error reading '" + path.string() + "'");
  return text.str();
}

google::protobuf::util::JsonPrintOptions FileJsonOptions() {
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;  // the files read like the .proto
  return options;
}

template <typename Message>
core::StatusOr<std::string> ToJson(const Message& message) {
  std::string out;
  const auto status = google::protobuf::util::MessageToJsonString(message, &out, FileJsonOptions());
  if (!status.ok())
    return core::Internal("cannot print " + message.GetTypeName() +
                          " as JSON: " + status.ToString());
  return out;
}

template <typename Message>
core::Status FromJson(std::string_view text, Message* message) {
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = true;                  // files of a newer daemon still load
  SLTUNE_RETURN_IF_ERROR(core::CheckJsonNesting(text));  // protobuf's parser recurses per level
  const auto status =
      google::protobuf::util::JsonStringToMessage(std::string(text), message, options);
  if (!status.ok())
    return core::InvalidArgument(
        core::ShownBare(status.ToString(), 200));  // it may quote the input
  return core::Status::Ok();
}

core::StatusOr<std::string> MetaToJson(const SessionMeta& meta) {
  auto spec = ToJson(meta.spec);
  if (!spec.ok()) return spec.status();
  nlohmann::json j;
  j["format"] = kSessionFormat;
  j["id"] = meta.id;
  j["name"] = meta.name;
  j["rig"] = meta.rig;
  j["spec"] = nlohmann::json::parse(*spec, nullptr, /*allow_exceptions=*/false);
  j["checkpoint_interval"] = meta.checkpoint_interval;
  j["created_unix_ms"] = meta.created_unix_ms;
  j["wait_for_rig"] = meta.wait_for_rig;
  j["projector_columns"] = meta.projector_columns;
  j["camera_width"] = meta.camera_width;
  j["camera_height"] = meta.camera_height;
  if (!meta.warm_start.empty()) j["warm_start"] = meta.warm_start;
  return j.dump(2) + "\n";
}

// An integer member of session.json: absent gives `fallback` (nullopt: it is
// required); a float or one outside [low, high] is refused, never converted
// (nlohmann's get<int64_t>() of 1e26 is undefined behaviour; fuzz_session_files).
template <typename Int>
Int IntegerMember(const nlohmann::json& j, const char* key, std::optional<Int> fallback, Int low,
                  Int high) {
  const auto it = j.find(key);
  if (it == j.end()) {
    if (fallback) return *fallback;
    throw std::invalid_argument(std::string(key) + " is missing");
  }
  // nlohmann stores a non-negative integer as unsigned: compare it unsigned, so that 2^64 - 1 is
  // not -1.
  bool fits = false;
  if (it->is_number_unsigned()) {
    const std::uint64_t value = it->get<std::uint64_t>();
    fits = value <= static_cast<std::uint64_t>(high) &&
           (low <= 0 || value >= static_cast<std::uint64_t>(low));
  } else if (it->is_number_integer()) {
    fits = it->get<std::int64_t>() >= low && it->get<std::int64_t>() <= high;
  }
  if (!fits)
    throw std::invalid_argument(std::string(key) + " must be an integer in [" +
                                std::to_string(low) + ", " + std::to_string(high) + "]");
  return static_cast<Int>(it->get<std::int64_t>());
}

core::Status MetaFromJson(const std::string& text, const fs::path& path, SessionMeta* meta) {
  const auto parsed = core::ParseJsonInput(text);
  if (!parsed.ok())
    return core::InvalidArgument("'" + path.string() + "': " + parsed.status().message());
  const nlohmann::json& j = *parsed;
  if (!j.is_object()) return core::InvalidArgument("'" + path.string() + "' is not a JSON object");
  try {
    meta->id = j.at("id").get<std::string>();
    meta->name = j.value("name", std::string());
    meta->rig = j.at("rig").get<std::string>();
    constexpr int kMaxInt = std::numeric_limits<int>::max();
    meta->checkpoint_interval =
        IntegerMember<int>(j, "checkpoint_interval", std::nullopt, 1, kMaxInt);
    meta->created_unix_ms = IntegerMember<std::int64_t>(j, "created_unix_ms", 0, 0,
                                                        std::numeric_limits<std::int64_t>::max());
    meta->wait_for_rig = j.value("wait_for_rig", true);
    meta->projector_columns = IntegerMember<int>(j, "projector_columns", 0, 0, kMaxInt);
    meta->camera_width = IntegerMember<int>(j, "camera_width", 0, 0, kMaxInt);
    meta->camera_height = IntegerMember<int>(j, "camera_height", 0, 0, kMaxInt);
    meta->warm_start = j.value("warm_start", std::string());
    SLTUNE_RETURN_IF_ERROR(FromJson(j.at("spec").dump(), &meta->spec));
  } catch (const nlohmann::json::exception& e) {
    return core::InvalidArgument("'" + path.string() + "': " + e.what());
  } catch (const std::invalid_argument& e) {
    return core::InvalidArgument("'" + path.string() + "': " + e.what());
  }
  return core::Status::Ok();
}

std::int64_t MtimeUnixMs(const fs::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return 0;
  return static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000 + st.st_mtim.tv_nsec / 1000000;
}

}  // namespace

std::string Sha256Hex(std::string_view bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  EVP_MD_CTX* context = EVP_MD_CTX_new();
  const bool ok = context && EVP_DigestInit_ex(context, EVP_sha256(), nullptr) == 1 &&
                  EVP_DigestUpdate(context, bytes.data(), bytes.size()) == 1 &&
                  EVP_DigestFinal_ex(context, digest, &length) == 1;
  EVP_MD_CTX_free(context);
  if (!ok) return "";  // never matches a stored checksum, so the file is refused
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex;
  hex.reserve(2 * length);
  for (unsigned int i = 0; i < length; ++i) {
    hex.push_back(kHex[digest[i] >> 4]);
    hex.push_back(kHex[digest[i] & 15]);
  }
  return hex;
}

core::Status WriteFileAtomically(const fs::path& path, std::string_view bytes, int mode) {
  const fs::path temp = fs::path(path.string() + ".tmp");
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, mode);
  if (fd < 0) return ErrnoStatus("cannot create", temp);
  core::Status status = WriteAll(fd, bytes, temp);
  if (status.ok() && ::fsync(fd) != 0) status = ErrnoStatus("cannot fsync", temp);
  ::close(fd);
  if (status.ok() && ::rename(temp.c_str(), path.c_str()) != 0)
    status = ErrnoStatus("cannot rename over", path);
  if (!status.ok()) {
    ::unlink(temp.c_str());
    return status;
  }
  return SyncDirectory(path.parent_path());
}

core::Status MakeDirectory(const fs::path& path, int mode) {
  std::error_code error;
  if (fs::is_directory(path, error)) return core::Status::Ok();
  if (!path.parent_path().empty() && path.parent_path() != path)
    SLTUNE_RETURN_IF_ERROR(MakeDirectory(path.parent_path(), mode));
  if (::mkdir(path.c_str(), static_cast<mode_t>(mode)) != 0 && errno != EEXIST)
    return ErrnoStatus("cannot create folder", path);
  return core::Status::Ok();
}

SessionStore::SessionStore(fs::path dir) : dir_(std::move(dir)) {}

SessionStore::~SessionStore() {
  if (progress_fd_ >= 0) ::close(progress_fd_);
}

core::StatusOr<std::unique_ptr<SessionStore>> SessionStore::Create(const fs::path& dir,
                                                                   const SessionMeta& meta) {
  std::error_code error;
  if (fs::exists(dir, error)) return core::Internal("the session folder exists already");
  // A half-made folder (a full disk) is removed: the next load must not find it.
  auto made = [&]() -> core::StatusOr<std::unique_ptr<SessionStore>> {
    SLTUNE_RETURN_IF_ERROR(MakeDirectory(dir / kCheckpointDir));
    auto json = MetaToJson(meta);
    if (!json.ok()) return json.status();
    SLTUNE_RETURN_IF_ERROR(WriteFileAtomically(dir / kSessionFile, *json));
    SLTUNE_RETURN_IF_ERROR(SyncDirectory(dir.parent_path()));
    std::unique_ptr<SessionStore> store(new SessionStore(dir));
    SLTUNE_RETURN_IF_ERROR(store->OpenProgress());
    // A session that could not record its own end is not made.
    SLTUNE_RETURN_IF_ERROR(store->EnsureReserve());
    return store;
  }();
  if (!made.ok()) fs::remove_all(dir, error);
  return made;
}

core::StatusOr<std::unique_ptr<SessionStore>> SessionStore::Open(const fs::path& dir,
                                                                 Loaded* loaded) {
  auto meta_text = ReadFile(dir / kSessionFile);
  if (!meta_text.ok()) return meta_text.status();
  SLTUNE_RETURN_IF_ERROR(MetaFromJson(*meta_text, dir / kSessionFile, &loaded->meta));

  if (auto status_text = ReadFile(dir / kStatusFile); status_text.ok()) {
    v1::Session session;
    if (core::Status s = FromJson(*status_text, &session); s.ok())
      loaded->status = std::move(session);
    else
      loaded->warnings.push_back(std::string(kStatusFile) + " unreadable: " + s.message());
  }

  const fs::path progress = dir / kProgressFile;
  if (auto text = ReadFile(progress); text.ok()) {
    std::size_t start = 0, good_end = 0;
    int line_number = 0;
    while (start < text->size()) {
      const std::size_t newline = text->find('\n', start);
      ++line_number;
      if (newline == std::string::npos) {
        // A line without its newline is the torn tail of a write cut short by a crash.
        loaded->warnings.push_back("ignored the torn last line " + std::to_string(line_number) +
                                   " of " + kProgressFile);
        break;
      }
      const std::string_view line(text->data() + start, newline - start);
      if (!line.empty()) {
        v1::SessionEvent event;
        if (FromJson(line, &event).ok())
          loaded->events.push_back(std::move(event));
        else
          loaded->warnings.push_back("ignored unreadable line " + std::to_string(line_number) +
                                     " of " + kProgressFile);
      }
      start = newline + 1;
      good_end = start;
    }
    if (good_end < text->size()) {
      // Cut the torn tail so the next append starts on a line of its own.
      if (::truncate(progress.c_str(), static_cast<off_t>(good_end)) != 0)
        loaded->warnings.push_back(std::string("cannot truncate the torn line of ") +
                                   kProgressFile + ": " + std::strerror(errno));
    }
  }

  // Temporaries of writes a crash cut short are never valid: remove them.
  std::error_code error;
  for (const fs::path& folder : {dir, dir / kCheckpointDir}) {
    for (auto it = fs::directory_iterator(folder, error); !error && it != fs::directory_iterator();
         it.increment(error))
      if (it->path().extension() == ".tmp") fs::remove(it->path(), error);
  }
  SLTUNE_RETURN_IF_ERROR(MakeDirectory(dir / kCheckpointDir));
  std::unique_ptr<SessionStore> store(new SessionStore(dir));
  SLTUNE_RETURN_IF_ERROR(store->OpenProgress());
  (void)store->EnsureReserve();  // best effort: a full disk must not hide the session
  return store;
}

core::Status SessionStore::OpenProgress() {
  const fs::path path = dir_ / kProgressFile;
  MutexLock lock(mutex_);
  progress_fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
  if (progress_fd_ < 0) return ErrnoStatus("cannot open", path);
  progress_at_checkpoint_ = ProgressBytesLocked();  // the first interval is measured from here
  return core::Status::Ok();
}

std::int64_t SessionStore::ProgressBytesLocked() const {
  struct stat info {};
  if (progress_fd_ < 0 || ::fstat(progress_fd_, &info) != 0) return 0;
  return static_cast<std::int64_t>(info.st_size);
}

core::Status SessionStore::EnsureReserve() {
  MutexLock lock(mutex_);
  const fs::path path = dir_ / kReserveFile;
  struct stat info {};
  if (::stat(path.c_str(), &info) == 0 && info.st_size >= kStateReserveBytes)
    return core::Status::Ok();
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0640);
  if (fd < 0) return ErrnoStatus("cannot create", path);
  // Allocated blocks, not a hole: the point is that nobody else can take them.
  int error = ::posix_fallocate(fd, 0, kStateReserveBytes);  // returns the errno
  if (error == 0 && ::fsync(fd) != 0) error = errno;
  ::close(fd);
  if (error != 0) {
    errno = error;
    core::Status failed = ErrnoStatus("cannot allocate", path);
    ::unlink(path.c_str());
    return failed;
  }
  return core::Status::Ok();
}

core::Status SessionStore::WriteStatus(const v1::Session& session, bool may_use_reserve,
                                       bool* used_reserve) {
  if (used_reserve) *used_reserve = false;
  v1::Session stored = session;
  stored.clear_spec();
  stored.clear_resolved_spec();
  auto json = ToJson(stored);
  if (!json.ok()) return json.status();
  MutexLock lock(mutex_);
  const std::string text = *json + "\n";
  core::Status written = WriteFileAtomically(dir_ / kStatusFile, text);
  if (written.code() == core::StatusCode::kResourceExhausted && may_use_reserve &&
      ::unlink((dir_ / kReserveFile).c_str()) == 0) {
    written = WriteFileAtomically(dir_ / kStatusFile, text);  // in the reserve's blocks
    if (used_reserve) *used_reserve = written.ok();
  }
  if (written.ok()) status_bytes_ = static_cast<std::int64_t>(text.size());
  return written;
}

core::Status SessionStore::AppendEvent(const v1::SessionEvent& event) {
  std::string line;
  // One line per event: the compact form has no newlines inside.
  const auto status = google::protobuf::util::MessageToJsonString(event, &line);
  if (!status.ok()) return core::Internal("cannot print an event as JSON: " + status.ToString());
  line.push_back('\n');
  MutexLock lock(mutex_);
  if (progress_fd_ < 0) return core::FailedPrecondition("the progress log is closed");
  return WriteAll(progress_fd_, line, dir_ / kProgressFile);
}

core::Status SessionStore::SyncProgress() {
  MutexLock lock(mutex_);
  if (progress_fd_ >= 0 && ::fdatasync(progress_fd_) != 0)
    return ErrnoStatus("cannot fsync", dir_ / kProgressFile);
  return core::Status::Ok();
}

fs::path SessionStore::CheckpointPath(const std::string& id) const {
  return dir_ / kCheckpointDir / (id + ".ckpt");
}

std::int64_t SessionStore::CheckpointSpaceMargin() const {
  constexpr std::int64_t kBlock = 4096;
  const auto blocks = [](std::int64_t bytes) { return (bytes + kBlock - 1) / kBlock * kBlock; };
  MutexLock lock(mutex_);
  return kBlock + 2 * blocks(status_bytes_) + blocks(2 * progress_per_interval_) +
         kCheckpointSpaceSlack;
}

std::int64_t SessionStore::FreeBytes() const {
  struct statvfs fs_info {};
  if (::statvfs(dir_.c_str(), &fs_info) != 0) return -1;
  return static_cast<std::int64_t>(fs_info.f_bavail) * static_cast<std::int64_t>(fs_info.f_frsize);
}

core::StatusOr<v1::CheckpointInfo> SessionStore::WriteCheckpoint(int iteration,
                                                                 std::string_view bytes) {
  const std::string id = CheckpointId(iteration);
  const fs::path path = CheckpointPath(id);
  // The size is known: a disk that cannot hold it is refused before a byte is written.
  const std::int64_t needed = static_cast<std::int64_t>(bytes.size()) + CheckpointSpaceMargin();
  if (const std::int64_t free = FreeBytes(); free >= 0 && free < needed)
    return core::ResourceExhausted(
        "cannot write checkpoint " + id + ": it needs " + std::to_string(needed) +
        " bytes, the state directory's file system has " + std::to_string(free) + " free (ENOSPC)");
  const std::string hex = Sha256Hex(bytes);
  // The checkpoint first, then its checksum: a crash between the two leaves a
  // mismatch, which refuses the new file and falls back to the previous one.
  SLTUNE_RETURN_IF_ERROR(WriteFileAtomically(path, bytes));
  SLTUNE_RETURN_IF_ERROR(
      WriteFileAtomically(path.string() + ".sha256", hex + "  " + id + ".ckpt\n"));
  {
    MutexLock lock(mutex_);
    const std::int64_t progress = ProgressBytesLocked();
    if (progress_at_checkpoint_ >= 0 && progress >= progress_at_checkpoint_)
      progress_per_interval_ = progress - progress_at_checkpoint_;
    progress_at_checkpoint_ = progress;
  }
  // The disk had room for a checkpoint: it has room for a reserve that was used.
  (void)EnsureReserve();
  v1::CheckpointInfo info;
  info.set_checkpoint_id(id);
  info.set_iteration(iteration);
  info.set_unix_ms(MtimeUnixMs(path));
  info.set_size_bytes(static_cast<std::int64_t>(bytes.size()));
  info.set_checksum("sha256:" + hex);
  return info;
}

std::vector<v1::CheckpointInfo> SessionStore::ListCheckpoints() const {
  std::vector<v1::CheckpointInfo> out;
  std::error_code error;
  for (auto it = fs::directory_iterator(dir_ / kCheckpointDir, error);
       !error && it != fs::directory_iterator(); it.increment(error)) {
    const fs::path& path = it->path();
    if (path.extension() != ".ckpt") continue;
    const std::string id = path.stem().string();
    const auto iteration = ParseCheckpointId(id);
    if (!iteration) continue;
    v1::CheckpointInfo info;
    info.set_checkpoint_id(id);
    info.set_iteration(*iteration);
    info.set_unix_ms(MtimeUnixMs(path));
    std::error_code size_error;
    const auto size = fs::file_size(path, size_error);
    info.set_size_bytes(size_error ? 0 : static_cast<std::int64_t>(size));
    if (auto sha = ReadFile(path.string() + ".sha256"); sha.ok())
      info.set_checksum("sha256:" + sha->substr(0, sha->find_first_of(" \n")));
    out.push_back(std::move(info));
  }
  std::sort(out.begin(), out.end(),
            [](const auto& a, const auto& b) { return a.iteration() < b.iteration(); });
  return out;
}

core::StatusOr<std::string> ReadCheckpointFile(const fs::path& session_dir, const std::string& id) {
  if (!ParseCheckpointId(id))
    return core::InvalidArgument("checkpoint_id must be of the form c-IIIIIIII, got " + Shown(id));
  const fs::path path = session_dir / kCheckpointDir / (id + ".ckpt");
  std::error_code error;
  // Messages go to clients: they name the checkpoint, never a path on the
  // daemon host; the log has the path and the checksums.
  if (!fs::exists(path, error)) return core::NotFound("checkpoint " + id + " not found");
  auto bytes = ReadFile(path);
  if (!bytes.ok()) {
    spdlog::warn("checkpoint {}: {}", path.string(), bytes.status().message());
    return core::NotFound("checkpoint " + id + " cannot be read (the daemon's log says why)");
  }
  auto stored = ReadFile(path.string() + ".sha256");
  if (!stored.ok()) {
    spdlog::warn("checkpoint {} refused: its checksum file is missing", path.string());
    return core::FailedPrecondition("checkpoint " + id + " refused: its checksum file is missing");
  }
  const std::string expected = stored->substr(0, stored->find_first_of(" \n"));
  const std::string actual = Sha256Hex(*bytes);
  if (expected != actual) {
    spdlog::warn("checkpoint {} refused: checksum mismatch (stored sha256:{}, file sha256:{})",
                 path.string(), expected, actual);
    return core::FailedPrecondition("checkpoint " + id +
                                    " refused: checksum mismatch (the file is corrupted)");
  }
  return std::move(*bytes);
}

core::StatusOr<std::string> SessionStore::ReadCheckpoint(const std::string& id) const {
  return ReadCheckpointFile(dir_, id);
}

void SessionStore::PruneCheckpoints(int keep) {
  const auto all = ListCheckpoints();
  std::error_code error;
  for (std::size_t i = 0; i + static_cast<std::size_t>(std::max(keep, 0)) < all.size(); ++i) {
    const fs::path path = CheckpointPath(all[i].checkpoint_id());
    fs::remove(path.string() + ".sha256", error);
    fs::remove(path, error);
  }
}

core::Status SessionStore::RemoveAll() {
  MutexLock lock(mutex_);
  if (progress_fd_ >= 0) ::close(progress_fd_);
  progress_fd_ = -1;
  std::error_code error;
  fs::remove_all(dir_, error);
  if (error) return core::Internal("cannot remove the session folder: " + error.message());
  return core::Status::Ok();
}

}  // namespace sltune::server
