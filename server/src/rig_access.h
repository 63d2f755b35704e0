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
// regular file there is refused without being opened). The refusal is the same whether or not the path
// exists and never shows the configured folders.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "sltune/core/status.h"

namespace sltune::server {

inline constexpr std::uintmax_t kMaxSceneFileBytes = 16u << 20;  // 16 MiB

// OK, or INVALID_ARGUMENT naming the spec (its first 200 bytes) and the rule.
core::Status CheckRigSpecAllowed(const std::string& spec, const std::vector<std::string>& configured_specs,
                                 const std::vector<std::filesystem::path>& scene_dirs);

}  // namespace sltune::server
