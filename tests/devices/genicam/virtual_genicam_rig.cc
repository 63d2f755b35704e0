#include "virtual_genicam_rig.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>

#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/projector.h"
#include "sltune/devices/hw/projector_camera_rig.h"

namespace sltune::devices::hw::testing {

// Shows frames by capturing them on a virtual rig: the light path of a real
// rig, with the virtual rig as the optics, the scene and the sensor.
class RenderingProjector final : public Projector {
 public:
  explicit RenderingProjector(Rig* renderer) : renderer_(renderer) {
    const RigDescription d = renderer_->Describe();
    width_ = d.projector_columns;
    height_ = d.projector_rows;
  }
  int width() const override { return width_; }
  int height() const override { return height_; }
  int bit_depth() const override { return 8; }
  std::string name() const override { return "virtual-rig projector"; }
  core::Status Show(std::span<const float> top, std::span<const float> /*strip*/, int strip_rows) override {
    if (strip_rows != 0) return core::FailedPrecondition("the rendering projector draws no frame-code strip (code=0)");
    return Render(top, PatternAxis::kColumns);
  }
  // Row frames over the whole width (what calibration shows).
  core::Status ShowRows(std::span<const float> rows, int first_column, int columns, std::span<const float> /*strip*/,
                        int strip_rows) override {
    if (strip_rows != 0) return core::FailedPrecondition("the rendering projector draws no frame-code strip (code=0)");
    if (first_column != 0 || columns != width_)
      return core::FailedPrecondition("the rendering projector shows rows over its whole width only");
    return Render(rows, PatternAxis::kRows);
  }
  bool can_show_rows() const override { return true; }
  // The scene's scripted pose the frames are rendered at from now on (-1: as
  // it stands): the board moved by hand between a real calibration's poses.
  void SetPose(int pose) { pose_.store(pose); }

  // The image of the frame shown last, as Mono8 (the fake camera's thread).
  void Draw(int width, int height, unsigned char* data) const {
    std::lock_guard lock(mutex_);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const bool inside = x < image_.width && y < image_.height;
        const float v = inside ? image_.pixels[static_cast<std::size_t>(y) * image_.width + x] : 0.0f;
        data[static_cast<std::size_t>(y) * width + x] =
            static_cast<unsigned char>(std::lround(255.0f * std::clamp(v, 0.0f, 1.0f)));
      }
  }

 private:
  core::Status Render(std::span<const float> frame, PatternAxis axis) {
    core::PatternSet one(1, static_cast<int>(frame.size()));
    std::copy(frame.begin(), frame.end(), one.pattern(0).begin());
    auto images = renderer_->Capture("renderer", one, CaptureOptions{axis, pose_.load()});
    if (!images.ok()) return images.status();
    std::lock_guard lock(mutex_);
    image_ = std::move((*images)[0]);
    return core::Status::Ok();
  }

  Rig* renderer_;
  std::atomic<int> pose_{-1};
  int width_ = 0, height_ = 0;
  mutable std::mutex mutex_;
  CameraImage image_;
};

VirtualGenicamRig::~VirtualGenicamRig() {
  rig.reset();
  fake.reset();
  renderer.reset();
}

core::StatusOr<std::unique_ptr<VirtualGenicamRig>> MakeVirtualGenicamRig(std::unique_ptr<Rig> renderer,
                                                                         double lost_ratio) {
  auto out = std::make_unique<VirtualGenicamRig>();
  out->renderer = std::move(renderer);
  SLTUNE_RETURN_IF_ERROR(out->renderer->Acquire("renderer"));
  const RigDescription d = out->renderer->Describe();
  if (d.bit_depth != 8) return core::FailedPrecondition("the virtual camera must have 8 bits (Mono8 is lossless)");
  auto projector = std::make_unique<RenderingProjector>(out->renderer.get());
  RenderingProjector* shown = projector.get();
  out->set_pose = [shown](int pose) { shown->SetPose(pose); };
  auto fake = InProcessFakeCamera::Start([shown](ArvBuffer* buffer, unsigned char* data, ArvPixelFormat format) {
    if (format == ARV_PIXEL_FORMAT_MONO_8)
      shown->Draw(arv_buffer_get_image_width(buffer), arv_buffer_get_image_height(buffer), data);
  });
  if (!fake.ok()) return fake.status();
  out->fake = std::move(*fake);
  out->fake->SetLostRatio(lost_ratio);
  GenicamOptions options;
  options.packet_resend = false;   // the fake camera does not resend
  // Frames come within milliseconds; with lost packets a lost leader is found
  // by the timeout. Lossless, the default: a loaded machine can starve the
  // in-process camera's thread past 200 ms, which would be a discard.
  options.frame_timeout_ms = lost_ratio > 0 ? 200 : GenicamOptions{}.frame_timeout_ms;
  options.max_discards = 30;
  auto camera = OpenGenicamCamera(out->fake->id(), options);
  if (!camera.ok()) return camera.status();
  CameraSettings settings;
  settings.pixel_format = "Mono8";
  settings.width = d.camera_width;
  settings.height = d.camera_height;
  SLTUNE_RETURN_IF_ERROR((*camera)->Configure(settings));
  ProjectorCameraRigOptions rig_options;
  rig_options.kind = "genicam";
  rig_options.spec = "genicam:" + out->fake->id();
  rig_options.code_rows = 0;
  rig_options.settle_frames = 0;
  rig_options.max_latency_frames = 4;
  rig_options.flashes = 3;
  auto rig = CreateProjectorCameraRig(std::move(projector), std::move(*camera), rig_options);
  if (!rig.ok()) return rig.status();
  out->rig = std::move(*rig);
  return out;
}

}  // namespace sltune::devices::hw::testing
