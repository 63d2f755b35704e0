// Cameras of a hardware rig (issue 6): a small abstract interface with one
// factory per backend. Every backend returns frames the same way: luminance,
// normalised to [0, 1] by the bit depth the camera delivers (raw value /
// (2^bits - 1)), row-major, with the camera's frame sequence number and
// timestamp.
//
// Life cycle: OpenXxxCamera() finds and opens the device (an error names what
// was looked for and what was found; never a crash), Configure() once, then
// Start(), Grab() as often as needed, Stop(). Configure() may be called again
// after Stop(). A camera is used from one thread at a time.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/devices/checked_files.h"
#include "sltune/devices/rig.h"

namespace sltune::devices::hw {

struct CameraSettings {
  int width = 0;              // 0 = the camera's default (or the only size it has)
  int height = 0;
  std::string pixel_format;   // FOURCC / libcamera name ("GREY", "YUYV", "R10", "SBGGR10"); "" = prefer raw/mono/Y
  double exposure_us = 0;     // > 0: manual exposure, microseconds (auto-exposure off); 0 = leave the camera's
  double gain = 0;            // > 0: manual analogue gain (1 = unity); 0 = leave the camera's
};

// What Configure() achieved (the camera may round a request).
struct CameraFormat {
  int width = 0;
  int height = 0;
  int bit_depth = 8;          // of the luminance values delivered
  std::string pixel_format;   // what the device streams
  // Settings the device would not take (e.g. "AeEnable: not supported"), for CheckRig and the docs.
  std::vector<std::string> notes;
};

struct CameraFrame {
  CameraImage image;            // luminance in [0, 1], image.bit_depth bits
  std::uint64_t sequence = 0;   // the device's frame counter (gaps = frames the device dropped)
  std::int64_t timestamp_ns = 0;  // the device's capture time (monotonic where the device says so), 0 = unknown
  // Frames the camera received and threw away to deliver this one (incomplete,
  // timed out, or not the frame it asked for); the rig counts them as dropped.
  int discarded = 0;
  // Times the camera was opened again to deliver this frame (it had stopped
  // answering: GenicamOptions::reconnect_s); the rig counts them.
  int reconnects = 0;
};

// A setting the device reports at run time: the value now and its range.
struct CameraControlRange {
  double value = 0;
  double min = 0;
  double max = 0;
};

class Camera {
 public:
  virtual ~Camera() = default;
  Camera(const Camera&) = delete;
  Camera& operator=(const Camera&) = delete;

  // "libcamera:<id>", "v4l2:/dev/video0", "replay:<folder>", "screen:..."
  virtual std::string name() const = 0;
  virtual core::Status Configure(const CameraSettings& settings) = 0;
  virtual CameraFormat format() const = 0;  // valid after Configure()
  virtual core::Status Start() = 0;
  // The next frame the device delivers (blocks until there is one).
  virtual core::StatusOr<CameraFrame> Grab() = 0;
  virtual core::Status Stop() = 0;
  // Exposure at run time (the rig's exposure assistant), in microseconds: the
  // value now and the range the device reports. A camera that cannot say:
  // FAILED_PRECONDITION naming it (the default).
  virtual core::StatusOr<CameraControlRange> exposure_us() const {
    return core::FailedPrecondition("camera " + name() + " does not report its exposure");
  }
  // Sets the exposure (auto exposure off), streaming or not; the next frame
  // grabbed after it returns was exposed with it. Outside the range the device
  // reports, or not finite: INVALID_ARGUMENT naming the value and the range.
  virtual core::Status SetExposureUs(double /*exposure_us*/) {
    return core::FailedPrecondition("camera " + name() + " cannot set its exposure at run time");
  }

 protected:
  Camera() = default;
};

// libcamera (Debian's 0.0.3). `id` is a camera id as libcamera lists it, or
// an index ("0", "1") into that list. The process's one CameraManager is
// started on first use and kept for the life of the process.
core::StatusOr<std::unique_ptr<Camera>> OpenLibcameraCamera(const std::string& id);
// The ids of the cameras libcamera sees (empty without cameras).
core::StatusOr<std::vector<std::string>> ListLibcameraCameras();

// GenICam cameras (GigE Vision, USB3 Vision) through Aravis 0.8
// (docs/hardware.md, "GenICam cameras"). How frames are taken:
//  - kSoftware: each Grab() drains what the stream holds, executes
//    TriggerSoftware and returns the buffer of the next frame id; a buffer
//    with another id is never returned.
//  - kHardware: TriggerSource = `trigger_line` (e.g. the projector's trigger
//    out wired to Line1), TriggerActivation RisingEdge; Grab() returns the
//    next complete frame (the rig's latency and frame code order them).
//  - kFree: free-running; Grab() returns the next complete frame.
// An incomplete buffer (lost GVSP packets), a frame later than
// `frame_timeout_ms` or an unexpected frame id is discarded and, triggered,
// the trigger fired again, at most `max_discards` times per Grab(); they are
// counted in CameraFrame::discarded. A camera that stops answering (control
// lost, a GVCP command fails) makes Grab() fail with FAILED_PRECONDITION naming it.
struct GenicamOptions {
  enum class Trigger { kSoftware, kHardware, kFree };
  Trigger trigger = Trigger::kSoftware;
  std::string trigger_line = "Line1";  // kHardware: the TriggerSource entry
  // In the camera's own units, checked against the range it reports; unset = leave it.
  // (CameraSettings::gain is a linear factor, which GenICam's Gain, in dB, is not.)
  std::optional<double> gain;         // Gain, or GainRaw on cameras that have only that
  std::optional<double> black_level;  // BlackLevel, or BlackLevelRaw
  int packet_size = 0;         // GigE Vision: GVSP packet bytes, [576, 16384]; 0 = negotiated with the camera
  bool packet_resend = true;   // GigE Vision: ask the camera to resend lost packets
  int frame_timeout_ms = 2000;  // a frame not complete this long after it was asked for is timed out, [10, 60000]
  int max_discards = 8;         // discarded frames tolerated per Grab() before it fails, [0, 100]
  // A camera that stops answering is opened again by its id (and configured
  // as before) for up to this many seconds, with back-off, before Grab()
  // fails; the grab is then done again. [0, 3600]; 0 = fail at once.
  double reconnect_s = 30;
  // Ends the reconnect's waits (the daemon's shutdown); null = never.
  std::shared_ptr<Cancellation> cancellation;
  core::Status Check() const;
};
// "software", "hardware:LineN", "free" (what the rig spec's trigger= holds).
std::string GenicamTriggerName(const GenicamOptions& options);

// `id` is a device id as arv-tool-0.8 lists it ("Aravis-Fake-SERIAL",
// "Basler-21234567"), or a camera's serial number, MAC or IP address as
// discovery reports them; an IPv4 address also reaches a camera that
// discovery does not (another subnet). Opening takes the camera's control
// channel (GigE Vision): a camera another application controls is refused.
core::StatusOr<std::unique_ptr<Camera>> OpenGenicamCamera(const std::string& id, const GenicamOptions& options = {});

struct GenicamDeviceInfo {
  std::string id;        // what OpenGenicamCamera takes
  std::string vendor, model, serial;
  std::string physical_id;  // the MAC address (GigE Vision) or the USB device
  std::string address;   // IP address (GigE Vision) or USB path
  std::string protocol;  // "GigEVision", "USB3Vision"
};
// The GenICam cameras Aravis discovers now (GigE Vision discovery waits about
// a second for answers).
core::StatusOr<std::vector<GenicamDeviceInfo>> ListGenicamCameras();

// A V4L2 device (webcams, HDMI capture dongles) through OpenCV's VideoCapture.
// `device` is a path ("/dev/video0") or an index ("0").
core::StatusOr<std::unique_ptr<Camera>> OpenV4l2Camera(const std::string& device);
// The /dev/video* nodes present.
std::vector<std::string> ListV4l2Devices();
// The one refusal of a V4L2 camera that is not there, whichever form named it
// (v4l2:0 or v4l2:/dev/video0; the daemon's check of a path, server/src/rig_access.cc):
// "v4l2: no camera at '<path>' (a V4L2 camera is a character device such as
// /dev/video0; found: ...)". `path` is shown as given: bound it first.
std::string NoV4l2CameraAt(const std::string& path);

// A folder of PNG images (8- or 16-bit, grey or colour -> luminance), one
// frame per file, in file-name order. `bit_depth` 0 = the file's (8 or 16);
// e.g. 10 or 12 for 16-bit files holding a sensor's raw values. With `loop`
// the sequence starts again after the last file; otherwise Grab() after the
// last one is OUT_OF_RANGE.
struct ReplayOptions {
  int bit_depth = 0;
  bool loop = false;
};
core::StatusOr<std::unique_ptr<Camera>> OpenReplayCamera(const std::string& folder, const ReplayOptions& options = {});
// The same from the folder already opened (O_RDONLY | O_DIRECTORY) at
// `folder_fd`: listed and read through it, never by name; `folder` names it
// in messages.
core::StatusOr<std::unique_ptr<Camera>> OpenReplayCameraAt(UniqueFd folder_fd,
                                                           const std::string& folder,
                                                           const ReplayOptions& options = {});
// The PNG regular files (not symlinks) a replay camera would read, in order.
core::StatusOr<std::vector<std::string>> ListReplayImages(const std::string& folder);

}  // namespace sltune::devices::hw
