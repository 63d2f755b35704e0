#include "rig_access.h"

#include <sys/stat.h>

#include <algorithm>
#include <string_view>
#include <system_error>

#include "shown.h"
#include "sltune/devices/sim/scene.h"

namespace sltune::server {
namespace {

namespace fs = std::filesystem;

// `inner` lies strictly inside `dir` (both canonical).
bool IsInside(const fs::path& inner, const fs::path& dir) {
  auto d = dir.begin(), i = inner.begin();
  for (; d != dir.end(); ++d, ++i)
    if (i == inner.end() || *i != *d) return false;
  return i != inner.end();
}

// v4l2:/PATH names a device node: it must be a character device (stat, which
// never blocks, unlike opening a FIFO). The refusal reads the same whether
// the path exists or not. v4l2:N (an index) names no path.
core::Status CheckV4l2Device(const std::string& spec) {
  const std::string device = spec.substr(5, spec.find('?') == std::string::npos ? std::string::npos : spec.find('?') - 5);
  if (device.empty() || device.front() != '/') return core::Status::Ok();
  struct stat info {};
  if (::stat(device.c_str(), &info) == 0 && S_ISCHR(info.st_mode)) return core::Status::Ok();
  return core::InvalidArgument(RigPrefix(spec) +
                               "a V4L2 camera is a character device such as /dev/video0, and this path names "
                               "none the daemon can use");
}

// remote:...?token_file=PATH&ca=PATH names files on the daemon host: only a
// configured spec may (a client's would make the daemon read any file).
core::Status CheckRemoteFileOptions(const std::string& spec) {
  const std::size_t query = spec.find('?');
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

core::Status CheckRigSpecAllowed(const std::string& spec, const std::vector<std::string>& configured_specs,
                                 const std::vector<fs::path>& scene_dirs) {
  if (std::find(configured_specs.begin(), configured_specs.end(), spec) != configured_specs.end())
    return core::Status::Ok();
  if (spec.rfind("v4l2:", 0) == 0) return CheckV4l2Device(spec);
  if (spec.rfind("remote:", 0) == 0) return CheckRemoteFileOptions(spec);
  const bool is_sim = spec.rfind("sim:", 0) == 0, is_replay = spec.rfind("replay:", 0) == 0;
  if (!is_sim && !is_replay) return core::Status::Ok();  // a device, or a kind the factory refuses
  const std::string path_text = spec.substr(spec.find(':') + 1);
  if (is_sim) {
    const std::vector<std::string> presets = devices::sim::PresetNames();
    if (std::find(presets.begin(), presets.end(), path_text) != presets.end()) return core::Status::Ok();
  }
  const std::string refusal =
      RigPrefix(spec) + "the daemon opens " + (is_sim ? "scene files" : "replay folders") +
      " only by an absolute path inside one of its scene_dirs (" + std::to_string(scene_dirs.size()) +
      " configured), or when the spec is one of its configured rigs (docs/daemon.md, \"What a client may name\")" +
      (is_sim ? "; presets: " + devices::sim::PresetNameList() : "");
  const fs::path path(path_text);
  if (!path.is_absolute() || scene_dirs.empty()) return core::InvalidArgument(refusal);
  std::error_code error;
  const fs::path canonical = fs::weakly_canonical(path, error);
  if (error) return core::InvalidArgument(refusal);
  for (const fs::path& dir : scene_dirs) {
    const fs::path canonical_dir = fs::weakly_canonical(dir, error);
    if (error || !IsInside(canonical, canonical_dir)) continue;
    // Inside a folder the daemon serves: saying what is wrong reveals nothing more.
    const fs::file_status status = fs::status(canonical, error);
    if (is_sim) {
      if (!fs::is_regular_file(status))
        return core::InvalidArgument(RigPrefix(spec) + "no such scene file (a regular file) in the scene_dirs");
      const std::uintmax_t size = fs::file_size(canonical, error);
      if (error || size > kMaxSceneFileBytes)
        return core::InvalidArgument(RigPrefix(spec) + "a scene file holds at most " +
                                     std::to_string(kMaxSceneFileBytes >> 20) + " MiB");
    } else if (!fs::is_directory(status)) {
      return core::InvalidArgument(RigPrefix(spec) + "no such replay folder in the scene_dirs");
    }
    return core::Status::Ok();
  }
  return core::InvalidArgument(refusal);
}

}  // namespace sltune::server
