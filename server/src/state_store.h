// The state directory on disk (docs/state-directory.md):
//
//   STATE/sessions/ID/session.json     what was asked for, written once
//   STATE/sessions/ID/status.json      the latest v1::Session (state, iteration, ...), replaced
//   atomically STATE/sessions/ID/progress.jsonl   one v1::SessionEvent per line (protobuf JSON),
//   append-only STATE/sessions/ID/checkpoints/c-IIIIIIII.ckpt         core::TuningJob::Checkpoint()
//   bytes STATE/sessions/ID/checkpoints/c-IIIIIIII.ckpt.sha256  "HEX  c-IIIIIIII.ckpt\n" (sha256sum
//   -c reads it)
//
// Replaced files (session.json, status.json, checkpoints and their checksums)
// are written to NAME.tmp, fsynced, renamed over NAME, and the directory is
// fsynced, so a crash leaves either the old or the new file, never a torn one.
// progress.jsonl is appended one line per write(2); after a crash its last
// line may be torn: loading ignores it and truncates the file back to the
// last complete line, so the next append starts a fresh line.
//
// Messages. A failure to write, and every warning of a load, names the file
// by its name within the session's folder and says why ("cannot create
// checkpoint file c-00000040.ckpt.tmp: No space left on device (errno 28)"),
// never the path on the daemon host, so that it may reach a client as it is;
// whoever logs it adds the folder (SessionStore::dir()). Only Open's own
// failure, which only the daemon's log sees, names the path.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/checkpoint_id.h"
#include "sltune/core/status.h"
#include "sltune/v1/tuner.pb.h"
#include "thread_annotations.h"

namespace sltune::server {

// What session.json holds.
struct SessionMeta {
  std::string id;
  std::string name;
  std::string rig;
  v1::TuningSpec spec;  // as given (unset fields stay unset)
  int checkpoint_interval = 50;
  std::int64_t created_unix_ms = 0;
  bool wait_for_rig = true;
  // The rig's geometry at creation: what offline checkpoint restores need.
  int projector_columns = 0;
  int camera_width = 0;
  int camera_height = 0;
  // Where a warm-started session's iteration-0 checkpoint came from ("session
  // s-... checkpoint c-... with its decoder", "code mps16"); "" = none.
  std::string warm_start;
};

// CheckpointId, ParseCheckpointId: sltune/core/checkpoint_id.h (the clients use them too).
using core::CheckpointId;
using core::ParseCheckpointId;
// Lower-case hex SHA-256 (OpenSSL EVP).
std::string Sha256Hex(std::string_view bytes);
// NAME.tmp, fsync, rename over NAME, fsync the directory.
core::Status WriteFileAtomically(const std::filesystem::path& path, std::string_view bytes,
                                 int mode = 0640);
// Creates a directory (and parents) with `mode`; OK when it exists.
core::Status MakeDirectory(const std::filesystem::path& path, int mode = 0750);

// What SessionStore::ReadCheckpoint does, given the session's folder (so a
// caller can read without holding on to the store).
core::StatusOr<std::string> ReadCheckpointFile(const std::filesystem::path& session_dir,
                                               const std::string& id);

// Blocks set aside in each session's folder (the file `reserve`) so that its
// pause or end can still be written to status.json when the disk is full
// (WriteStatus with may_use_reserve). 64 KiB: a status.json is a few KiB and
// its replacement briefly exists beside it; the rest is room for the state
// event's line in the progress log.
inline constexpr std::int64_t kStateReserveBytes = 64 << 10;
// Slack in a checkpoint's free-space check (CheckpointSpaceMargin) for what
// the estimate does not see: directory blocks, other sessions' small writes.
inline constexpr std::int64_t kCheckpointSpaceSlack = 64 << 10;

// One session's folder. Thread-safe.

class SessionStore {
 public:
  struct Loaded {
    SessionMeta meta;
    std::optional<v1::Session> status;     // nullopt when status.json is missing or unreadable
    std::vector<v1::SessionEvent> events;  // progress.jsonl, in file order
    std::vector<std::string> warnings;     // e.g. a torn last line that was ignored
  };

  // Creates STATE/sessions/ID with checkpoints/ and writes session.json.
  static core::StatusOr<std::unique_ptr<SessionStore>> Create(const std::filesystem::path& dir,
                                                              const SessionMeta& meta);
  // Reads an existing folder. Fails (naming the path) when session.json is missing or unreadable.
  static core::StatusOr<std::unique_ptr<SessionStore>> Open(const std::filesystem::path& dir,
                                                            Loaded* loaded);
  ~SessionStore();
  SessionStore(const SessionStore&) = delete;
  SessionStore& operator=(const SessionStore&) = delete;

  const std::filesystem::path& dir() const { return dir_; }
  // status.json, atomically. spec and resolved_spec are left out (session.json has the spec).
  // On a full disk, with may_use_reserve (a pause or an end, which a restart
  // must find), the session's reserve is deleted and the write tried again
  // in its blocks; *used_reserve says so. EnsureReserve makes a new one.
  core::Status WriteStatus(const v1::Session& session, bool may_use_reserve = false,
                           bool* used_reserve = nullptr);
  // Makes the reserve when it is missing; RESOURCE_EXHAUSTED when the disk cannot hold it.
  core::Status EnsureReserve();
  // One line in progress.jsonl (no fsync: SyncProgress does that at state changes and checkpoints).
  core::Status AppendEvent(const v1::SessionEvent& event);
  core::Status SyncProgress();

  // Writes c-IIIIIIII.ckpt and its .sha256 atomically, then remakes the reserve if it was used.
  // Refused with RESOURCE_EXHAUSTED, before writing, when the file system has
  // less than the checkpoint's size plus CheckpointSpaceMargin() free.
  core::StatusOr<v1::CheckpointInfo> WriteCheckpoint(int iteration, std::string_view bytes);
  // What else must fit beside a new checkpoint until the next one lets an
  // older one be pruned: its checksum file, status.json twice (the new one is
  // written beside the old), and the progress log's growth over one
  // checkpoint interval (twice what it grew over the last one), each rounded
  // up to 4 KiB blocks, plus kCheckpointSpaceSlack. It follows the session's
  // own writes, not a fixed size: a fixed 1 MiB left room for two small
  // checkpoints on a 2 MiB disk, and would be too little for a session that
  // logs megabytes between checkpoints.
  std::int64_t CheckpointSpaceMargin() const;
  // Bytes free for us in the file system of the session's folder; -1 unknown.
  std::int64_t FreeBytes() const;
  // Oldest first.
  std::vector<v1::CheckpointInfo> ListCheckpoints() const;
  // The bytes of a checkpoint whose checksum matches. InvalidArgument for a
  // malformed id, NotFound for a missing one, FailedPrecondition naming the
  // path for a checksum that is missing or does not match.
  core::StatusOr<std::string> ReadCheckpoint(const std::string& id) const;
  // Deletes all but the newest `keep` checkpoints.
  void PruneCheckpoints(int keep);
  std::filesystem::path CheckpointPath(const std::string& id) const;
  // Deletes the whole folder.
  core::Status RemoveAll();

 private:
  explicit SessionStore(std::filesystem::path dir);
  // Once, as the store is made (Create, Open): takes the mutex.
  core::Status OpenProgress() SLTUNE_EXCLUDES(mutex_);

  std::int64_t ProgressBytesLocked() const SLTUNE_REQUIRES(mutex_);

  const std::filesystem::path dir_;
  mutable Mutex mutex_;
  int progress_fd_ SLTUNE_GUARDED_BY(mutex_) = -1;
  std::int64_t status_bytes_ SLTUNE_GUARDED_BY(mutex_) = 0;  // the last status.json written
  // progress.jsonl's size at the last checkpoint; -1 before one.
  std::int64_t progress_at_checkpoint_ SLTUNE_GUARDED_BY(mutex_) = -1;
  std::int64_t progress_per_interval_ SLTUNE_GUARDED_BY(mutex_) =
      0;  // what it grew by between the last two
};

}  // namespace sltune::server
