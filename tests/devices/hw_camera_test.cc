// Cameras of hardware rigs (issue 6): the replay camera end to end with files
// written here; libcamera and V4L2 as far as this machine allows (their
// capture tests skip without a camera; their "no camera" errors always run).
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "sltune/devices/backends.h"
#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/rig_spec.h"
#include "sltune/devices/rig.h"
#include "sltune/testing/temp_dir.h"

namespace sltune::devices::hw {
namespace {

namespace fs = std::filesystem;
using core::StatusCode;

// A fresh test folder (sltune::testing::TempDir), named as the replay camera
// takes it: a string.
class TempFolder {
 public:
  explicit TempFolder(const std::string& name) : dir_("sltune_hw_" + name) {}
  std::string str() const { return dir_.path().string(); }
  std::string file(const std::string& name) const { return (dir_.path() / name).string(); }

 private:
  sltune::testing::TempDir dir_;
};

// Writes a w x h image whose pixel (x, y) is value(x, y).
template <typename T>
void WritePng(const std::string& path, int w, int h, int type, T (*value)(int, int)) {
  cv::Mat mat(h, w, type);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) mat.at<T>(y, x) = value(x, y);
  ASSERT_TRUE(cv::imwrite(path, mat)) << path;
}

std::uint8_t Ramp8(int x, int y) { return static_cast<std::uint8_t>((x * 7 + y * 13) % 256); }
std::uint16_t Ramp16(int x, int y) { return static_cast<std::uint16_t>((x * 977 + y * 3001) % 65536); }
std::uint16_t Ramp12(int x, int y) { return static_cast<std::uint16_t>((x * 97 + y * 301) % 4096); }

TEST(HwReplayCamera, ReadsEightAndSixteenBitPngsInNameOrder) {
  TempFolder folder("replay_order");
  constexpr int kW = 40, kH = 30;
  // Written out of order: name order decides, and non-PNG files are ignored.
  WritePng<std::uint16_t>(folder.file("frame_002.png"), kW, kH, CV_16UC1, Ramp16);
  WritePng<std::uint8_t>(folder.file("frame_001.png"), kW, kH, CV_8UC1, Ramp8);
  std::ofstream(folder.file("notes.txt")) << "not an image\n";
  cv::Mat colour(kH, kW, CV_8UC3, cv::Scalar(50, 50, 50));  // grey in BGR: luminance 50
  ASSERT_TRUE(cv::imwrite(folder.file("frame_003.png"), colour));

  auto files = ListReplayImages(folder.str());
  ASSERT_TRUE(files.ok()) << files.status().ToString();
  EXPECT_EQ(*files, (std::vector<std::string>{"frame_001.png", "frame_002.png", "frame_003.png"}));

  auto camera = OpenReplayCamera(folder.str());
  ASSERT_TRUE(camera.ok()) << camera.status().ToString();
  ASSERT_TRUE((*camera)->Configure({}).ok());
  EXPECT_EQ((*camera)->format().width, kW);
  EXPECT_EQ((*camera)->format().height, kH);
  ASSERT_TRUE((*camera)->Start().ok());

  auto first = (*camera)->Grab();
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  EXPECT_EQ(first->image.bit_depth, 8);
  EXPECT_EQ(first->sequence, 0u);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      ASSERT_EQ(first->image.pixels[static_cast<std::size_t>(y) * kW + x], static_cast<float>(Ramp8(x, y)) / 255.0f);

  auto second = (*camera)->Grab();
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  EXPECT_EQ(second->image.bit_depth, 16);
  EXPECT_EQ(second->sequence, 1u);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      ASSERT_EQ(second->image.pixels[static_cast<std::size_t>(y) * kW + x],
                static_cast<float>(Ramp16(x, y)) / 65535.0f);

  auto third = (*camera)->Grab();
  ASSERT_TRUE(third.ok()) << third.status().ToString();
  EXPECT_EQ(third->image.pixels[0], 50.0f / 255.0f);

  auto past_end = (*camera)->Grab();
  ASSERT_FALSE(past_end.ok());
  EXPECT_EQ(past_end.status().code(), StatusCode::kOutOfRange);
  EXPECT_NE(past_end.status().message().find("loop=1"), std::string::npos) << past_end.status().message();
  EXPECT_TRUE((*camera)->Stop().ok());
}

TEST(HwReplayCamera, SensorBitDepthAndLoop) {
  TempFolder folder("replay_bits");
  constexpr int kW = 16, kH = 8;
  WritePng<std::uint16_t>(folder.file("a.png"), kW, kH, CV_16UC1, Ramp12);
  ReplayOptions options;
  options.bit_depth = 12;
  options.loop = true;
  auto camera = OpenReplayCamera(folder.str(), options);
  ASSERT_TRUE(camera.ok());
  ASSERT_TRUE((*camera)->Configure({}).ok());
  EXPECT_EQ((*camera)->format().bit_depth, 12);
  for (int i = 0; i < 3; ++i) {  // one file, looped
    auto frame = (*camera)->Grab();
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    EXPECT_EQ(frame->image.pixels[5], static_cast<float>(Ramp12(5, 0)) / 4095.0f);
    EXPECT_EQ(frame->sequence, static_cast<std::uint64_t>(i));
  }
  // 16-bit values above 12-bit full scale: refused, naming the file.
  WritePng<std::uint16_t>(folder.file("b.png"), kW, kH, CV_16UC1, Ramp16);
  auto strict = OpenReplayCamera(folder.str(), options);
  ASSERT_TRUE(strict.ok());
  ASSERT_TRUE((*strict)->Configure({}).ok());
  ASSERT_TRUE((*strict)->Grab().ok());
  auto too_bright = (*strict)->Grab();
  ASSERT_FALSE(too_bright.ok());
  EXPECT_NE(too_bright.status().message().find("b.png"), std::string::npos) << too_bright.status().message();
  EXPECT_NE(too_bright.status().message().find("12-bit"), std::string::npos) << too_bright.status().message();
}

TEST(HwReplayCamera, MissingOrEmptyFolderIsAClearError) {
  auto missing = OpenReplayCamera("/nonexistent/sltune-replay");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/nonexistent/sltune-replay"), std::string::npos);
  TempFolder empty("replay_empty");
  auto none = OpenReplayCamera(empty.str());
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), StatusCode::kNotFound);
  EXPECT_NE(none.status().message().find("*.png"), std::string::npos) << none.status().message();
  // A size that does not match the files.
  WritePng<std::uint8_t>(empty.file("a.png"), 8, 4, CV_8UC1, Ramp8);
  auto camera = OpenReplayCamera(empty.str());
  ASSERT_TRUE(camera.ok());
  CameraSettings settings;
  settings.width = 640;
  settings.height = 480;
  EXPECT_EQ((*camera)->Configure(settings).code(), StatusCode::kInvalidArgument);
}

TEST(HwReplayRig, CreateRigReplaysACapture) {
  TempFolder folder("replay_rig");
  constexpr int kW = 24, kH = 12;
  for (int i = 0; i < 4; ++i) {
    cv::Mat mat(kH, kW, CV_8UC1, cv::Scalar(10 * (i + 1)));
    ASSERT_TRUE(cv::imwrite(folder.file("img" + std::to_string(i) + ".png"), mat));
  }
  const std::string spec = "replay:" + folder.str() + "?columns=64&rows=32";
  auto rig = CreateRig(spec);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  const RigDescription d = (*rig)->Describe();
  EXPECT_EQ(d.kind, "replay");
  EXPECT_EQ(d.spec, spec);
  EXPECT_EQ(d.projector_columns, 64);
  EXPECT_EQ(d.projector_rows, 32);
  EXPECT_EQ(d.camera_width, kW);
  EXPECT_EQ(d.camera_height, kH);
  EXPECT_EQ(d.bit_depth, 8);
  // The same state machine as every rig.
  EXPECT_EQ((*rig)->Capture("alice", core::PatternSet(3, 64)).status().code(), StatusCode::kFailedPrecondition);
  ASSERT_TRUE((*rig)->Acquire("alice").ok());
  EXPECT_EQ((*rig)->Acquire("bob").code(), StatusCode::kFailedPrecondition);
  auto images = (*rig)->Capture("alice", core::PatternSet(3, 64));
  ASSERT_TRUE(images.ok()) << images.status().ToString();
  ASSERT_EQ(images->size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ((*images)[i].pixels[7], static_cast<float>(10 * (i + 1)) / 255.0f);
  // One image left: a capture of two runs out, fails cleanly, the rig stays usable.
  auto short_capture = (*rig)->Capture("alice", core::PatternSet(2, 64));
  EXPECT_EQ(short_capture.status().code(), StatusCode::kOutOfRange);
  EXPECT_EQ((*rig)->state(), RigState::kAcquired);
  EXPECT_TRUE((*rig)->Release("alice").ok());
}

// A build without the backend (SLTUNE_WITH_LIBCAMERA=OFF) has only its stub,
// which backends_test.cc checks.
constexpr const char* kNoLibcamera = "built without the libcamera backend (SLTUNE_WITH_LIBCAMERA=OFF)";

TEST(HwLibcamera, NoCameraIsAClearError) {
  if (!kWithLibcamera) GTEST_SKIP() << kNoLibcamera;
  auto ids = ListLibcameraCameras();
  ASSERT_TRUE(ids.ok()) << ids.status().ToString();
  auto camera = OpenLibcameraCamera("sltune-no-such-camera");
  ASSERT_FALSE(camera.ok());
  EXPECT_EQ(camera.status().code(), StatusCode::kNotFound);
  const std::string& message = camera.status().message();
  EXPECT_NE(message.find("libcamera: no camera with id 'sltune-no-such-camera' (found: "), std::string::npos)
      << message;
  if (ids->empty()) {
    EXPECT_NE(message.find("(found: none)"), std::string::npos) << message;
    // An index past the end is the same error, never a crash.
    auto by_index = CreateRig("libcamera:0?display=:0");
    ASSERT_FALSE(by_index.ok());
    EXPECT_EQ(by_index.status().code(), StatusCode::kNotFound);
    EXPECT_NE(by_index.status().message().find("libcamera: no camera with id '0' (found: none)"), std::string::npos)
        << by_index.status().message();
  }
  // Only one CameraManager may exist per process: asking again reuses it.
  auto again = ListLibcameraCameras();
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *ids);
}

TEST(HwLibcamera, CapturesFramesFromTheFirstCamera) {
  if (!kWithLibcamera) GTEST_SKIP() << kNoLibcamera;
  auto ids = ListLibcameraCameras();
  ASSERT_TRUE(ids.ok()) << ids.status().ToString();
  if (ids->empty()) GTEST_SKIP() << "no libcamera camera on this machine (libcamera lists none)";
  auto camera = OpenLibcameraCamera((*ids)[0]);
  ASSERT_TRUE(camera.ok()) << camera.status().ToString();
  ASSERT_TRUE((*camera)->Configure({}).ok());
  const CameraFormat format = (*camera)->format();
  EXPECT_GT(format.width, 0);
  EXPECT_GE(format.bit_depth, 8);
  ASSERT_TRUE((*camera)->Start().ok());
  std::uint64_t previous = 0;
  for (int i = 0; i < 3; ++i) {
    auto frame = (*camera)->Grab();
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    EXPECT_EQ(frame->image.width, format.width);
    if (i > 0) {
      EXPECT_GT(frame->sequence, previous);
    }
    previous = frame->sequence;
    for (float v : frame->image.pixels) ASSERT_TRUE(v >= 0.0f && v <= 1.0f);
  }
  EXPECT_TRUE((*camera)->Stop().ok());
}

TEST(HwV4l2, NoDeviceIsAClearError) {
  auto camera = OpenV4l2Camera("/dev/video-sltune-none");
  ASSERT_FALSE(camera.ok());
  EXPECT_EQ(camera.status().code(), StatusCode::kNotFound);
  EXPECT_NE(camera.status().message().find("v4l2: no camera at '/dev/video-sltune-none' (a V4L2 camera is a "
                                           "character device such as /dev/video0; found: "),
            std::string::npos)
      << camera.status().message();
  if (ListV4l2Devices().empty()) {
    EXPECT_NE(camera.status().message().find("; found: none)"), std::string::npos) << camera.status().message();
  }
  // An index names /dev/videoN.
  if (!fs::exists("/dev/video97")) {
    auto by_index = OpenV4l2Camera("97");
    ASSERT_FALSE(by_index.ok());
    EXPECT_NE(by_index.status().message().find("'/dev/video97'"), std::string::npos);
  }
}

TEST(HwV4l2, CapturesFramesFromTheFirstDevice) {
  const std::vector<std::string> devices = ListV4l2Devices();
  if (devices.empty()) GTEST_SKIP() << "no V4L2 device on this machine (no /dev/video*)";
  auto camera = OpenV4l2Camera(devices[0]);
  ASSERT_TRUE(camera.ok()) << camera.status().ToString();
  core::Status configured = (*camera)->Configure({});
  if (!configured.ok()) GTEST_SKIP() << devices[0] << " is not a usable capture device: " << configured.ToString();
  ASSERT_TRUE((*camera)->Start().ok());
  auto frame = (*camera)->Grab();
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  EXPECT_EQ(frame->image.width, (*camera)->format().width);
  EXPECT_TRUE((*camera)->Stop().ok());
}

}  // namespace
}  // namespace sltune::devices::hw
