#include "rig_access.h"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <optional>
#include <string_view>

#include "shown.h"
#include "sltune/core/closest_name.h"
#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/rig_spec.h"
#include "sltune/devices/sim/scene.h"
#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::server {
namespace {

namespace fs = std::filesystem;

// v4l2:/PATH names a device node: it must be a character device (stat, which
// never blocks, unlike opening a FIFO). The refusal reads the same whether
// the path exists or not, and as v4l2:N's when no such camera is there
// (devices::hw::NoV4l2CameraAt): NOT_FOUND. v4l2:N (an index) names no path.
core::Status CheckV4l2Device(const std::string& spec) {
  const std::string device = spec.substr(5, spec.find('?') == std::string::npos ? std::string::npos : spec.find('?') - 5);
  if (device.empty() || device.front() != '/') return core::Status::Ok();
  struct stat info {};
  if (::stat(device.c_str(), &info) == 0 && S_ISCHR(info.st_mode)) return core::Status::Ok();
  return core::NotFound(RigPrefix(spec) + devices::hw::NoV4l2CameraAt(core::ShownBare(device, core::kMaxShownRigSpecBytes)));
}

// remote:...?token_file=PATH&ca=PATH names files on the daemon host, and
// remote:unix:PATH (or gRPC's unix-abstract:NAME) a socket there: only a
// configured spec may (a client's would make the daemon read any file, or
// dial any local socket and tell a gRPC server apart by the answer).
core::Status CheckRemoteFileOptions(const std::string& spec) {
  const std::size_t query = spec.find('?');
  std::string target = spec.substr(7, query == std::string::npos ? std::string::npos : query - 7);
  std::transform(target.begin(), target.end(), target.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (target.starts_with("unix:") || target.starts_with("unix-abstract:"))
    return core::InvalidArgument(
        RigPrefix(spec) +
        "a unix socket is on the daemon host, which only a configured rig may name (list "
        "the spec in the daemon's rigs or exclusive_rigs; docs/daemon.md, \"What a client "
        "may name\")");
  if (query == std::string::npos) return core::Status::Ok();
  for (std::size_t start = query + 1; start <= spec.size();) {
    const std::size_t end = std::min(spec.find('&', start), spec.size());
    const std::string item = spec.substr(start, end - start);
    const std::string key = item.substr(0, item.find('='));
    if (key == "token_file" || key == "ca")
      return core::InvalidArgument(RigPrefix(spec) + key +
                                   "= names a file on the daemon host, which only a configured rig may (list the spec "
                                   "in the daemon's rigs or exclusive_rigs; docs/daemon.md, \"What a client may name\")");
    start = end + 1;
  }
  return core::Status::Ok();
}

}  // namespace

core::StatusOr<CheckedSource> AdmitRigSpec(const std::string& spec,
                                           const std::vector<std::string>& configured_specs,
                                           const std::vector<fs::path>& scene_dirs) {
  if (std::find(configured_specs.begin(), configured_specs.end(), spec) != configured_specs.end())
    return CheckedSource();
  if (spec.rfind("v4l2:", 0) == 0) {
    SLTUNE_RETURN_IF_ERROR(CheckV4l2Device(spec));
    return CheckedSource();
  }
  if (spec.rfind("remote:", 0) == 0) {
    SLTUNE_RETURN_IF_ERROR(CheckRemoteFileOptions(spec));
    return CheckedSource();
  }
  const bool is_sim = spec.rfind("sim:", 0) == 0, is_replay = spec.rfind("replay:", 0) == 0;
  if (!is_sim && !is_replay) return CheckedSource();  // a device, or a kind the factory refuses
  std::string path_text = spec.substr(spec.find(':') + 1);
  if (is_sim) {
    // sim:SCENE?rate_hz=R: the scene is what comes before the options, as the
    // factory reads it (one parser).
    auto parsed = devices::sim::ParseSimSpec(spec);
    if (!parsed.ok()) return parsed.status();
    path_text = parsed->scene;
    const std::vector<std::string> presets = devices::sim::PresetNames();
    if (std::find(presets.begin(), presets.end(), path_text) != presets.end())
      return CheckedSource();
    // A word of a preset's letters, not a path: a preset misspelt ("sim:bord"),
    // which is unknown rather than a file the daemon may not open.
    const bool word = !path_text.empty() && path_text.size() <= 64 &&
                      std::all_of(path_text.begin(), path_text.end(), [](unsigned char c) {
                        return std::isalnum(c) || c == '_' || c == '-';
                      });
    if (word) {
      const std::optional<std::string> closest = core::ClosestName(path_text, presets);
      return core::NotFound(RigPrefix(spec) + "no such preset" +
                            (closest ? " (did you mean sim:" + *closest + "?)" : std::string()) +
                            "; presets: " + devices::sim::PresetNameList() +
                            "; a scene file is named by its absolute path inside one of the daemon's scene_dirs");
    }
  } else {
    // replay:FOLDER?columns=...: the folder is what comes before the options,
    // as the factory reads it (one parser).
    auto parsed = devices::hw::ParseHardwareRigSpec(spec);
    if (!parsed.ok()) return parsed.status();  // INVALID_ARGUMENT, the spec shown cut
    path_text = parsed->source;
  }
  const std::string refusal =
      RigPrefix(spec) + "the daemon opens " + (is_sim ? "scene files" : "replay folders") +
      " only by an absolute path inside one of its scene_dirs (" + std::to_string(scene_dirs.size()) +
      " configured), or when the spec is one of its configured rigs (docs/daemon.md, \"What a client may name\")" +
      (is_sim ? "; presets: " + devices::sim::PresetNameList() : "");
  const fs::path path(path_text);
  if (!path.is_absolute() || scene_dirs.empty()) return core::InvalidArgument(refusal);
  auto folders = std::make_shared<const devices::ServedFolders>(scene_dirs);
  auto source = std::make_shared<devices::CheckedRigSource>();
  devices::CheckedFile found =
      is_sim ? folders->ReadFile(path, kMaxSceneFileBytes) : folders->OpenFolder(path);
  // Inside a folder the daemon serves, saying what is wrong reveals nothing more.
  switch (found.result) {
    case devices::CheckedResult::kOk:
      break;
    case devices::CheckedResult::kOutside:
      return core::InvalidArgument(refusal);
    case devices::CheckedResult::kTooLarge:
      return core::InvalidArgument(RigPrefix(spec) + "a scene file holds at most " +
                                   std::to_string(kMaxSceneFileBytes >> 20) + " MiB");
    case devices::CheckedResult::kMissing:
    case devices::CheckedResult::kWrongKind:
      return core::InvalidArgument(RigPrefix(spec) +
                                   (is_sim ? "no such scene file (a regular file) in the scene_dirs"
                                           : "no such replay folder in the scene_dirs"));
  }
  if (is_sim) {
    source->scene_text = std::move(found.bytes);
    source->scene_folder = found.path.parent_path().string();
    source->folders = std::move(folders);
  } else {
    source->replay_folder = std::move(found.fd);
  }
  return CheckedSource(std::move(source));
}

core::Status CheckRigSpecAllowed(const std::string& spec,
                                 const std::vector<std::string>& configured_specs,
                                 const std::vector<fs::path>& scene_dirs) {
  return AdmitRigSpec(spec, configured_specs, scene_dirs).status();
}

}  // namespace sltune::server
