// A Rig from a Projector and a Camera on this host, for unsynchronised devices
// (an HDMI projector and a free-running camera: the common case).
//
// Set-up (on creation, before the rig is offered to anyone):
//  1. Latency: the projector flashes white/black several times; for each
//     transition the rig counts the camera frames until the camera sees it.
//     The median is the display-to-capture latency in frames (grabs).
//  2. Frame code (unless code_rows = 0): the bottom code_rows projector rows
//     are a margin strip carrying a frame number (code_bits bits, each a pair
//     of cells, one lit and one dark, so that reading a bit needs no
//     threshold). Each cell is lit alone once to find the camera pixels that
//     see it. The strip must fall on a surface the camera sees.
// Capture of each pattern: show it (with its frame number in the strip), let
// `latency + settle` frames pass, grab, read the frame number; a frame showing
// an earlier number (stale) or no readable number (torn, mid-transition) is
// dropped and the next frame grabbed, up to `retries` per pattern. Without a
// frame code only the latency and settle frames protect the order. A camera
// that throws frames away itself (a GenICam camera's incomplete or untriggered
// buffers, CameraFrame::discarded) has them counted as dropped, and the
// pattern as retried. A triggered camera (GenICam trigger=software) makes
// each grab one frame it triggered after the pattern was shown: the latency
// then counts triggered frames.
// Row patterns (CaptureOptions::axis kRows, supports_rows when the projector
// can_show_rows()): one value per projector row above the strip, drawn across
// the same centred columns as column patterns; the rest of the capture alike.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "sltune/core/status.h"
#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/projector.h"
#include "sltune/devices/rig.h"

namespace sltune::devices::hw {

struct ProjectorCameraRigOptions {
  std::string spec;         // reported by Describe()
  std::string kind = "hw";  // reported by Describe(): "libcamera", "v4l2", ...
  int columns = 0;          // N, pattern length; 0 = the projector's width. Centred, 1:1, rest black.
  int code_rows = 16;       // rows of the frame-code strip at the projector's bottom (0 = no code), [0, height/4]
  int code_bits = 8;        // frame number bits, [2, 16]; the number wraps modulo 2^code_bits
  int settle_frames = 1;    // extra frames waited after the latency, [0, 30]
  int retries = 8;          // dropped frames tolerated per pattern before the capture fails, [0, 100]
  int latency_frames = -1;  // -1 = measure at set-up; otherwise trusted, [0, 60]
  int max_latency_frames = 30;  // set-up fails if a flash takes longer to appear, [1, 120]
  int flashes = 5;          // latency measurements (transitions) at set-up: odd, [1, 15]
  double min_contrast = 0.02;   // mean white - black (of [0, 1]) the camera must see at set-up
  std::string record_folder;    // "" = off; else every accepted frame is written there as a 16-bit PNG
  core::Status Check() const;
};

// What the rig measured at set-up and counted since (the session timings report it).
struct ProjectorCameraRigStats {
  int latency_frames = 0;      // measured (or given) display-to-capture latency
  double black_level = 0;      // mean camera value of a black frame at set-up, [0, 1]
  double white_level = 0;      // ... of a white frame
  int code_pixels = 0;         // camera pixels reading the frame code (0 = no code)
  long long patterns = 0;      // patterns captured (accepted frames)
  long long frames_shown = 0;
  long long frames_grabbed = 0;  // all grabs, waits included
  long long frames_waited = 0;   // latency + settle grabs discarded by design
  long long stale_frames = 0;    // dropped: showed an earlier frame number
  long long unreadable_frames = 0;  // dropped: no readable frame number
  // Dropped by the camera itself (CameraFrame::discarded: incomplete, timed
  // out, not the frame it triggered), in captures; set-up's are not counted.
  long long camera_discarded_frames = 0;
  long long dropped_frames = 0;  // stale + unreadable + camera_discarded
  long long retried_patterns = 0;  // patterns that needed at least one more grab
  long long camera_reconnects = 0;  // CameraFrame::reconnects, in captures and set-up alike
  double capture_seconds = 0;    // time inside captures
  double capture_rate_hz = 0;    // patterns / capture_seconds: the achieved rate
  double camera_rate_hz = 0;     // frames_grabbed / capture_seconds
  std::uint64_t last_sequence = 0;   // the camera's frame id of the last frame grabbed
  std::int64_t last_timestamp_ns = 0;  // ... and its timestamp (the camera's clock; 0 = unknown)
  std::string ToString() const;
};

// Sets the rig up (latency, frame-code cells): fails with the reason when the
// camera does not see the projector. Takes ownership of both devices; the
// camera must be configured (Configure() done) and not started: the rig
// starts it and keeps it streaming for its lifetime, so that the latency it
// measured stays the latency of every capture.
core::StatusOr<std::unique_ptr<Rig>> CreateProjectorCameraRig(std::unique_ptr<Projector> projector,
                                                              std::unique_ptr<Camera> camera,
                                                              const ProjectorCameraRigOptions& options);

// The counters of a projector-camera rig (FAILED_PRECONDITION for other rigs).
core::StatusOr<ProjectorCameraRigStats> ProjectorCameraRigStatsOf(const Rig& rig);

}  // namespace sltune::devices::hw
