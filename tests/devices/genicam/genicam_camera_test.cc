// The GenICam camera against Aravis's simulator as a process
// (arv-fake-gv-camera-0.8): discovery, features and their ranges, formats,
// software-triggered frame ids, lost packets, and the camera killed while
// streaming (failing at once, reopened when it comes back, or failing after
// the reconnect budget). The simulator draws a diagonal ramp that moves with the frame
// id: at gain 0 and its default exposure, Mono8 pixel (x, y) of frame f is
// (x + y + f) mod 255, so every frame returned is checked exactly against
// its own id (a frame patched together from two, or with lost packets,
// fails that check).
#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <thread>

#include "fake_gv_camera.h"
#include "sltune/core/format_number.h"
#include "sltune/devices/cancellation.h"
#include "sltune/devices/hw/camera.h"
#include "sltune/devices/hw/discovery.h"

namespace sltune::devices::hw {
namespace {

using core::StatusCode;
using testing::FakeCameraProcess;

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// Pixels of a Mono8 frame that differ from the simulator's ramp for its id.
int RampMismatches(const CameraFrame& frame) {
  int wrong = 0;
  for (int y = 0; y < frame.image.height; ++y)
    for (int x = 0; x < frame.image.width; ++x) {
      const float expected = static_cast<float>((x + y + frame.sequence) % 255) / 255.0f;
      wrong += frame.image.pixels[static_cast<std::size_t>(y) * frame.image.width + x] != expected;
    }
  return wrong;
}

struct Opened {
  std::unique_ptr<FakeCameraProcess> simulator;
  std::unique_ptr<Camera> camera;
};

Opened OpenSimulated(const GenicamOptions& options, double lost_per_thousand = 0) {
  Opened out;
  auto simulator = FakeCameraProcess::Start(lost_per_thousand);
  EXPECT_TRUE(simulator.ok()) << simulator.status().ToString();
  if (!simulator.ok()) return out;
  out.simulator = std::move(*simulator);
  auto camera = OpenGenicamCamera(out.simulator->id(), options);
  EXPECT_TRUE(camera.ok()) << camera.status().ToString();
  if (camera.ok()) out.camera = std::move(*camera);
  return out;
}

CameraSettings SmallMono8() {
  CameraSettings settings;
  settings.pixel_format = "Mono8";
  settings.width = 64;
  settings.height = 48;
  return settings;
}

// The simulator's camera configured SmallMono8 and streaming, with a first
// frame grabbed (camera null when any step failed, which the test has seen).
Opened OpenStreaming(const GenicamOptions& options) {
  Opened opened = OpenSimulated(options);
  if (!opened.camera) return opened;
  const core::Status configured = opened.camera->Configure(SmallMono8());
  const core::Status started = configured.ok() ? opened.camera->Start() : configured;
  const bool grabbed = started.ok() && opened.camera->Grab().ok();
  EXPECT_TRUE(started.ok()) << started.ToString();
  EXPECT_TRUE(grabbed) << "the first grab";
  if (!grabbed) opened.camera.reset();
  return opened;
}

TEST(GenicamCamera, DiscoveryListsTheSimulator) {
  auto simulator = FakeCameraProcess::Start();
  ASSERT_TRUE(simulator.ok()) << simulator.status().ToString();
  auto found = ListGenicamCameras();
  ASSERT_TRUE(found.ok()) << found.status().ToString();
  const GenicamDeviceInfo* info = nullptr;
  for (const GenicamDeviceInfo& each : *found)
    if (each.id == (*simulator)->id()) info = &each;
  ASSERT_NE(info, nullptr) << "discovery did not list " << (*simulator)->id();
  EXPECT_EQ(info->vendor, "Aravis");
  EXPECT_EQ(info->model, "Fake");
  EXPECT_EQ(info->address, "127.0.0.1");
  EXPECT_EQ(info->protocol, "GigEVision");
  EXPECT_EQ("Aravis-Fake-" + info->serial, info->id);
  // The daemon's table has it too, with the spec prefix that opens it.
  const CameraDiscovery all = DiscoverCameras();
  bool listed = false;
  for (const DiscoveredCamera& camera : all.cameras)
    listed = listed || (camera.kind == "genicam" && camera.id == info->id && Contains(camera.description, "Aravis Fake"));
  EXPECT_TRUE(listed);
  // By serial too; a name discovery does not know is NOT_FOUND naming what it found.
  EXPECT_TRUE(OpenGenicamCamera(info->serial).ok());
  auto missing = OpenGenicamCamera("Aravis-Fake-nosuch");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(missing.status().message(), info->id)) << missing.status().message();
}

TEST(GenicamCamera, FormatsTheSimulatorOffers) {
  Opened opened = OpenSimulated({});
  ASSERT_NE(opened.camera, nullptr);
  Camera& camera = *opened.camera;
  // Unasked, the deepest mono format it has.
  ASSERT_TRUE(camera.Configure({}).ok());
  EXPECT_EQ(camera.format().pixel_format, "Mono16");
  EXPECT_EQ(camera.format().bit_depth, 16);
  EXPECT_EQ(camera.format().width, 512);
  CameraSettings mono8 = SmallMono8();
  ASSERT_TRUE(camera.Configure(mono8).ok());
  EXPECT_EQ(camera.format().bit_depth, 8);
  EXPECT_EQ(camera.format().width, 64);
  EXPECT_EQ(camera.format().height, 48);
  CameraSettings bayer = SmallMono8();
  bayer.pixel_format = "BayerRG8";
  ASSERT_TRUE(camera.Configure(bayer).ok());
  EXPECT_EQ(camera.format().width, 32);  // 2 x 2 cells
  EXPECT_EQ(camera.format().height, 24);
  ASSERT_TRUE(camera.Start().ok());
  auto frame = camera.Grab();
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  EXPECT_EQ(frame->image.width, 32);
  ASSERT_TRUE(camera.Stop().ok());
  // What it lacks, and what sltune cannot turn into luminance.
  CameraSettings packed = SmallMono8();
  packed.pixel_format = "Mono10p";
  const core::Status lacks = camera.Configure(packed);
  EXPECT_EQ(lacks.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(lacks.message(), "PixelFormat offers")) << lacks.message();
  EXPECT_TRUE(Contains(lacks.message(), "Mono16")) << lacks.message();
  CameraSettings rgb = SmallMono8();
  rgb.pixel_format = "RGB8";
  const core::Status colour = camera.Configure(rgb);
  EXPECT_EQ(colour.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(colour.message(), "not one sltune turns into luminance")) << colour.message();
}

TEST(GenicamCamera, FeaturesOutsideTheCamerasRangeAreNamed) {
  Opened opened = OpenSimulated({});
  ASSERT_NE(opened.camera, nullptr);
  const std::string id = opened.simulator->id();
  CameraSettings slow = SmallMono8();
  slow.exposure_us = 20e6;
  const core::Status exposure = opened.camera->Configure(slow);
  EXPECT_EQ(exposure.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(exposure.message(), "ExposureTimeAbs")) << exposure.message();  // the simulator's name for it
  const std::string xml_range = "[10, " + core::FormatNumber(10e6) + "]";  // what the simulator's XML gives
  EXPECT_TRUE(Contains(exposure.message(), xml_range)) << exposure.message();
  EXPECT_TRUE(Contains(exposure.message(), "exposure=" + core::FormatNumber(20e6))) << exposure.message();
  // The auto features it has are switched off, and say so.
  ASSERT_TRUE(opened.camera->Configure(SmallMono8()).ok());
  bool gain_auto_off = false;
  for (const std::string& note : opened.camera->format().notes) gain_auto_off = gain_auto_off || note == "GainAuto Off";
  EXPECT_TRUE(gain_auto_off);
  auto expect_refused = [&](const GenicamOptions& options, const std::vector<std::string>& parts) {
    auto camera = OpenGenicamCamera(id, options);
    ASSERT_TRUE(camera.ok()) << camera.status().ToString();
    const core::Status configured = (*camera)->Configure(SmallMono8());
    EXPECT_EQ(configured.code(), StatusCode::kInvalidArgument) << configured.ToString();
    for (const std::string& part : parts) EXPECT_TRUE(Contains(configured.message(), part)) << configured.message();
  };
  opened.camera.reset();  // one controller at a time
  GenicamOptions gain;
  gain.gain = 11;
  expect_refused(gain, {"GainRaw", "[0, 10]", "gain=11"});
  gain.gain = 2.5;
  expect_refused(gain, {"GainRaw", "whole numbers"});
  GenicamOptions black;
  black.black_level = 4;
  expect_refused(black, {"black_level=4", "BlackLevel, BlackLevelRaw"});
  GenicamOptions line;
  line.trigger = GenicamOptions::Trigger::kHardware;
  line.trigger_line = "Line7";
  expect_refused(line, {"TriggerSource offers", "Line0", "Software", "Line7"});
  // Exposure at run time: the range the camera reports, and values outside it refused.
  auto camera = OpenGenicamCamera(id);
  ASSERT_TRUE(camera.ok());
  ASSERT_TRUE((*camera)->Configure(SmallMono8()).ok());
  auto range = (*camera)->exposure_us();
  ASSERT_TRUE(range.ok()) << range.status().ToString();
  EXPECT_EQ(range->min, 10);
  EXPECT_EQ(range->max, 10e6);
  EXPECT_EQ((*camera)->SetExposureUs(-1).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ((*camera)->SetExposureUs(std::nan("")).code(), StatusCode::kInvalidArgument);
  ASSERT_TRUE((*camera)->SetExposureUs(5000).ok());
  EXPECT_EQ((*camera)->exposure_us()->value, 5000);
}

TEST(GenicamCamera, SoftwareTriggerGivesConsecutiveFrameIds) {
  Opened opened = OpenSimulated({});
  ASSERT_NE(opened.camera, nullptr);
  Camera& camera = *opened.camera;
  ASSERT_TRUE(camera.Configure(SmallMono8()).ok());
  ASSERT_TRUE(camera.Start().ok());
  std::vector<CameraFrame> frames;
  for (int i = 0; i < 8; ++i) {
    auto frame = camera.Grab();
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    frames.push_back(std::move(*frame));
  }
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].discarded, 0);
    EXPECT_EQ(RampMismatches(frames[i]), 0) << "frame " << frames[i].sequence;
    EXPECT_GT(frames[i].timestamp_ns, 0);
    if (i == 0) continue;
    EXPECT_EQ(frames[i].sequence, frames[i - 1].sequence + 1);  // one frame per trigger, none lost
    EXPECT_GT(frames[i].timestamp_ns, frames[i - 1].timestamp_ns);
  }
  ASSERT_TRUE(camera.Stop().ok());
  // Free-running: frames in order, whatever their spacing.
  auto free_camera = std::move(opened.camera);
  free_camera.reset();
  GenicamOptions free_running;
  free_running.trigger = GenicamOptions::Trigger::kFree;
  auto reopened = OpenGenicamCamera(opened.simulator->id(), free_running);
  ASSERT_TRUE(reopened.ok()) << reopened.status().ToString();
  ASSERT_TRUE((*reopened)->Configure(SmallMono8()).ok());
  ASSERT_TRUE((*reopened)->Start().ok());
  std::uint64_t last = 0;
  for (int i = 0; i < 3; ++i) {
    auto frame = (*reopened)->Grab();
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    EXPECT_GT(frame->sequence, last);
    EXPECT_EQ(RampMismatches(*frame), 0);
    last = frame->sequence;
  }
}

TEST(GenicamCamera, LostPacketsAreGrabbedAgainNeverReturned) {
  GenicamOptions options;
  options.packet_resend = false;  // the simulator does not resend
  options.max_discards = 40;
  // A frame whose leader or every packet was lost never completes: it is
  // found by the timeout. The simulator answers a trigger within 40 ms.
  options.frame_timeout_ms = 300;
  Opened opened = OpenSimulated(options, /*lost_per_thousand=*/100);
  ASSERT_NE(opened.camera, nullptr);
  ASSERT_TRUE(opened.camera->Configure(SmallMono8()).ok());
  ASSERT_TRUE(opened.camera->Start().ok());
  int discarded = 0;
  const int grabs = 20;
  for (int i = 0; i < grabs; ++i) {
    auto frame = opened.camera->Grab();
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    EXPECT_EQ(RampMismatches(*frame), 0) << "frame " << frame->sequence << " is not the simulator's frame";
    discarded += frame->discarded;
  }
  // Frames of 4 GVSP packets plus leader and trailer at 10 % loss: about 40 %
  // arrive incomplete; none of 20 + discarded would happen once in 1e7 runs.
  EXPECT_GT(discarded, 0);
  std::printf("lost packets 100/1000: %d grabs, %d frames discarded and grabbed again\n", grabs, discarded);
}

TEST(GenicamCamera, AKilledCameraFailsTheGrabClearly) {
  GenicamOptions options;
  options.frame_timeout_ms = 500;
  options.reconnect_s = 0;  // fail at once
  Opened opened = OpenStreaming(options);
  ASSERT_NE(opened.camera, nullptr);
  opened.simulator->Kill();
  auto frame = opened.camera->Grab();
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.status().code(), StatusCode::kFailedPrecondition) << frame.status().ToString();
  EXPECT_TRUE(Contains(frame.status().message(), "stopped answering")) << frame.status().message();
  EXPECT_TRUE(Contains(frame.status().message(), opened.simulator->id())) << frame.status().message();
  // And stays failed, without hanging, until it is opened again.
  EXPECT_FALSE(opened.camera->Grab().ok());
}

TEST(GenicamCamera, AKilledCameraThatComesBackIsOpenedAgainAsItWasAndTheGrabDoneAgain) {
  GenicamOptions options;
  options.frame_timeout_ms = 500;
  options.reconnect_s = 30;
  Opened opened = OpenStreaming(options);
  ASSERT_NE(opened.camera, nullptr);
  const auto exposure = opened.camera->exposure_us();
  ASSERT_TRUE(exposure.ok()) << exposure.status().ToString();
  const double set = exposure->value == 20000 ? 30000 : 20000;  // not what a fresh simulator starts at
  ASSERT_TRUE(opened.camera->SetExposureUs(set).ok());
  ASSERT_TRUE(opened.camera->Grab().ok());

  opened.simulator->Kill();
  std::thread comes_back([&] {
    std::this_thread::sleep_for(std::chrono::seconds(2));
    EXPECT_TRUE(opened.simulator->Restart().ok());
  });
  auto frame = opened.camera->Grab();  // fails over to the restarted camera
  comes_back.join();
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  EXPECT_EQ(frame->image.width, 64);
  EXPECT_EQ(frame->image.height, 48);
  const auto after = opened.camera->exposure_us();
  ASSERT_TRUE(after.ok()) << after.status().ToString();
  EXPECT_DOUBLE_EQ(after->value, set) << "the exposure set before is set again";
  // Back at the simulator's own exposure, its frames are its exact ramp again.
  ASSERT_TRUE(opened.camera->SetExposureUs(exposure->value).ok());
  auto ramp = opened.camera->Grab();
  ASSERT_TRUE(ramp.ok()) << ramp.status().ToString();
  EXPECT_EQ(RampMismatches(*ramp), 0) << "frame " << ramp->sequence;
}

TEST(GenicamCamera, ACameraThatStaysGoneFailsAfterTheReconnectBudgetAndALaterGrabFindsItBack) {
  GenicamOptions options;
  options.frame_timeout_ms = 500;
  options.reconnect_s = 2;
  Opened opened = OpenStreaming(options);
  ASSERT_NE(opened.camera, nullptr);
  opened.simulator->Kill();
  auto frame = opened.camera->Grab();
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.status().code(), StatusCode::kFailedPrecondition) << frame.status().ToString();
  const std::string message = frame.status().message();
  EXPECT_TRUE(Contains(message, "stopped answering")) << message;
  EXPECT_TRUE(Contains(message, "not back within reconnect = 2 s")) << message;
  EXPECT_TRUE(Contains(message, "attempt(s) to open it again; the last: ")) << message;
  std::printf("camera gone for good: %s\n", message.c_str());
  // Closed: the calls say so; the next grab tries again, and finds it when it is back.
  EXPECT_EQ(opened.camera->exposure_us().status().message(), message);
  auto again = opened.camera->Grab();
  ASSERT_FALSE(again.ok());
  EXPECT_TRUE(Contains(again.status().message(), "stopped answering")) << again.status().message();
  EXPECT_TRUE(Contains(again.status().message(), "not back within reconnect = 2 s")) << again.status().message();
  ASSERT_TRUE(opened.simulator->Restart().ok());
  auto back = opened.camera->Grab();
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(RampMismatches(*back), 0) << "frame " << back->sequence;
}

TEST(GenicamCamera, ACancellationEndsTheReconnect) {
  GenicamOptions options;
  options.frame_timeout_ms = 500;
  options.reconnect_s = 600;
  options.cancellation = std::make_shared<Cancellation>();
  Opened opened = OpenStreaming(options);
  ASSERT_NE(opened.camera, nullptr);
  opened.simulator->Kill();
  std::thread shutdown([&] {
    std::this_thread::sleep_for(std::chrono::seconds(6));  // inside the reconnect's back-off
    options.cancellation->Cancel("the daemon is shutting down");
  });
  const auto start = std::chrono::steady_clock::now();
  auto frame = opened.camera->Grab();
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  shutdown.join();
  ASSERT_FALSE(frame.ok());
  EXPECT_TRUE(Contains(frame.status().message(), "cancelled: the daemon is shutting down")) << frame.status().message();
  EXPECT_LT(waited, 60) << "a 600 s reconnect ended by the cancellation";
}

TEST(GenicamCamera, TheReconnectBudgetIsCheckedAsTheSpecSays) {
  GenicamOptions options;
  options.reconnect_s = 3601;
  EXPECT_EQ(options.Check().message(), "reconnect 3601 is outside [0, 3600]");
  options.reconnect_s = -1;
  EXPECT_FALSE(options.Check().ok());
}

}  // namespace
}  // namespace sltune::devices::hw
