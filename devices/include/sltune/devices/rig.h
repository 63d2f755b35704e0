// The projector-camera rig: the only thing optical SGD may touch. A rig
// projects 1-D patterns (expanded to full projector frames) one after another
// and returns one camera image per pattern, in order. Nothing else: no model,
// no calibration, no hidden truth (the virtual rig's truth lives behind a
// separate evaluation interface, sim/virtual_rig.h, for tests and evaluation).
//
// Capture options. By default a pattern has one value per projector column
// and the frame is constant down each column (what tuning uses); a rig with
// RigDescription::supports_rows also projects patterns along rows (one value
// per projector row, constant along each row), which projector calibration
// needs. A virtual rig may script target poses (RigDescription::scripted_poses):
// CaptureOptions::pose selects one.
//
// State machine, checked at every entry (docs/devices.md draws it):
//
//   Available --Acquire(owner)--> Acquired --Capture()--> Capturing
//       ^                            |  ^                     |
//       +-------Release(owner)-------+  +--- capture ends ----+
//
// Acquire is exclusive: a second owner gets FAILED_PRECONDITION naming the
// holder. Capture needs the owner that acquired the rig; a capture that fails
// returns the rig to Acquired, never leaves it Capturing.
//
// Hooks. The base class enforces the state machine; a rig whose device has a
// notion of holding (a remote agent's lease) implements DoAcquire/DoRelease,
// which run between the state checks and the state change, outside the rig's
// mutex (state() and owner() stay prompt while a hook talks to a device).
// While a hook runs the rig reports Acquired by the new owner, and Capture
// and Release are refused (FAILED_PRECONDITION); a DoAcquire that fails
// leaves the rig Available and Acquire returns its error.
//
// Capture statistics. capture_stats() counts what the base class sees (images
// returned, seconds inside captures); DoCaptureStats adds what only the device
// knows (frames it dropped and re-grabbed, patterns it captured again).
//
// Set-up operations (docs/devices.md, "Set-up frames and exposure"): Show()
// puts a SetupFrame on the projector and leaves it there, Grab() returns one
// camera frame of whatever is shown, Exposure()/SetExposure() read and set
// the camera's exposure. They need the rig Acquired by the caller, like
// Capture, and a rig says in its description whether it can
// (supports_setup_frames, supports_exposure); one that cannot is refused with
// FAILED_PRECONDITION naming it, before the device is touched.
//
// Ownership: rigs are created by CreateRig() and owned through unique_ptr; the
// tuning loop borrows a Rig& for the duration of a session.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/pattern_set.h"
#include "sltune/core/status.h"

namespace sltune::devices {

enum class RigState { kAvailable, kAcquired, kCapturing };
const char* RigStateName(RigState state);

// Which way a 1-D pattern runs across the projector's frame.
enum class PatternAxis {
  kColumns,  // one value per projector column, the frame constant down each column (the default)
  kRows,     // one value per projector row, the frame constant along each row
};
const char* PatternAxisName(PatternAxis axis);  // "columns", "rows"

struct CaptureOptions {
  // kRows: every pattern has projector_rows values (needs supports_rows).
  PatternAxis axis = PatternAxis::kColumns;
  // A scripted target pose of the virtual rig, [0, scripted_poses - 1];
  // -1 = the scene as it stands (every real rig's only choice).
  int pose = -1;
};

struct RigDescription {
  std::string spec;          // what CreateRig was given, e.g. "sim:board"
  std::string kind;          // "sim", "libcamera", "v4l2", "remote", ...
  int projector_columns = 0;  // N: length of every pattern along columns
  int projector_rows = 0;     // rows of a projector frame: length of every pattern along rows
  int camera_width = 0;
  int camera_height = 0;
  int bit_depth = 8;          // camera quantisation, bits per pixel
  bool supports_rows = false;  // captures with PatternAxis::kRows are possible
  int scripted_poses = 0;      // target poses CaptureOptions::pose may name; 0 for every real rig
  bool supports_setup_frames = false;  // Show() and Grab() work (set-up frames, the preview)
  bool supports_exposure = false;      // Exposure() and SetExposure() work
  // The images come from the simulator: a virtual rig, or a remote agent
  // serving one (its RigAgent Describe says is_virtual).
  bool simulated = false;
};

// The camera's exposure, in microseconds: the value now, the range the device
// reports, and how to keep a value (a spec field, a scene-file field).
struct ExposureSetting {
  double value_us = 0;
  double min_us = 0;
  double max_us = 0;
  // What makes the current value the rig's from its start, e.g.
  // "exposure=8000 (a field of the rig spec: libcamera:0?...&exposure=8000)".
  std::string keep;
};

// Counters of a rig's captures since it was created. Deltas of two readings
// (Since) give one session's or one iteration's share.
struct CaptureStats {
  long long frames = 0;   // camera images returned by captures that succeeded (one per pattern)
  long long dropped = 0;  // frames the device received and threw away (stale, torn, a failed attempt's)
  long long retried = 0;  // patterns the device had to capture again (after a dropped frame or a failed attempt)
  long long reconnects = 0;  // times the camera stopped answering and was opened again (hw::Camera)
  double seconds = 0;     // time inside captures, failed ones included
  // Achieved capture rate: frames / seconds, 0 before any capture.
  double rate_hz() const { return seconds > 0 ? static_cast<double>(frames) / seconds : 0.0; }
  // This reading minus an earlier one of the same rig.
  CaptureStats Since(const CaptureStats& earlier) const;
};

// One camera frame: intensities normalised to [0, 1] (raw value / (2^bits - 1)),
// row-major, width x height.
struct CameraImage {
  int width = 0;
  int height = 0;
  int bit_depth = 8;
  std::vector<float> pixels;
};

struct SetupFrame;  // sltune/devices/setup_frame.h

class Rig {
 public:
  virtual ~Rig() = default;
  Rig(const Rig&) = delete;
  Rig& operator=(const Rig&) = delete;

  RigDescription Describe() const;
  RigState state() const;
  // Who holds the rig ("" when available).
  std::string owner() const;

  core::Status Acquire(std::string_view owner);
  core::Status Release(std::string_view owner);
  // Projects patterns.pattern(0), ..., pattern(K-1) in order and returns one
  // image per pattern. Patterns must have projector_columns values
  // (options.axis kColumns) or projector_rows values (kRows), each in [0, 1]
  // (INVALID_ARGUMENT otherwise, naming the axis, the pattern and the value).
  // Rows on a rig without supports_rows: FAILED_PRECONDITION naming the rig;
  // a pose outside [-1, scripted_poses - 1]: INVALID_ARGUMENT. Both are
  // refused before the device is touched. Default options = columns, no pose.
  core::StatusOr<std::vector<CameraImage>> Capture(std::string_view owner, const core::PatternSet& patterns,
                                                   const CaptureOptions& options = {});
  // Counters since creation (any state, any thread).
  CaptureStats capture_stats() const;

  // Set-up (the file comment): the rig Acquired by `owner` (FAILED_PRECONDITION
  // otherwise), and supports_setup_frames / supports_exposure (FAILED_PRECONDITION
  // naming the rig otherwise). Show refuses a frame that fails
  // SetupFrame::Check for this projector (INVALID_ARGUMENT); the frame stays
  // shown until the next Show or Capture. Grab returns a frame exposed after
  // the last Show (a projector-camera rig waits its latency and settle frames)
  // and is not counted in capture_stats(). SetExposure refuses a value that
  // is not in core::kExposureUsRange or outside the range Exposure() reports
  // (INVALID_ARGUMENT naming exposure_us and the range).
  core::Status Show(std::string_view owner, const SetupFrame& frame);
  core::StatusOr<CameraImage> Grab(std::string_view owner);
  core::StatusOr<ExposureSetting> Exposure(std::string_view owner);
  core::Status SetExposure(std::string_view owner, double exposure_us);

 protected:
  Rig() = default;
  virtual RigDescription DoDescribe() const = 0;
  // Called with the rig in Capturing state, validated patterns and options
  // the description allows (rows only when supports_rows, a pose only in
  // [0, scripted_poses - 1]).
  virtual core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                             const CaptureOptions& options) = 0;
  // A device's own refusal of options, checked before the base class's
  // (a remote rig names the agent that lacks a capability). Must not block.
  virtual core::Status DoCheckCaptureOptions(const CaptureOptions& /*options*/) const { return core::Status::Ok(); }
  // Called by Acquire once the checks passed (see "Hooks" above): take the
  // device for `owner`. An error fails the Acquire and leaves the rig Available.
  virtual core::Status DoAcquire(std::string_view /*owner*/) { return core::Status::Ok(); }
  // Called by Release once the checks passed, before the rig is Available:
  // let go of the device. Cannot refuse (a device that cannot be told is the
  // device's problem, e.g. a lease that then expires).
  virtual void DoRelease(std::string_view /*owner*/) {}
  // `counted` is what the base class counted (frames, seconds); a rig adds
  // its device's counters (dropped, retried). Must not block.
  virtual CaptureStats DoCaptureStats(CaptureStats counted) const { return counted; }
  // A device's own refusal of a set-up call, checked first (a remote rig
  // names the agent that lacks the capability); `exposure`: Exposure or
  // SetExposure, else Show or Grab. Must not block.
  virtual core::Status DoCheckSetup(bool /*exposure*/) const { return core::Status::Ok(); }
  // Set-up hooks, called like DoCapture (the rig busy, state Capturing) and
  // only when the description allows them; `frame` passed Check.
  virtual core::Status DoShow(const SetupFrame& frame);
  virtual core::StatusOr<CameraImage> DoGrab();
  virtual core::StatusOr<ExposureSetting> DoExposure();
  // `exposure_us` is within the range DoExposure reported.
  virtual core::Status DoSetExposure(double exposure_us);

 private:
  mutable std::mutex mutex_;
  RigState state_ = RigState::kAvailable;
  std::string owner_;
  // Marks the rig Capturing for `owner`'s set-up call `what` ("show", "grab",
  // ...) after the state checks; Leave() returns it to Acquired.
  core::Status Enter(std::string_view owner, const char* what);
  void Leave();

  bool in_hook_ = false;  // DoAcquire or DoRelease is running
  CaptureStats counted_;  // frames and seconds (under mutex_)
};

class Cancellation;       // sltune/devices/cancellation.h
struct CheckedRigSource;  // sltune/devices/checked_files.h

// Bounds that whoever opens a rig sets on top of the spec's own (the daemon
// opens rigs its clients name: docs/daemon.md, rig_open_timeout_s). The rigs
// that wait for something while opening or capturing (remote: an agent)
// honour them; the others open and capture in bounded time anyway.
struct RigOpenOptions {
  // Longest wait while opening, in seconds (a remote rig's connect_timeout is
  // cut to it); 0 = the spec's own timeouts only.
  double max_wait_s = 0;
  // How messages name that bound, e.g. "the daemon's rig_open_timeout_s".
  std::string max_wait_name = "the opener's limit";
  // Once cancelled, every wait of the rig ends (opening, and for the rig's
  // whole life its leases, captures and back-off pauses) and fails at once,
  // FAILED_PRECONDITION with the reason. Null: never.
  std::shared_ptr<Cancellation> cancellation;
  // The spec's scene file or replay folder as the opener already checked and
  // read or opened it (the daemon's scene_dirs rule): the rig is made from it,
  // never by opening the spec's path again by name. Null: the rig opens what
  // its spec names itself (the CLI, the daemon's configured rigs).
  std::shared_ptr<const CheckedRigSource> checked;
};

// Creates a rig from a spec: the virtual rig, "sim:PRESET" (sim::PresetNames())
// or "sim:PATH.json" (a scene file); a camera with the projector window,
// "v4l2:...", "libcamera:..." or "replay:..." (docs/hardware.md); or a rig that
// sltune-agent serves on another host, "remote:HOST:PORT[?options]"
// (docs/remote-rigs.md). Unknown kinds are refused naming the spec.
core::StatusOr<std::unique_ptr<Rig>> CreateRig(std::string_view spec, const RigOpenOptions& options = {});

}  // namespace sltune::devices
