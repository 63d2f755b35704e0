// The cameras on this host a rig spec can name: GenICam (Aravis discovery),
// V4L2 (/dev/video*) and libcamera, each with the spec prefix that opens it
// (`sltune rigs --discover`, the ListRigs RPC's discover_cameras).
#pragma once

#include <string>
#include <vector>

namespace sltune::devices::hw {

struct DiscoveredCamera {
  std::string kind;         // "genicam", "v4l2", "libcamera": the spec's KIND
  std::string id;           // what follows "KIND:" in a rig spec
  std::string description;  // vendor, model, address, as the backend reports them
};

struct CameraDiscovery {
  std::vector<DiscoveredCamera> cameras;
  // Backends that could not look: off in this build, or failing (named).
  std::vector<std::string> notes;
};

// Blocks for GenICam discovery (about a second on GigE Vision): call it off
// any thread that must stay responsive.
CameraDiscovery DiscoverCameras();

}  // namespace sltune::devices::hw
