// CreateRig() for "libcamera:...", "v4l2:...", "genicam:...", "replay:..." specs
// (docs/devices.md, "Hardware rigs"): the camera is opened first, so that a
// missing camera is reported before the display is even looked at.
#include "rig_factories.h"
#include "sltune/devices/checked_files.h"
#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/projector.h"
#include "sltune/devices/hw/projector_camera_rig.h"
#include "sltune/devices/hw/rig_spec.h"

namespace sltune::devices::internal {

namespace {

// A recorded capture played back: each Capture() returns the folder's next K
// images, whatever the patterns (reproducing a session offline). No projector,
// so no row patterns (supports_rows stays false: the recording holds columns).
class ReplayRig final : public Rig {
 public:
  ReplayRig(std::string spec, std::unique_ptr<hw::Camera> camera, int columns, int rows) :
      spec_(std::move(spec)), camera_(std::move(camera)), columns_(columns), rows_(rows) {}

 protected:
  RigDescription DoDescribe() const override {
    const hw::CameraFormat format = camera_->format();
    RigDescription d;
    d.spec = spec_;
    d.kind = "replay";
    d.projector_columns = columns_;
    d.projector_rows = rows_;
    d.camera_width = format.width;
    d.camera_height = format.height;
    d.bit_depth = format.bit_depth;
    return d;
  }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const core::PatternSet& patterns,
                                                     const CaptureOptions& /*options*/) override {
    std::vector<CameraImage> images;
    for (int k = 0; k < patterns.num_patterns(); ++k) {
      auto frame = camera_->Grab();
      if (!frame.ok()) return frame.status();
      images.push_back(std::move(frame->image));
    }
    return images;
  }

 private:
  std::string spec_;
  std::unique_ptr<hw::Camera> camera_;
  int columns_;
  int rows_;
};

}  // namespace

core::StatusOr<std::unique_ptr<Rig>> CreateHardwareRig(std::string_view spec, const RigOpenOptions& options) {
  auto parsed = hw::ParseHardwareRigSpec(spec);
  if (!parsed.ok()) return parsed.status();
  const CheckedRigSource* checked = options.checked.get();
  parsed->genicam.cancellation = options.cancellation;
  core::StatusOr<std::unique_ptr<hw::Camera>> camera = core::Internal("unreachable");
  if (parsed->kind == "libcamera") camera = hw::OpenLibcameraCamera(parsed->source);
  else if (parsed->kind == "v4l2") camera = hw::OpenV4l2Camera(parsed->source);
  else if (parsed->kind == "genicam") camera = hw::OpenGenicamCamera(parsed->source, parsed->genicam);
  else if (checked && checked->replay_folder)
    camera = hw::OpenReplayCameraAt(checked->replay_folder.Dup(), parsed->source, parsed->replay);
  else camera = hw::OpenReplayCamera(parsed->source, parsed->replay);
  if (!camera.ok()) return camera.status();
  SLTUNE_RETURN_IF_ERROR((*camera)->Configure(parsed->camera));
  if (parsed->kind == "replay") {
    SLTUNE_RETURN_IF_ERROR((*camera)->Start());
    return std::unique_ptr<Rig>(
        new ReplayRig(std::string(spec), std::move(*camera), parsed->rig.columns, parsed->replay_rows));
  }
  auto projector = hw::OpenX11Projector(parsed->projector);
  if (!projector.ok()) return projector.status();
  return hw::CreateProjectorCameraRig(std::move(*projector), std::move(*camera), parsed->rig);
}

}  // namespace sltune::devices::internal
