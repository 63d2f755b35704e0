// A projector-camera rig whose camera is a GenICam camera on GigE Vision:
// Aravis's fake camera in this process, drawing each frame from the frame
// the projector stand-in shows (1:1, 8 bits), through GVCP control and GVSP
// streaming on loopback. The rig's set-up (latency, frame code) and its
// software-triggered captures run as on a real rig; lost packets are
// dropped by the camera, counted by the rig, never handed out.
#include <gtest/gtest.h>

#include <cmath>
#include <mutex>
#include <random>

#include "fake_gv_camera.h"
#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/projector.h"
#include "sltune/devices/hw/projector_camera_rig.h"

namespace sltune::devices::hw {
namespace {

using testing::InProcessFakeCamera;

constexpr int kWidth = 256, kHeight = 64;

// What the projector shows, for the fake camera to draw.
class ShownFrame {
 public:
  void Set(std::vector<float> frame) {
    std::lock_guard lock(mutex_);
    frame_ = std::move(frame);
  }
  // Mono8 (x, y) of a width x height camera image, 1:1 with the projector.
  void Draw(int width, int height, unsigned char* data) const {
    std::lock_guard lock(mutex_);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const float v = frame_.empty() || x >= kWidth || y >= kHeight
                            ? 0.0f
                            : frame_[static_cast<std::size_t>(y) * kWidth + x];
        data[static_cast<std::size_t>(y) * width + x] =
            static_cast<unsigned char>(std::lround(255.0f * std::clamp(v, 0.0f, 1.0f)));
      }
  }

 private:
  mutable std::mutex mutex_;
  std::vector<float> frame_;
};

class StandInProjector final : public Projector {
 public:
  explicit StandInProjector(ShownFrame* shown) : shown_(shown) {}
  int width() const override { return kWidth; }
  int height() const override { return kHeight; }
  int bit_depth() const override { return 8; }
  std::string name() const override { return "stand-in"; }
  core::Status Show(std::span<const float> top, std::span<const float> strip, int strip_rows) override {
    std::vector<float> frame(static_cast<std::size_t>(kWidth) * kHeight);
    for (int y = 0; y < kHeight; ++y) {
      const std::span<const float> row = y < kHeight - strip_rows ? top : strip;
      std::copy(row.begin(), row.end(), frame.begin() + static_cast<std::ptrdiff_t>(y) * kWidth);
    }
    shown_->Set(std::move(frame));
    return core::Status::Ok();
  }
  core::Status ShowRows(std::span<const float>, int, int, std::span<const float>, int) override {
    return core::FailedPrecondition("the stand-in shows columns only");
  }
  bool can_show_rows() const override { return false; }

 private:
  ShownFrame* shown_;
};

struct GenicamRig {
  ShownFrame shown;
  std::unique_ptr<InProcessFakeCamera> fake;
  std::unique_ptr<Rig> rig;
};

std::unique_ptr<GenicamRig> MakeRig(double lost_ratio) {
  auto out = std::make_unique<GenicamRig>();
  ShownFrame* shown = &out->shown;
  auto fake = InProcessFakeCamera::Start([shown](ArvBuffer* buffer, unsigned char* data, ArvPixelFormat format) {
    if (format == ARV_PIXEL_FORMAT_MONO_8)
      shown->Draw(arv_buffer_get_image_width(buffer), arv_buffer_get_image_height(buffer), data);
  });
  EXPECT_TRUE(fake.ok()) << fake.status().ToString();
  if (!fake.ok()) return nullptr;
  out->fake = std::move(*fake);
  out->fake->SetLostRatio(lost_ratio);
  GenicamOptions options;
  options.packet_resend = false;  // the fake camera does not resend
  options.max_discards = 30;
  // Frames come within milliseconds; with lost packets a lost leader is found
  // by the timeout. Without losses the default: a loaded machine (ctest -j2)
  // can starve the in-process camera's thread for longer than 200 ms, and a
  // frame timed out then is a discard the lossless test does not expect.
  options.frame_timeout_ms = lost_ratio > 0 ? 200 : GenicamOptions{}.frame_timeout_ms;
  auto camera = OpenGenicamCamera(out->fake->id(), options);
  EXPECT_TRUE(camera.ok()) << camera.status().ToString();
  if (!camera.ok()) return nullptr;
  CameraSettings settings;
  settings.pixel_format = "Mono8";
  settings.width = kWidth;
  settings.height = kHeight;
  const core::Status configured = (*camera)->Configure(settings);
  EXPECT_TRUE(configured.ok()) << configured.ToString();
  ProjectorCameraRigOptions rig_options;
  rig_options.kind = "genicam";
  rig_options.spec = "genicam:" + out->fake->id();
  rig_options.code_rows = 8;
  rig_options.max_latency_frames = 4;
  rig_options.flashes = 3;
  auto rig = CreateProjectorCameraRig(std::make_unique<StandInProjector>(&out->shown), std::move(*camera), rig_options);
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  if (!rig.ok()) return nullptr;
  out->rig = std::move(*rig);
  return out;
}

core::PatternSet RandomPatterns(int k, std::uint32_t seed) {
  core::PatternSet patterns(k, kWidth);
  std::mt19937 random(seed);
  std::uniform_real_distribution<float> value(0.0f, 1.0f);
  for (float& v : patterns.values()) v = value(random);
  return patterns;
}

// Pixels above the code strip that do not read as the pattern (8-bit exact).
int Mismatches(const CameraImage& image, std::span<const float> pattern) {
  int wrong = 0;
  for (int y = 0; y < kHeight - 8; ++y)
    for (int x = 0; x < kWidth; ++x) {
      const float expected = static_cast<float>(std::lround(255.0f * pattern[static_cast<std::size_t>(x)])) / 255.0f;
      wrong += std::abs(image.pixels[static_cast<std::size_t>(y) * image.width + x] - expected) > 1e-6f;
    }
  return wrong;
}

TEST(GenicamRig, SoftwareTriggeredCapturesThroughGigEVision) {
  auto made = MakeRig(0);
  ASSERT_NE(made, nullptr);
  Rig& rig = *made->rig;
  const RigDescription d = rig.Describe();
  EXPECT_EQ(d.kind, "genicam");
  EXPECT_EQ(d.projector_columns, kWidth);
  EXPECT_EQ(d.projector_rows, kHeight - 8);
  EXPECT_EQ(d.camera_width, kWidth);
  EXPECT_EQ(d.bit_depth, 8);
  auto before = ProjectorCameraRigStatsOf(rig);
  ASSERT_TRUE(before.ok());
  // Triggered after the pattern is shown, the camera's next frame shows it.
  EXPECT_EQ(before->latency_frames, 0) << before->ToString();
  EXPECT_GT(before->code_pixels, 0);
  ASSERT_TRUE(rig.Acquire("test").ok());
  const core::PatternSet patterns = RandomPatterns(6, 7);
  auto images = rig.Capture("test", patterns);
  ASSERT_TRUE(images.ok()) << images.status().ToString();
  ASSERT_EQ(images->size(), 6u);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(Mismatches((*images)[static_cast<std::size_t>(k)], patterns.pattern(k)), 0) << k;
  auto stats = ProjectorCameraRigStatsOf(rig);
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->patterns, 6);
  EXPECT_EQ(stats->dropped_frames, 0) << stats->ToString();
  EXPECT_EQ(stats->camera_discarded_frames, 0);
  // Frame ids are GigE Vision's 16-bit block ids here: they may wrap.
  EXPECT_NE(stats->last_sequence, before->last_sequence);
  EXPECT_GT(stats->last_timestamp_ns, 0);
  EXPECT_EQ(rig.capture_stats().dropped, 0);
  ASSERT_TRUE(rig.Release("test").ok());
}

TEST(GenicamRig, LostPacketsAreCountedAndNeverReachTheImages) {
  // 256 x 64 Mono8 frames are 12 GVSP data packets plus leader and trailer:
  // at 3 % loss about a third of the frames arrive incomplete.
  auto made = MakeRig(0.03);
  ASSERT_NE(made, nullptr);
  Rig& rig = *made->rig;
  ASSERT_TRUE(rig.Acquire("test").ok());
  const core::PatternSet patterns = RandomPatterns(16, 11);
  auto images = rig.Capture("test", patterns);
  ASSERT_TRUE(images.ok()) << images.status().ToString();
  for (int k = 0; k < 16; ++k)
    EXPECT_EQ(Mismatches((*images)[static_cast<std::size_t>(k)], patterns.pattern(k)), 0) << "pattern " << k;
  auto stats = ProjectorCameraRigStatsOf(rig);
  ASSERT_TRUE(stats.ok());
  // 32 grabs (settle 1) with P(incomplete) about 0.35: none dropped would be a 1-in-a-million run.
  EXPECT_GT(stats->camera_discarded_frames, 0) << stats->ToString();
  EXPECT_GT(stats->retried_patterns, 0) << stats->ToString();
  const CaptureStats counted = rig.capture_stats();
  EXPECT_EQ(counted.frames, 16);
  EXPECT_EQ(counted.dropped, stats->dropped_frames);
  EXPECT_EQ(counted.retried, stats->retried_patterns);
  std::printf("lost packets 3 %%: 16 patterns, %lld frames dropped by the camera, %lld patterns retried\n",
              stats->camera_discarded_frames, stats->retried_patterns);
  ASSERT_TRUE(rig.Release("test").ok());
}

}  // namespace
}  // namespace sltune::devices::hw
