// Which rig specs a client may name (docs/daemon.md, "What a client may name").
//
// A client never makes the daemon open a file it names by path. Rig specs
// that name a file or folder on the daemon host (sim:PATH, a scene file;
// replay:FOLDER, recorded captures) are opened only when the daemon's
// configuration allows them: the spec is one of its configured `rigs` or
// `exclusive_rigs`, or PATH is absolute and lies inside one of its
// `scene_dirs` after symlinks and ".." are resolved (no escape), and is of
// the right kind (a regular file of at most kMaxSceneFileBytes, a folder).
// Presets (sim:board, ...) and device specs (libcamera:, remote:) name no
// file of ours and pass; v4l2:/PATH must be a character device (a FIFO or a
// regular file there is refused without being opened); remote:unix:PATH (and
// unix-abstract:) dials a socket of the daemon host, which only a configured
// rig may, like token_file= and ca=. The refusal is the same whether or not
// the path exists and never shows the configured folders.
//
// What is checked is what is read: the file is opened beneath the scene dir's
// descriptor with no symlink followed, checked with fstat on that descriptor
// and read from it (devices/checked_files.h); the rig is then made from those
// bytes or that folder descriptor, never by opening the path again by name, so
// a symlink flipped by rename(2) after the check cannot lead out.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/devices/checked_files.h"

namespace sltune::server {

inline constexpr std::uintmax_t kMaxSceneFileBytes = devices::kMaxSceneFileBytes;  // 16 MiB

// What a client's sim:PATH or replay:FOLDER inside the scene_dirs was found
// to be: the scene file's bytes (and the scene dirs its meshes may use) or
// the folder's descriptor, for devices::RigOpenOptions::checked. Null for
// everything that names no file of ours, and for configured rigs.
using CheckedSource = std::shared_ptr<const devices::CheckedRigSource>;

// The checked source, or INVALID_ARGUMENT naming the spec (its first 200
// bytes) and the rule. Reads the scene file (at most kMaxSceneFileBytes).
core::StatusOr<CheckedSource> AdmitRigSpec(const std::string& spec,
                                           const std::vector<std::string>& configured_specs,
                                           const std::vector<std::filesystem::path>& scene_dirs);
// AdmitRigSpec without what it opened.
core::Status CheckRigSpecAllowed(const std::string& spec, const std::vector<std::string>& configured_specs,
                                 const std::vector<std::filesystem::path>& scene_dirs);

}  // namespace sltune::server
