#include "sltune/devices/sim/virtual_rig.h"

#include <chrono>
#include <cmath>
#include <thread>

#include "renderer.h"
#include "sltune/core/format_number.h"
#include "sltune/core/range_check.h"
#include "sltune/core/shown.h"
#include "sltune/devices/setup_frame.h"

namespace sltune::devices::sim {

namespace {

// The virtual camera's exposure in microseconds: the scene's camera.exposure
// (a unitless scale, docs/virtual-rig.md) times this; the range a rig
// reports is this many times shorter or longer than the scene's.
constexpr double kExposureUnitUs = 10000;
constexpr double kExposureRangeFactor = 1000;
// Preview grabs draw noise seeds apart from the captures' (whose sequence
// they must not shift: a session's images do not depend on a preview before it).
constexpr std::uint64_t kGrabSeeds = std::uint64_t{1} << 63;

class VirtualRig final : public Rig {
 public:
  VirtualRig(std::string spec, std::unique_ptr<internal::Renderer> renderer, VirtualRigOptions options)
      : spec_(std::move(spec)), renderer_(std::move(renderer)), options_(std::move(options)) {}

  const internal::Renderer& renderer() const { return *renderer_; }

 protected:
  RigDescription DoDescribe() const override {
    const Scene& s = renderer_->scene();
    RigDescription d;
    d.spec = spec_;
    d.kind = "sim";
    d.simulated = true;
    d.projector_columns = s.projector.columns;
    d.projector_rows = s.projector.rows;
    d.camera_width = s.camera.width;
    d.camera_height = s.camera.height;
    d.bit_depth = s.camera.bits;
    d.supports_rows = true;
    d.scripted_poses = s.scripted_poses();
    d.supports_setup_frames = true;
    d.supports_exposure = true;
    return d;
  }

  core::Status DoShow(const SetupFrame& frame) override {
    const Scene& s = renderer_->scene();
    shown_ = RenderSetupFrame(frame, s.projector.columns, s.projector.rows);
    return core::Status::Ok();
  }

  core::StatusOr<CameraImage> DoGrab() override {
    const Scene& s = renderer_->scene();
    // Nothing shown yet: the projector is dark.
    if (shown_.empty()) shown_.assign(static_cast<std::size_t>(s.projector.columns) * s.projector.rows, 0.0f);
    CameraImage image;
    try {
      SLTUNE_RETURN_IF_ERROR(renderer_->RenderImage(shown_, kGrabSeeds | grabs_++, &image));
    } catch (const std::exception& e) {
      return core::Internal(std::string("virtual rig: rendering a preview failed: ") + e.what());
    }
    return image;
  }

  core::StatusOr<ExposureSetting> DoExposure() override {
    const double base = renderer_->scene().camera.exposure;
    ExposureSetting e;
    e.value_us = exposure_us_ > 0 ? exposure_us_ : base * kExposureUnitUs;
    e.min_us = base * kExposureUnitUs / kExposureRangeFactor;
    e.max_us = base * kExposureUnitUs * kExposureRangeFactor;
    e.keep = "\"camera\": {\"exposure\": " + core::FormatNumber(e.value_us / kExposureUnitUs) +
             "} in the scene file (docs/virtual-rig.md; 1 = " + core::FormatNumber(kExposureUnitUs) + " us)";
    return e;
  }

  core::Status DoSetExposure(double exposure_us) override {
    exposure_us_ = exposure_us;  // reported as set; the renderer's float is relative to the scene's
    renderer_->set_exposure(
        static_cast<float>(exposure_us / (renderer_->scene().camera.exposure * kExposureUnitUs)));
    return core::Status::Ok();
  }

  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& options) override {
    const auto start = std::chrono::steady_clock::now();
    std::vector<CameraImage> images;
    try {
      // Every capture draws the next noise seeds, whatever its axis and pose.
      SLTUNE_RETURN_IF_ERROR(renderer_->Render(patterns, options, captures_++, &images));
    } catch (const std::exception& e) {  // OpenCV or allocation failures: never escape the device boundary
      return core::Internal(std::string("virtual rig: rendering failed: ") + e.what());
    }
    SLTUNE_RETURN_IF_ERROR(WaitForFrames(start, patterns.num_patterns()));
    return images;
  }

  // At a frame rate, the capture ends when its frames would have been taken.
  core::Status WaitForFrames(std::chrono::steady_clock::time_point start, int frames) {
    if (!(options_.rate_hz > 0)) return core::Status::Ok();
    const auto end = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                 std::chrono::duration<double>(frames / options_.rate_hz));
    const auto left = end - std::chrono::steady_clock::now();
    if (left <= std::chrono::steady_clock::duration::zero()) return core::Status::Ok();
    if (!options_.cancellation) {
      std::this_thread::sleep_for(left);
      return core::Status::Ok();
    }
    if (options_.cancellation->SleepFor(left)) return core::Status::Ok();
    return core::FailedPrecondition("virtual rig: capture cancelled: " + options_.cancellation->reason());
  }

 private:
  std::string spec_;
  std::unique_ptr<internal::Renderer> renderer_;
  std::uint64_t captures_ = 0;  // seeds each capture's noise
  std::uint64_t grabs_ = 0;     // seeds each preview grab's
  std::vector<float> shown_;    // the set-up frame shown, rows x columns ("" = none yet)
  double exposure_us_ = 0;      // set by SetExposure; 0 = the scene's
  VirtualRigOptions options_;
};

const VirtualRig* AsVirtual(const Rig& rig) { return dynamic_cast<const VirtualRig*>(&rig); }

}  // namespace

core::StatusOr<SimTruth> TruthOf(const Rig& rig, int pose) {
  const VirtualRig* v = AsVirtual(rig);
  if (v == nullptr)
    return core::FailedPrecondition("rig '" + rig.Describe().spec + "' is not a virtual rig: it has no simulator truth");
  try {
    return v->renderer().Truth(pose);
  } catch (const std::exception& e) {  // building a pose's frame: allocation, assimp
    return core::Internal(std::string("virtual rig: building pose ") + std::to_string(pose) + " failed: " + e.what());
  }
}

core::StatusOr<Scene> SceneOf(const Rig& rig) {
  const VirtualRig* v = AsVirtual(rig);
  if (v == nullptr) return core::FailedPrecondition("rig '" + rig.Describe().spec + "' is not a virtual rig");
  return v->renderer().scene();
}

core::StatusOr<SimSpec> ParseSimSpec(std::string_view spec) {
  constexpr std::string_view kPrefix = "sim:";
  auto error = [&](const std::string& why) {
    return core::InvalidArgument("rig spec " + core::Shown(spec, core::kMaxShownRigSpecBytes) + ": " + why);
  };
  if (!spec.starts_with(kPrefix)) return error("a virtual rig's spec starts with sim:");
  std::string_view rest = spec.substr(kPrefix.size());
  SimSpec out;
  const std::size_t query = rest.rfind('?');
  out.scene = std::string(rest.substr(0, query));
  if (out.scene.empty())
    return error("names no scene: use sim:PRESET (" + PresetNameList() + ") or sim:PATH.json");
  if (query == std::string_view::npos) return out;
  std::string_view options = rest.substr(query + 1);
  while (!options.empty()) {
    const std::size_t amp = options.find('&');
    const std::string_view item = options.substr(0, amp);
    options = amp == std::string_view::npos ? std::string_view() : options.substr(amp + 1);
    const std::size_t eq = item.find('=');
    const std::string_view key = item.substr(0, eq);
    if (key != "rate_hz")
      return error("field '" + core::ShownBare(key) + "' is not an option of a virtual rig; its options: rate_hz");
    const std::string value(eq == std::string_view::npos ? std::string_view() : item.substr(eq + 1));
    std::size_t used = 0;
    double rate = 0;
    try {
      rate = std::stod(value, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != value.size())
      return error("field 'rate_hz': '" + core::ShownBare(value) + "' is not a number");
    if (core::Status s = core::CheckInRange("field 'rate_hz'", rate, kSimRateHzRange); !s.ok()) return error(s.message());
    out.rate_hz = rate;
  }
  return out;
}

core::StatusOr<std::unique_ptr<Rig>> CreateVirtualRig(const Scene& scene, std::string spec,
                                                      const VirtualRigOptions& options) {
  std::unique_ptr<internal::Renderer> renderer;
  try {
    auto r = internal::Renderer::Create(scene);
    if (!r.ok()) return r.status();
    renderer = std::move(*r);
  } catch (const std::exception& e) {
    return core::Internal(std::string("virtual rig: building the scene failed: ") + e.what());
  }
  if (spec.empty()) spec = "sim:" + scene.name;
  return std::unique_ptr<Rig>(new VirtualRig(std::move(spec), std::move(renderer), options));
}

core::StatusOr<std::unique_ptr<Rig>> CreateVirtualRig(std::string_view what, const VirtualRigOptions& options,
                                                      std::string spec) {
  auto scene = LoadScene(what);
  if (!scene.ok()) return scene.status();
  auto rig = CreateVirtualRig(*scene, spec.empty() ? "sim:" + std::string(what) : std::move(spec), options);
  if (!rig.ok()) {
    const bool preset = PresetText(what).ok();
    const std::string where = preset ? "preset '" + std::string(what) + "'" : "scene file '" + std::string(what) + "'";
    return core::Status(rig.status().code(), where + ": " + rig.status().message());
  }
  return rig;
}

}  // namespace sltune::devices::sim
