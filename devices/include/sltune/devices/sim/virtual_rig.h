// The virtual rig: a projector-camera simulator behind the ordinary Rig
// interface (docs/virtual-rig.md describes what it models and the scene-file
// format field by field). The scene model and its parser are in scene.h.
//
// Two faces:
//  - the black box: CreateVirtualRig() returns a Rig that can only project
//    patterns and capture images, like real hardware;
//  - the evaluation interface: TruthOf() returns the simulator's own true
//    correspondence, validity mask and depth. Only tests and evaluation code
//    may call it, never the optimiser.
//
// Coordinates: the camera frame is the world frame (OpenCV convention: x right,
// y down, z forward), lengths in metres, angles in degrees, image coordinates
// in pixels with pixel (0, 0)'s centre at (0, 0); projector column n's centre
// is at sub-column coordinate n.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/limits.h"
#include "sltune/core/status.h"
#include "sltune/devices/cancellation.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/scene.h"

namespace sltune::devices::sim {

// The evaluation interface: the simulator's own truth, for tests and
// evaluation code only, never the optimiser. Row-major width x height.
struct SimTruth {
  int width = 0, height = 0;
  // Sub-column projector coordinate of the surface point each pixel sees
  // (projector column units, [0, N-1]), NaN where no surface or the point is
  // outside the projector's frame.
  std::vector<float> column;
  // Its sub-row projector coordinate (row r's centre at r; in [-0.5, rows -
  // 0.5]), NaN where column is: what a capture along rows (PatternAxis::kRows)
  // encodes.
  std::vector<float> row;
  // 1 = a surface is seen AND lit by the projector (inside its frame, facing
  // it, not in shadow); 0 otherwise.
  std::vector<std::uint8_t> valid;
  // Camera-frame z of the surface point (m), NaN where no surface.
  std::vector<float> depth;
};

// The truth of the scene at scripted pose `pose` (-1 = the scene as
// written; INVALID_ARGUMENT outside [-1, scripted_poses - 1]). A pose's
// static frame is made on its first use (a capture or this call) and kept.
// FAILED_PRECONDITION for a rig that is not a virtual rig.
core::StatusOr<SimTruth> TruthOf(const Rig& rig, int pose = -1);
// The scene a virtual rig renders (FAILED_PRECONDITION for other rigs).
core::StatusOr<Scene> SceneOf(const Rig& rig);

// How the rig runs, beside what it renders (the scene).
struct VirtualRigOptions {
  // > 0: the camera's frame rate (Hz, kSimRateHzRange): a capture of F frames
  // takes at least F / rate_hz seconds, rendering inside that time and the
  // rest waited, as a real rig's camera would take them; 0 = as fast as it
  // renders. Lets a benchmark measure what a session's compute costs a real
  // rig (issue 31).
  double rate_hz = 0;
  // Ends those waits (the capture fails, FAILED_PRECONDITION with the reason).
  std::shared_ptr<Cancellation> cancellation;
};
inline constexpr core::RealRange kSimRateHzRange{0.1, 1000};

// A virtual rig's spec, "sim:SCENE[?rate_hz=R]": SCENE a preset name or the
// path of a scene JSON file (the options follow its last '?'). The one parser
// of it (the factory and the daemon's scene_dirs rule both call it).
// INVALID_ARGUMENT names the field and its range, showing a short prefix.
struct SimSpec {
  std::string scene;
  double rate_hz = 0;
};
core::StatusOr<SimSpec> ParseSimSpec(std::string_view spec);

// Builds the rig: loads meshes, casts every camera ray and caches everything
// static, so a capture pays only for radiometry and noise. `spec` goes into
// RigDescription::spec ("" = "sim:" + scene.name).
core::StatusOr<std::unique_ptr<Rig>> CreateVirtualRig(const Scene& scene, std::string spec = "",
                                                      const VirtualRigOptions& options = {});
// A preset name (PresetNames()) or the path of a scene JSON file; `spec` as
// above ("" = "sim:" + what).
core::StatusOr<std::unique_ptr<Rig>> CreateVirtualRig(std::string_view what, const VirtualRigOptions& options = {},
                                                      std::string spec = "");

}  // namespace sltune::devices::sim
