// GenICam cameras through Aravis 0.8 (Debian's libaravis-dev): GigE Vision
// and USB3 Vision. One stream of a luminance-giving pixel format, the
// camera's auto features and gamma off, exposure / gain / black level from
// the options, and frames taken by software trigger, hardware trigger or
// free-running (sltune/devices/hw/camera.h).
//
// Software trigger and frame ids. The camera makes one frame per trigger and
// numbers its frames; the camera object counts the triggers it fired whose
// frame it has not yet seen (pending_). A frame whose id is that many past
// the last id seen is the one the last trigger asked for and is returned;
// an earlier id (a frame of an earlier trigger, still in flight) is dropped;
// a later one (the camera made frames nobody asked for) is dropped and the
// count starts again from it. After a timeout the count is unknown: the
// next complete frame after a trigger fired in this Grab() is taken (every
// such trigger came after the pattern was shown).
//
// A camera that stops answering (Gone) is opened again by its id, configured
// with the settings and exposure it had, and the grab done again, for up to
// GenicamOptions::reconnect_s (Reconnect). The pattern is still on the
// projector, so the new frame shows it.
#include <arv.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "genicam_features.h"
#include "sltune/core/format_number.h"
#include "sltune/core/shown.h"
#include "sltune/devices/cancellation.h"
#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/raw_formats.h"

namespace sltune::devices::hw {

namespace {

using genicam::Features;
using genicam::GPtr;
using genicam::JoinOrNone;
using genicam::TakeError;
using Clock = std::chrono::steady_clock;

// GenICam (PFNC) pixel formats sltune turns into luminance, in its order of
// preference, with the raw_formats.h name of the same layout.
struct PfncFormat {
  const char* pfnc;
  const char* layout;
  int bits;      // of the luminance
  bool packed;   // a row must hold a whole number of bytes
};
constexpr PfncFormat kPfncFormats[] = {
    {"Mono12", "R12", 12, false},         {"Mono12p", "Mono12p", 12, true},     {"Mono10", "R10", 10, false},
    {"Mono10p", "Mono10p", 10, true},     {"Mono16", "Mono16", 16, false},      {"Mono8", "R8", 8, false},
    {"BayerRG12", "SRGGB12", 12, false},  {"BayerGR12", "SGRBG12", 12, false},  {"BayerGB12", "SGBRG12", 12, false},
    {"BayerBG12", "SBGGR12", 12, false},  {"BayerRG10", "SRGGB10", 10, false},  {"BayerGR10", "SGRBG10", 10, false},
    {"BayerGB10", "SGBRG10", 10, false},  {"BayerBG10", "SBGGR10", 10, false},  {"BayerRG16", "SRGGB16", 16, false},
    {"BayerGR16", "SGRBG16", 16, false},  {"BayerGB16", "SGBRG16", 16, false},  {"BayerBG16", "SBGGR16", 16, false},
    {"BayerRG8", "SRGGB8", 8, false},     {"BayerGR8", "SGRBG8", 8, false},     {"BayerGB8", "SGBRG8", 8, false},
    {"BayerBG8", "SBGGR8", 8, false},
};

const PfncFormat* FindPfnc(const std::string& name) {
  for (const PfncFormat& format : kPfncFormats)
    if (name == format.pfnc) return &format;
  return nullptr;
}

std::string PfncNames() {
  std::vector<std::string> names;
  for (const PfncFormat& format : kPfncFormats) names.emplace_back(format.pfnc);
  return JoinOrNone(names);
}

// Aravis's device list is process-wide; the strings it hands out live until
// the next update, so listing and reading them is one step under this lock.
std::mutex& DiscoveryMutex() {
  static std::mutex mutex;
  return mutex;
}

constexpr int kStreamBuffers = 8;

// Frame ids: GigE Vision 1.x numbers frames with 16 bits, 1..65535 (0 is
// invalid, so the cycle is 65535 long); GigE Vision 2 and USB3 Vision with
// 64. The signed distance from `from` to `to` (negative: `to` is older).
std::int64_t FrameIdDistance(std::uint64_t from, std::uint64_t to) {
  if (from <= 0xFFFF && to <= 0xFFFF) {
    std::int64_t d = (static_cast<std::int64_t>(to) - static_cast<std::int64_t>(from)) % 65535;
    if (d < 0) d += 65535;
    return d > 32767 ? d - 65535 : d;
  }
  return static_cast<std::int64_t>(to - from);
}

// An IP address (a camera reached directly, not through discovery).
bool IsAddress(const std::string& id) {
  GInetAddress* literal = g_inet_address_new_from_string(id.c_str());
  if (literal == nullptr) return false;
  g_object_unref(literal);
  return true;
}

// The camera `device_id` names (as discovery lists it, or an address), with
// its control channel: one another application controls is refused.
core::StatusOr<GPtr<ArvCamera>> OpenArvCamera(const std::string& device_id, const std::string& shown) {
  GError* error = nullptr;
  GPtr<ArvCamera> camera(arv_camera_new(device_id.c_str(), &error));
  if (camera == nullptr) return core::NotFound("genicam: cannot open camera " + shown + ": " + TakeError(error));
  ArvDevice* device = arv_camera_get_device(camera.get());
  if (ARV_IS_GV_DEVICE(device) && !arv_gv_device_is_controller(ARV_GV_DEVICE(device)))
    return core::FailedPrecondition("genicam: camera " + shown +
                                    " is controlled by another application (close it, or wait for its heartbeat "
                                    "to time out)");
  return camera;
}

class GenicamCamera final : public Camera {
 public:
  GenicamCamera(GPtr<ArvCamera> camera, std::string id, GenicamOptions options) :
      id_(std::move(id)), options_(std::move(options)), features_(nullptr, "genicam:" + id_) {
    Attach(std::move(camera));
  }

  ~GenicamCamera() override {
    (void)Stop();
    Detach();
  }

  std::string name() const override { return features_.who(); }

  core::Status Configure(const CameraSettings& settings) override {
    if (running_) return core::FailedPrecondition(name() + ": stop the camera before configuring it");
    if (!camera_) return core::FailedPrecondition(lost_);
    settings_ = settings;
    configured_ = false;
    format_ = CameraFormat{};
    if (settings.gain > 0)
      return core::InvalidArgument(name() + ": a linear gain does not map onto GenICam's Gain (dB on most "
                                            "cameras): set GenicamOptions::gain (the spec's gain=) in the camera's units");
    SLTUNE_RETURN_IF_ERROR(ChooseFormat(settings.pixel_format));
    SLTUNE_RETURN_IF_ERROR(SetSize(settings.width, settings.height));
    SLTUNE_RETURN_IF_ERROR(AutomaticsOff());
    exposure_feature_ = features_.FirstOf({"ExposureTime", "ExposureTimeAbs"});
    if (settings.exposure_us > 0) {
      auto set = features_.SetNumber({"ExposureTime", "ExposureTimeAbs"}, settings.exposure_us, "exposure");
      if (!set.ok()) return set.status();
      format_.notes.push_back(*set + " " + core::FormatNumber(settings.exposure_us) + " us");
    }
    if (options_.gain) {
      auto set = features_.SetNumber({"Gain", "GainRaw"}, *options_.gain, "gain");
      if (!set.ok()) return set.status();
      format_.notes.push_back(*set + " " + core::FormatNumber(*options_.gain));
    }
    if (options_.black_level) {
      auto set = features_.SetNumber({"BlackLevel", "BlackLevelRaw"}, *options_.black_level, "black_level");
      if (!set.ok()) return set.status();
      format_.notes.push_back(*set + " " + core::FormatNumber(*options_.black_level));
    }
    SLTUNE_RETURN_IF_ERROR(SetTrigger());
    SLTUNE_RETURN_IF_ERROR(SetTransport());
    GError* error = nullptr;
    payload_ = arv_camera_get_payload(camera_.get(), &error);
    if (error != nullptr) return core::FailedPrecondition(name() + ": reading PayloadSize: " + TakeError(error));
    configured_ = true;
    return core::Status::Ok();
  }

  CameraFormat format() const override { return format_; }

  core::Status Start() override {
    if (!configured_) return core::FailedPrecondition(name() + ": configure the camera before starting it");
    if (running_) return core::Status::Ok();
    GError* error = nullptr;
    stream_.reset(arv_camera_create_stream(camera_.get(), nullptr, nullptr, &error));
    if (error != nullptr || stream_ == nullptr)
      return core::FailedPrecondition(name() + ": creating the stream: " + TakeError(error));
    if (ARV_IS_GV_STREAM(stream_.get()))
      g_object_set(stream_.get(), "packet-resend",
                   options_.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS : ARV_GV_STREAM_PACKET_RESEND_NEVER,
                   nullptr);
    for (int i = 0; i < kStreamBuffers; ++i) arv_stream_push_buffer(stream_.get(), arv_buffer_new(payload_, nullptr));
    arv_camera_start_acquisition(camera_.get(), &error);
    if (error != nullptr) {
      stream_.reset();
      return core::FailedPrecondition(name() + ": AcquisitionStart: " + TakeError(error));
    }
    running_ = true;
    want_streaming_ = true;
    synced_ = false;
    pending_ = 0;
    return core::Status::Ok();
  }

  core::StatusOr<CameraFrame> Grab() override {
    const bool may_reconnect = options_.reconnect_s > 0;
    if (camera_) {
      if (!running_) return core::FailedPrecondition(name() + ": start the camera before grabbing");
      auto frame = GrabOnce();
      if (frame.ok() || gone_why_.empty() || !may_reconnect) return frame;
    } else if (!want_streaming_ || !may_reconnect) {
      return core::FailedPrecondition(lost_);
    }
    // Gone just now, or an earlier reconnect gave up and the camera may be
    // back by now (the daemon keeps a physical rig open for the next session).
    SLTUNE_RETURN_IF_ERROR(Reconnect(gone_why_));
    auto frame = GrabOnce();
    if (frame.ok()) frame->reconnects = 1;
    return frame;
  }

  core::Status Stop() override {
    want_streaming_ = false;
    if (!running_) return core::Status::Ok();
    running_ = false;
    GError* error = nullptr;
    arv_camera_stop_acquisition(camera_.get(), &error);
    stream_.reset();  // stops its receiving thread and frees its buffers
    if (error != nullptr) return core::FailedPrecondition(name() + ": AcquisitionStop: " + TakeError(error));
    return core::Status::Ok();
  }

  core::StatusOr<CameraControlRange> exposure_us() const override {
    if (!camera_) return core::FailedPrecondition(lost_);
    if (exposure_feature_.empty())
      return core::FailedPrecondition(name() + ": the camera has no ExposureTime or ExposureTimeAbs feature");
    auto range = features_.NumberRange(exposure_feature_);
    if (!range.ok()) return range.status();
    return CameraControlRange{range->value, range->min, range->max};
  }

  core::Status SetExposureUs(double exposure_us) override {
    if (!camera_) return core::FailedPrecondition(lost_);
    if (exposure_feature_.empty())
      return core::FailedPrecondition(name() + ": the camera has no ExposureTime or ExposureTimeAbs feature");
    if (auto off = features_.SetEntryIfOffered("ExposureAuto", "Off"); !off.ok()) return off.status();
    auto set = features_.SetNumber({exposure_feature_.c_str()}, exposure_us, "exposure");
    if (!set.ok()) return set.status();
    exposure_set_ = exposure_us;  // a reconnect sets it again
    // Frames in flight were exposed before: the next Grab() lets them pass.
    flush_ = true;
    return core::Status::Ok();
  }

  struct Counters {
    long long incomplete = 0, timeouts = 0, stale = 0;
  };

 private:
  static void OnControlLost(ArvDevice* /*device*/, gpointer self) {
    static_cast<GenicamCamera*>(self)->control_lost_.store(true);
  }

  void Attach(GPtr<ArvCamera> camera) {
    camera_ = std::move(camera);
    device_ = arv_camera_get_device(camera_.get());
    features_ = Features(camera_.get(), "genicam:" + id_);
    control_lost_.store(false);
    control_lost_handler_ = g_signal_connect(device_, "control-lost", G_CALLBACK(&GenicamCamera::OnControlLost), this);
  }

  // Lets go of the camera object (its stream and control channel) without
  // talking to it: it is gone.
  void Detach() {
    running_ = false;
    configured_ = false;
    stream_.reset();
    if (device_ != nullptr && control_lost_handler_ != 0) g_signal_handler_disconnect(device_, control_lost_handler_);
    control_lost_handler_ = 0;
    device_ = nullptr;
    camera_.reset();
  }

  core::StatusOr<CameraFrame> GrabOnce() {
    gone_why_.clear();
    if (control_lost_.load()) return Gone("the camera's control channel was lost (no heartbeat answer)");
    return options_.trigger == GenicamOptions::Trigger::kSoftware ? GrabTriggered() : GrabNext();
  }

  // Opens the camera again, with back-off, until it answers and is streaming
  // as before, or reconnect_s has passed (or the cancellation came): then
  // the camera stays closed, the calls but Grab() fail with why, and the
  // next Grab() tries again.
  core::Status Reconnect(const std::string& why) {
    const std::string budget = "reconnect = " + core::FormatNumber(options_.reconnect_s) + " s";
    spdlog::warn("{}; opening it again for up to {}", why, budget);
    const Clock::time_point start = Clock::now();
    const Clock::time_point give_up =
        start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.reconnect_s));
    auto backoff = std::chrono::milliseconds(200);
    int attempts = 0;
    std::string last;
    for (;;) {
      Detach();
      ++attempts;
      const core::Status reopened = Reopen();
      if (reopened.ok()) {
        spdlog::warn("{}: answering again after {} attempt(s) in {:.1f} s; the grab is done again", name(), attempts,
                     std::chrono::duration<double>(Clock::now() - start).count());
        return core::Status::Ok();
      }
      last = reopened.message();
      if (Clock::now() + backoff > give_up) break;
      if (options_.cancellation ? !options_.cancellation->SleepFor(backoff)
                                : (std::this_thread::sleep_for(backoff), false)) {
        last = "cancelled: " + options_.cancellation->reason();
        break;
      }
      backoff = std::min(2 * backoff, std::chrono::milliseconds(2000));
    }
    Detach();
    lost_ = why + "; not back within " + budget + " (" + std::to_string(attempts) +
            " attempt(s) to open it again; the last: " + last + ")";
    return core::FailedPrecondition(lost_);
  }

  core::Status Reopen() {
    // Aravis opens what its last discovery found; a camera it does not list
    // is not asked for (that would wait out GVCP timeouts), unless addressed directly.
    auto found = ListGenicamCameras();
    if (!found.ok()) return found.status();
    if (!IsAddress(id_) && std::none_of(found->begin(), found->end(),
                                        [&](const GenicamDeviceInfo& info) { return info.id == id_; }))
      return core::NotFound(name() + ": discovery does not find it");
    auto camera = OpenArvCamera(id_, core::Shown(id_, core::kMaxShownRigSpecBytes));
    if (!camera.ok()) return camera.status();
    Attach(std::move(*camera));
    SLTUNE_RETURN_IF_ERROR(Configure(settings_));
    if (exposure_set_) SLTUNE_RETURN_IF_ERROR(SetExposureUs(*exposure_set_));
    return Start();
  }

  core::Status Gone(const std::string& why) {
    gone_why_ = name() + ": the camera stopped answering: " + why + " (unplugged, powered off, or its link down?)";
    return core::FailedPrecondition(gone_why_);
  }

  // The first preferred format the camera offers, or the one asked for.
  core::Status ChooseFormat(const std::string& wanted) {
    const std::vector<std::string> offered = features_.Entries("PixelFormat");
    const PfncFormat* chosen = nullptr;
    if (!wanted.empty()) {
      chosen = FindPfnc(wanted);
      if (chosen == nullptr)
        return core::InvalidArgument(name() + ": format '" + core::ShownBare(wanted) +
                                     "' is not one sltune turns into luminance (it takes " + PfncNames() + ")");
      if (std::find(offered.begin(), offered.end(), wanted) == offered.end())
        return core::InvalidArgument(name() + ": format=" + wanted + ": PixelFormat offers " + JoinOrNone(offered));
    } else {
      for (const PfncFormat& format : kPfncFormats) {
        if (std::find(offered.begin(), offered.end(), format.pfnc) == offered.end()) continue;
        chosen = &format;
        break;
      }
      if (chosen == nullptr)
        return core::FailedPrecondition(name() + ": none of its pixel formats (" + JoinOrNone(offered) +
                                        ") gives luminance; sltune takes " + PfncNames());
    }
    SLTUNE_RETURN_IF_ERROR(features_.SetEntry("PixelFormat", chosen->pfnc, "format"));
    format_info_ = chosen;
    GError* error = nullptr;
    pixel_format_ = arv_camera_get_pixel_format(camera_.get(), &error);
    if (error != nullptr) return core::FailedPrecondition(name() + ": reading PixelFormat: " + TakeError(error));
    return core::Status::Ok();
  }

  // Width and Height (0: the camera's current ones), checked against its
  // ranges and increments; the image is the sensor's centre only if the
  // camera centres it itself (offsets are left alone).
  core::Status SetSize(int width, int height) {
    if (width > 0 && height > 0) {
      if (auto set = features_.SetNumber({"Width"}, width, "width"); !set.ok()) return set.status();
      if (auto set = features_.SetNumber({"Height"}, height, "height"); !set.ok()) return set.status();
    }
    GError* error = nullptr;
    gint x = 0, y = 0, w = 0, h = 0;
    arv_camera_get_region(camera_.get(), &x, &y, &w, &h, &error);
    if (error != nullptr) return core::FailedPrecondition(name() + ": reading Width/Height: " + TakeError(error));
    frame_width_ = w;
    frame_height_ = h;
    if (format_info_->packed && (static_cast<long long>(w) * format_info_->bits) % 8 != 0)
      return core::InvalidArgument(name() + ": " + format_info_->pfnc + " rows of " + std::to_string(w) +
                                   " pixels do not end on a byte: choose a width that is a multiple of 4");
    const bool bayer = format_info_->pfnc[0] == 'B';
    format_.width = bayer ? w / 2 : w;
    format_.height = bayer ? h / 2 : h;
    format_.bit_depth = format_info_->bits;
    format_.pixel_format = format_info_->pfnc;
    if (bayer) format_.notes.push_back("Bayer raw: luminance is the mean of each 2 x 2 cell (half resolution)");
    return core::Status::Ok();
  }

  // The camera's own control loops and curves change what a pattern reads
  // as from frame to frame: off wherever the camera has them.
  core::Status AutomaticsOff() {
    for (const char* feature : {"ExposureAuto", "GainAuto", "BlackLevelAuto", "BalanceWhiteAuto"}) {
      auto off = features_.SetEntryIfOffered(feature, "Off");
      if (!off.ok()) return off.status();
      if (*off) format_.notes.push_back(std::string(feature) + " Off");
    }
    for (const char* feature : {"GammaEnable", "LUTEnable"}) {
      if (!features_.Has(feature)) continue;
      SLTUNE_RETURN_IF_ERROR(features_.SetBoolean(feature, false));
      format_.notes.push_back(std::string(feature) + " false");
    }
    if (!features_.Has("GammaEnable") && features_.Has("Gamma")) {
      // A camera with a Gamma value but no switch: linear is gamma 1.
      auto set = features_.SetNumber({"Gamma"}, 1.0, "gamma");
      if (!set.ok()) return set.status();
      format_.notes.push_back("Gamma 1");
    }
    return core::Status::Ok();
  }

  core::Status SetTrigger() {
    if (auto selected = features_.SetEntryIfOffered("TriggerSelector", "FrameStart"); !selected.ok())
      return selected.status();
    if (auto mode = features_.SetEntryIfOffered("AcquisitionMode", "Continuous"); !mode.ok()) return mode.status();
    const std::string trigger = GenicamTriggerName(options_);
    switch (options_.trigger) {
      case GenicamOptions::Trigger::kFree: {
        auto off = features_.SetEntryIfOffered("TriggerMode", "Off");
        if (!off.ok()) return off.status();
        break;
      }
      case GenicamOptions::Trigger::kSoftware:
        if (!features_.Has("TriggerSoftware"))
          return core::InvalidArgument(name() + ": trigger=software: the camera has no TriggerSoftware command "
                                                "(use trigger=free or trigger=hardware:LINE)");
        SLTUNE_RETURN_IF_ERROR(features_.SetEntry("TriggerSource", "Software", "trigger"));
        SLTUNE_RETURN_IF_ERROR(features_.SetEntry("TriggerMode", "On", "trigger"));
        break;
      case GenicamOptions::Trigger::kHardware: {
        SLTUNE_RETURN_IF_ERROR(features_.SetEntry("TriggerSource", options_.trigger_line, "trigger"));
        if (auto edge = features_.SetEntryIfOffered("TriggerActivation", "RisingEdge"); !edge.ok())
          return edge.status();
        SLTUNE_RETURN_IF_ERROR(features_.SetEntry("TriggerMode", "On", "trigger"));
        break;
      }
    }
    format_.notes.push_back("trigger " + trigger);
    return core::Status::Ok();
  }

  core::Status SetTransport() {
    if (!arv_camera_is_gv_device(camera_.get())) {
      if (options_.packet_size > 0)
        return core::InvalidArgument(name() + ": packet_size is a GigE Vision setting; this camera is not one");
      return core::Status::Ok();
    }
    GError* error = nullptr;
    if (options_.packet_size > 0) {
      // Through the bootstrap register (every GigE Vision camera has it; not every XML names it).
      arv_camera_gv_set_packet_size(camera_.get(), options_.packet_size, &error);
      if (error != nullptr)
        return core::InvalidArgument(name() + ": packet_size=" + std::to_string(options_.packet_size) + ": " +
                                     TakeError(error));
    }
    const guint size = arv_camera_gv_get_packet_size(camera_.get(), &error);
    if (error != nullptr) return core::FailedPrecondition(name() + ": reading the packet size: " + TakeError(error));
    if (options_.packet_size > 0 && size != static_cast<guint>(options_.packet_size))
      return core::InvalidArgument(name() + ": packet_size=" + std::to_string(options_.packet_size) +
                                   ": the camera keeps " + std::to_string(size) + " bytes");
    format_.notes.push_back("GVSP packets of " + std::to_string(size) + " bytes, resend " +
                            (options_.packet_resend ? "on" : "off"));
    return core::Status::Ok();
  }

  // A buffer taken from the stream goes back to it when this ends.
  struct Taken {
    ArvStream* stream;
    ArvBuffer* buffer;
    ~Taken() {
      if (buffer != nullptr) arv_stream_push_buffer(stream, buffer);
    }
  };

  ArvBuffer* PopUntil(Clock::time_point deadline) {
    const auto left = std::chrono::duration_cast<std::chrono::microseconds>(deadline - Clock::now()).count();
    if (left <= 0) return arv_stream_try_pop_buffer(stream_.get());
    return arv_stream_timeout_pop_buffer(stream_.get(), static_cast<guint64>(left));
  }

  // A frame that timed out: the camera may be gone. A bootstrap register
  // read (address 0 on GigE Vision and USB3 Vision alike) tells.
  core::Status CheckAlive(const std::string& what) {
    if (control_lost_.load()) return Gone(what + ", and its control channel was lost");
    guint32 value = 0;
    GError* error = nullptr;
    if (!arv_device_read_register(device_, 0, &value, &error)) return Gone(what + "; a register read failed: " +
                                                                           TakeError(error));
    return core::Status::Ok();
  }

  core::Status TooManyDiscards(int discarded) const {
    return core::Internal(name() + ": " + std::to_string(discarded) + " frames discarded in a row (" +
                          std::to_string(counters_.incomplete) + " incomplete, " +
                          std::to_string(counters_.timeouts) + " timed out, " + std::to_string(counters_.stale) +
                          " stale so far), more than max_discards " + std::to_string(options_.max_discards) +
                          (options_.trigger == GenicamOptions::Trigger::kHardware
                               ? ": does a trigger reach " + options_.trigger_line + " (the projector's trigger out "
                                 "wired to it), and is the link losing packets?"
                               : ": is the link losing packets (packet_size, packet_resend, the NIC's MTU)?"));
  }

  // Free-running or hardware-triggered: the next complete frame.
  core::StatusOr<CameraFrame> GrabNext() {
    int discarded = 0;
    if (flush_) {
      discarded += Drain();
      flush_ = false;
    }
    for (;;) {
      Taken taken{stream_.get(), PopUntil(Clock::now() + std::chrono::milliseconds(options_.frame_timeout_ms))};
      if (taken.buffer == nullptr) {
        ++counters_.timeouts;
        SLTUNE_RETURN_IF_ERROR(CheckAlive("no frame within frame_timeout " + std::to_string(options_.frame_timeout_ms) +
                                          " ms"));
      } else if (!Usable(taken.buffer)) {
        ++counters_.incomplete;
      } else {
        return Convert(taken.buffer, discarded);
      }
      if (++discarded > options_.max_discards) return TooManyDiscards(discarded);
    }
  }

  // Takes back every buffer the stream holds: frames of earlier triggers.
  int Drain() {
    int drained = 0;
    while (ArvBuffer* buffer = arv_stream_try_pop_buffer(stream_.get())) {
      Taken taken{stream_.get(), buffer};
      if (synced_) Observe(arv_buffer_get_frame_id(buffer));
      ++counters_.stale;
      ++drained;
    }
    return drained;
  }

  // A frame id seen: triggers up to it are accounted for.
  void Observe(std::uint64_t id) {
    const std::int64_t d = FrameIdDistance(last_id_, id);
    if (d <= 0) return;
    pending_ = std::max<std::int64_t>(0, pending_ - d);
    last_id_ = id;
  }

  core::StatusOr<CameraFrame> GrabTriggered() {
    int discarded = Drain();
    flush_ = false;
    int fired = 0;
    for (;;) {
      SLTUNE_RETURN_IF_ERROR(CheckFire());
      ++fired;
      ++pending_;
      const Clock::time_point deadline = Clock::now() + std::chrono::milliseconds(options_.frame_timeout_ms);
      bool fire_again = false;
      while (!fire_again) {
        Taken taken{stream_.get(), PopUntil(deadline)};
        if (taken.buffer == nullptr) break;
        const std::uint64_t id = arv_buffer_get_frame_id(taken.buffer);
        const bool complete = Usable(taken.buffer);
        if (!synced_) {
          // Any frame now follows a trigger of this Grab(): take it (or, incomplete, count from it).
          synced_ = true;
          last_id_ = id;
          pending_ = complete ? fired - 1 : 0;
          if (complete) return Convert(taken.buffer, discarded);
          ++counters_.incomplete;
          ++discarded;
          fire_again = true;
          continue;
        }
        const std::int64_t d = FrameIdDistance(last_id_, id);
        if (complete && d == pending_) {
          last_id_ = id;
          pending_ = 0;
          return Convert(taken.buffer, discarded);
        }
        ++discarded;
        if (!complete) {
          ++counters_.incomplete;
          Observe(id);
          fire_again = pending_ == 0;  // it was this trigger's frame
        } else if (d > pending_) {
          ++counters_.stale;  // frames nobody asked for: count from this one
          last_id_ = id;
          pending_ = 0;
          fire_again = true;
        } else {
          ++counters_.stale;  // an earlier trigger's frame
          Observe(id);
        }
      }
      if (!fire_again) {
        ++counters_.timeouts;
        ++discarded;
        synced_ = false;  // whether the camera saw the trigger is unknown
        SLTUNE_RETURN_IF_ERROR(CheckAlive("no frame within frame_timeout " + std::to_string(options_.frame_timeout_ms) +
                                          " ms of TriggerSoftware"));
      }
      if (discarded > options_.max_discards) return TooManyDiscards(discarded);
    }
  }

  core::Status CheckFire() {
    if (control_lost_.load()) return Gone("the camera's control channel was lost (no heartbeat answer)");
    GError* error = nullptr;
    arv_camera_execute_command(camera_.get(), "TriggerSoftware", &error);
    if (error != nullptr) return Gone("TriggerSoftware failed: " + TakeError(error));
    return core::Status::Ok();
  }

  // Complete, and the image the camera was configured for (a frame whose
  // leader was lost may say SUCCESS with no geometry).
  bool Usable(ArvBuffer* buffer) const {
    if (arv_buffer_get_status(buffer) != ARV_BUFFER_STATUS_SUCCESS) return false;
    if (arv_buffer_get_payload_type(buffer) != ARV_BUFFER_PAYLOAD_TYPE_IMAGE) return false;
    size_t size = 0;
    const void* data = arv_buffer_get_image_data(buffer, &size);
    const ArvPixelFormat format = arv_buffer_get_image_pixel_format(buffer);
    const std::size_t needed = (static_cast<std::size_t>(frame_width_) * ARV_PIXEL_FORMAT_BIT_PER_PIXEL(format) + 7) /
                               8 * static_cast<std::size_t>(frame_height_);
    return data != nullptr && format == pixel_format_ && arv_buffer_get_image_width(buffer) == frame_width_ &&
           arv_buffer_get_image_height(buffer) == frame_height_ && size >= needed;
  }

  core::StatusOr<CameraFrame> Convert(ArvBuffer* buffer, int discarded) {
    size_t size = 0;
    const void* data = arv_buffer_get_image_data(buffer, &size);
    const int width = arv_buffer_get_image_width(buffer), height = arv_buffer_get_image_height(buffer);
    gint x_padding = 0, y_padding = 0;
    arv_buffer_get_image_padding(buffer, &x_padding, &y_padding);
    const int bits_per_pixel = ARV_PIXEL_FORMAT_BIT_PER_PIXEL(arv_buffer_get_image_pixel_format(buffer));
    const int stride = static_cast<int>((static_cast<long long>(width) * bits_per_pixel + 7) / 8) + x_padding;
    auto image = RawToLuminance(std::span<const std::uint8_t>(static_cast<const std::uint8_t*>(data), size),
                                format_info_->layout, width, height, stride);
    if (!image.ok()) return core::Internal(name() + ": " + image.status().message());
    CameraFrame frame;
    frame.image = std::move(*image);
    frame.sequence = arv_buffer_get_frame_id(buffer);
    frame.timestamp_ns = static_cast<std::int64_t>(arv_buffer_get_timestamp(buffer));
    frame.discarded = discarded;
    return frame;
  }

  GPtr<ArvCamera> camera_;        // null after a reconnect gave up (lost_ says why)
  ArvDevice* device_ = nullptr;  // the camera's
  std::string id_;
  GenicamOptions options_;
  Features features_;
  gulong control_lost_handler_ = 0;
  std::atomic<bool> control_lost_{false};  // set on Aravis's heartbeat thread
  GPtr<ArvStream> stream_;
  CameraFormat format_;
  const PfncFormat* format_info_ = nullptr;
  ArvPixelFormat pixel_format_ = 0;  // the PixelFormat value buffers must carry
  std::string exposure_feature_;
  int frame_width_ = 0, frame_height_ = 0;
  guint payload_ = 0;
  bool configured_ = false;
  bool running_ = false;
  bool flush_ = false;     // frames in flight predate a setting: let them pass
  bool synced_ = false;    // last_id_ and pending_ are known
  std::uint64_t last_id_ = 0;
  std::int64_t pending_ = 0;  // triggers fired whose frames have not been seen
  Counters counters_;
  CameraSettings settings_;             // the last Configure()'s, for a reconnect
  std::optional<double> exposure_set_;  // the last SetExposureUs(), for a reconnect
  std::string gone_why_;                // the last GrabOnce()'s Gone message, "" when it was no Gone
  std::string lost_;                    // why the camera is closed (the last reconnect's failure)
  bool want_streaming_ = false;         // Start() came after the last Stop(): a reconnect streams again
};

}  // namespace

core::StatusOr<std::vector<GenicamDeviceInfo>> ListGenicamCameras() {
  std::lock_guard lock(DiscoveryMutex());
  arv_update_device_list();
  std::vector<GenicamDeviceInfo> out;
  const unsigned n = arv_get_n_devices();
  auto text = [](const char* value) { return std::string(value != nullptr ? value : ""); };
  for (unsigned i = 0; i < n; ++i) {
    GenicamDeviceInfo info;
    info.id = text(arv_get_device_id(i));
    info.vendor = text(arv_get_device_vendor(i));
    info.model = text(arv_get_device_model(i));
    info.serial = text(arv_get_device_serial_nbr(i));
    info.physical_id = text(arv_get_device_physical_id(i));
    info.address = text(arv_get_device_address(i));
    info.protocol = text(arv_get_device_protocol(i));
    out.push_back(std::move(info));
  }
  return out;
}

core::StatusOr<std::unique_ptr<Camera>> OpenGenicamCamera(const std::string& id, const GenicamOptions& options) {
  const std::string shown = core::Shown(id, core::kMaxShownRigSpecBytes);
  if (id.empty()) return core::InvalidArgument("genicam: no camera named (genicam:DEVICE_ID, see `sltune rigs --discover`)");
  if (core::Status checked = options.Check(); !checked.ok())
    return core::InvalidArgument("genicam:" + core::ShownBare(id) + ": " + checked.message());
  // Matched against what discovery found first: Aravis would otherwise try
  // any other name as a host name (a DNS lookup that may hang).
  auto found = ListGenicamCameras();
  if (!found.ok()) return found.status();
  std::string device_id;
  std::vector<std::string> ids;
  for (const GenicamDeviceInfo& info : *found) {
    ids.push_back(info.id);
    if (id == info.id || id == info.serial || id == info.physical_id || id == info.address) device_id = info.id;
  }
  if (device_id.empty() && IsAddress(id)) device_id = id;  // a camera on another subnet, addressed directly
  if (device_id.empty())
    return core::NotFound("genicam: no camera " + shown + " (discovery found " +
                          (ids.empty() ? std::string("none") : JoinOrNone(ids)) +
                          "; a camera on another subnet is reached by its IP address)");
  auto camera = OpenArvCamera(device_id, shown);
  if (!camera.ok()) return camera.status();
  return std::unique_ptr<Camera>(new GenicamCamera(std::move(*camera), device_id, options));
}

}  // namespace sltune::devices::hw
