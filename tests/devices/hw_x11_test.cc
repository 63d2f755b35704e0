// The projector window and the projector-camera rig under Xvfb (issue 6).
// Each suite starts its own Xvfb (and a window manager, as a desktop would
// have) on a free display; without the Xvfb binary the tests skip, naming it
// (deploy/setup.sh installs xvfb so CI runs them).
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>

#include "sltune/devices/hw/projector.h"
#include "sltune/devices/hw/projector_camera_rig.h"
#include "sltune/devices/hw/rig_check.h"
#include "sltune/devices/hw/screen_camera.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/setup_frame.h"

extern char** environ;

namespace sltune::devices::hw {
namespace {

namespace fs = std::filesystem;
using core::StatusCode;

std::string FindProgram(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::string dirs = path != nullptr ? path : "/usr/bin:/bin";
  dirs += ":/usr/bin";
  std::size_t start = 0;
  while (start <= dirs.size()) {
    const std::size_t end = std::min(dirs.find(':', start), dirs.size());
    const fs::path candidate = fs::path(dirs.substr(start, end - start)) / name;
    if (!candidate.parent_path().empty() && access(candidate.c_str(), X_OK) == 0) return candidate.string();
    start = end + 1;
  }
  return "";
}

pid_t Spawn(const std::vector<std::string>& args, const std::vector<std::string>& extra_env) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  std::vector<std::string> env_strings(extra_env);
  for (char** e = environ; *e != nullptr; ++e)
    if (std::string(*e).rfind("DISPLAY=", 0) != 0) env_strings.push_back(*e);
  std::vector<char*> envp;
  for (std::string& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), envp.data()) != 0) return -1;
  return pid;
}

void Terminate(pid_t pid) {
  if (pid <= 0) return;
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
}

// An Xvfb server of its own (-displayfd picks a free display and reports it
// once the server accepts connections) with matchbox-window-manager on it.
class XvfbServer {
 public:
  explicit XvfbServer(const std::string& screen) {
    const std::string xvfb = FindProgram("Xvfb");
    if (xvfb.empty()) {
      skip_reason_ = "Xvfb not found in $PATH (Debian: apt-get install xvfb; deploy/setup.sh installs it)";
      return;
    }
    int fds[2];
    if (pipe(fds) != 0) {
      skip_reason_ = "pipe() failed";
      return;
    }
    fcntl(fds[0], F_SETFD, FD_CLOEXEC);  // the read end stays here
    xvfb_pid_ = Spawn({xvfb, "-displayfd", std::to_string(fds[1]), "-screen", "0", screen, "-nolisten", "tcp",
                       "-noreset"},
                      {});
    close(fds[1]);
    std::string number;
    char c = 0;
    while (read(fds[0], &c, 1) == 1 && c != '\n') number += c;  // EOF if Xvfb exits without a display
    close(fds[0]);
    if (xvfb_pid_ <= 0 || number.empty()) {
      skip_reason_ = "Xvfb (" + xvfb + ") did not start with screen " + screen;
      return;
    }
    display_ = ":" + number;
    const std::string wm = FindProgram("matchbox-window-manager");
    if (!wm.empty()) wm_pid_ = Spawn({wm, "-use_titlebar", "no"}, {"DISPLAY=" + display_});
  }
  ~XvfbServer() { Kill(); }
  // Ends the server (and its window manager) now.
  void Kill() {
    Terminate(wm_pid_);
    Terminate(xvfb_pid_);
    wm_pid_ = xvfb_pid_ = -1;
  }
  XvfbServer(const XvfbServer&) = delete;
  XvfbServer& operator=(const XvfbServer&) = delete;

  bool ok() const { return skip_reason_.empty(); }
  const std::string& skip_reason() const { return skip_reason_; }
  const std::string& display() const { return display_; }

 private:
  pid_t xvfb_pid_ = -1;
  pid_t wm_pid_ = -1;
  std::string display_;
  std::string skip_reason_;
};

// One server per suite: starting Xvfb per test would dominate the run.
class HwX11Test : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { server_ = new XvfbServer("1280x720x24"); }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  void SetUp() override {
    if (!server_->ok()) GTEST_SKIP() << server_->skip_reason();
  }
  static const std::string& display() { return server_->display(); }
  static XvfbServer* server_;
};
XvfbServer* HwX11Test::server_ = nullptr;

// The projector's screen inside the X screen, off the origin so offsets count.
const ScreenRect kProjectorScreen{400, 200, 640, 360};

std::vector<float> RandomRow(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  std::vector<float> row(static_cast<std::size_t>(n));
  for (float& v : row) v = uniform(rng);
  row[0] = 0.0f;  // the extremes, exactly
  row[1] = 1.0f;
  return row;
}

std::uint16_t Quantised(float v, int bits) {
  return static_cast<std::uint16_t>(std::lround(v * static_cast<float>((1 << bits) - 1)));
}

TEST(HwProjectorNoDisplay, IsAClearErrorNotACrash) {
  ProjectorSettings settings;
  settings.display = ":1987";  // nothing listens there
  auto projector = OpenX11Projector(settings);
  ASSERT_FALSE(projector.ok());
  EXPECT_EQ(projector.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(projector.status().message().find("cannot open X display ':1987'"), std::string::npos)
      << projector.status().message();

  // No display named and no $DISPLAY.
  const char* saved = std::getenv("DISPLAY");
  const std::string saved_value = saved != nullptr ? saved : "";
  unsetenv("DISPLAY");
  auto unnamed = OpenX11Projector(ProjectorSettings{});
  if (saved != nullptr) setenv("DISPLAY", saved_value.c_str(), 1);
  ASSERT_FALSE(unnamed.ok());
  EXPECT_NE(unnamed.status().message().find("$DISPLAY is not set"), std::string::npos)
      << unnamed.status().message();
  EXPECT_FALSE(GrabScreen(":1987", {}).ok());
  EXPECT_FALSE(OpenScreenCamera(":1987", {}).ok());

  settings.bit_depth = 12;
  EXPECT_EQ(OpenX11Projector(settings).status().code(), StatusCode::kInvalidArgument);
}

TEST_F(HwX11Test, ProjectorShowsPatternsPixelForPixel) {
  ProjectorSettings settings;
  settings.display = display();
  settings.screen = kProjectorScreen;
  auto projector = OpenX11Projector(settings);
  ASSERT_TRUE(projector.ok()) << projector.status().ToString();
  EXPECT_EQ((*projector)->width(), 640);
  EXPECT_EQ((*projector)->height(), 360);
  EXPECT_EQ((*projector)->bit_depth(), 8);

  constexpr int kStripRows = 20;
  for (unsigned seed : {1u, 2u}) {  // twice: a new frame replaces the old one completely
    const std::vector<float> top = RandomRow(640, seed), strip = RandomRow(640, seed + 100);
    ASSERT_TRUE((*projector)->Show(top, strip, kStripRows).ok());
    auto screen = GrabScreen(display(), kProjectorScreen);
    ASSERT_TRUE(screen.ok()) << screen.status().ToString();
    ASSERT_EQ(screen->width, 640);
    ASSERT_EQ(screen->height, 360);
    ASSERT_EQ(screen->bits_per_channel, 8);
    long long mismatches = 0;
    for (int y = 0; y < 360; ++y)
      for (int x = 0; x < 640; ++x) {
        const float v = (y < 360 - kStripRows ? top : strip)[static_cast<std::size_t>(x)];
        const std::uint16_t want = Quantised(v, 8);
        const std::size_t i = static_cast<std::size_t>(y) * 640 + x;
        mismatches += screen->red[i] != want || screen->green[i] != want || screen->blue[i] != want;
      }
    EXPECT_EQ(mismatches, 0) << "seed " << seed;
  }
  // Around the projector's screen nothing was drawn (the window is exactly the rectangle).
  auto around = GrabScreen(display(), ScreenRect{kProjectorScreen.x - 1, kProjectorScreen.y - 1, 1, 1});
  ASSERT_TRUE(around.ok());
  auto inside = GrabScreen(display(), ScreenRect{kProjectorScreen.x + 1, kProjectorScreen.y, 1, 1});
  ASSERT_TRUE(inside.ok());
  EXPECT_EQ(inside->green[0], 255);  // RandomRow's column 1 is 1.0
  EXPECT_NE(around->green[0], 255);

  // Wrong row lengths are refused.
  EXPECT_EQ((*projector)->Show(std::vector<float>(639, 0.0f), {}, 0).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ((*projector)->Show(std::vector<float>(640, 0.0f), std::vector<float>(3, 0.0f), 4).code(),
            StatusCode::kInvalidArgument);
  EXPECT_TRUE((*projector)->can_show_rows());
  EXPECT_EQ((*projector)->ShowRows(std::vector<float>(359, 0.0f), 0, 640, {}, 0).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ((*projector)->ShowRows(std::vector<float>(360, 0.0f), 100, 600, {}, 0).code(),
            StatusCode::kInvalidArgument);
}

TEST_F(HwX11Test, RefusesARectangleOffTheScreenAndTenBitsWithoutDepth30) {
  ProjectorSettings settings;
  settings.display = display();
  settings.screen = ScreenRect{1000, 0, 640, 360};  // past the right edge of 1280
  auto off = OpenX11Projector(settings);
  ASSERT_FALSE(off.ok());
  EXPECT_EQ(off.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(off.status().message().find("1280x720"), std::string::npos) << off.status().message();
  settings.screen = kProjectorScreen;
  settings.bit_depth = 10;
  auto ten = OpenX11Projector(settings);
  ASSERT_FALSE(ten.ok());
  EXPECT_EQ(ten.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(ten.status().message().find("depth-30"), std::string::npos) << ten.status().message();
}

TEST(HwX11Depth30, TenBitProjectorPixelForPixel) {
  XvfbServer server("640x480x30");
  if (!server.ok()) GTEST_SKIP() << server.skip_reason();
  ProjectorSettings settings;
  settings.display = server.display();
  settings.screen = ScreenRect{64, 32, 512, 256};
  settings.bit_depth = 10;
  auto projector = OpenX11Projector(settings);
  ASSERT_TRUE(projector.ok()) << projector.status().ToString();
  const std::vector<float> top = RandomRow(512, 7);
  ASSERT_TRUE((*projector)->Show(top, {}, 0).ok());
  auto screen = GrabScreen(server.display(), settings.screen);
  ASSERT_TRUE(screen.ok()) << screen.status().ToString();
  ASSERT_EQ(screen->bits_per_channel, 10);
  long long mismatches = 0, beyond_8_bit = 0;
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 512; ++x) {
      const std::uint16_t want = Quantised(top[static_cast<std::size_t>(x)], 10);
      const std::size_t i = static_cast<std::size_t>(y) * 512 + x;
      mismatches += screen->red[i] != want || screen->green[i] != want || screen->blue[i] != want;
      beyond_8_bit += (want & 3) != 0;
    }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(beyond_8_bit, 0);  // the test pattern really uses the 2 extra bits

  // 8-bit output on a depth-30 screen: full scale stays full scale.
  settings.bit_depth = 8;
  auto eight = OpenX11Projector(settings);
  ASSERT_TRUE(eight.ok()) << eight.status().ToString();
  ASSERT_TRUE((*eight)->Show(top, {}, 0).ok());
  auto screen8 = GrabScreen(server.display(), settings.screen);
  ASSERT_TRUE(screen8.ok());
  EXPECT_EQ(screen8->green[1], 1023);
  EXPECT_EQ(screen8->green[0], 0);
}

// The X server going away under an open projector: the next frame fails with
// the reason; Xlib's default handler would have exited the process.
TEST(HwX11Lost, ServerGoneIsAnErrorNotAnExit) {
  XvfbServer server("640x480x24");
  if (!server.ok()) GTEST_SKIP() << server.skip_reason();
  ProjectorSettings settings;
  settings.display = server.display();
  auto projector = OpenX11Projector(settings);
  ASSERT_TRUE(projector.ok()) << projector.status().ToString();
  auto camera = OpenScreenCamera(server.display(), {});
  ASSERT_TRUE(camera.ok());
  ASSERT_TRUE((*camera)->Configure({}).ok());
  server.Kill();
  const std::vector<float> row(640, 0.5f);
  core::Status shown = (*projector)->Show(row, {}, 0);
  ASSERT_FALSE(shown.ok());
  EXPECT_NE(shown.message().find("lost"), std::string::npos) << shown.ToString();
  EXPECT_FALSE((*projector)->Show(row, {}, 0).ok());
  EXPECT_FALSE((*camera)->Grab().ok());
}

struct ScreenRig {
  std::unique_ptr<Rig> rig;
  core::Status status = core::Status::Ok();
};

ScreenRig MakeScreenRig(const std::string& display, const ScreenCameraOptions& camera_options,
                        ProjectorCameraRigOptions options, ScreenRect camera_rect = kProjectorScreen) {
  ScreenRig out;
  ProjectorSettings settings;
  settings.display = display;
  settings.screen = kProjectorScreen;
  auto projector = OpenX11Projector(settings);
  if (!projector.ok()) return {nullptr, projector.status()};
  auto camera = OpenScreenCamera(display, camera_rect, camera_options);
  if (!camera.ok()) return {nullptr, camera.status()};
  core::Status configured = (*camera)->Configure({});
  if (!configured.ok()) return {nullptr, configured};
  options.spec = "screen-test";
  options.kind = "screen";
  auto rig = CreateProjectorCameraRig(std::move(*projector), std::move(*camera), options);
  if (!rig.ok()) return {nullptr, rig.status()};
  out.rig = std::move(*rig);
  return out;
}

core::PatternSet RandomPatterns(int k, int n, unsigned seed) {
  core::PatternSet patterns(k, n);
  for (int i = 0; i < k; ++i) {
    const std::vector<float> row = RandomRow(n, seed + static_cast<unsigned>(i));
    std::copy(row.begin(), row.end(), patterns.pattern(i).begin());
  }
  return patterns;
}

// The projector-camera rig end to end: a screen camera with two frames of
// latency and a stale (repeated) frame every 7th grab stands in for an HDMI
// camera. The rig must measure the latency, catch every stale frame by its
// frame code, re-grab, and return each pattern exactly as projected.
TEST_F(HwX11Test, ProjectorCameraRigEndToEndWithLatencyAndStaleFrames) {
  ScreenCameraOptions camera_options;
  camera_options.delay_frames = 2;
  camera_options.stale_every = 7;
  ProjectorCameraRigOptions options;
  options.code_rows = 16;
  options.settle_frames = 0;
  auto made = MakeScreenRig(display(), camera_options, options);
  ASSERT_TRUE(made.status.ok()) << made.status.ToString();
  Rig& rig = *made.rig;

  const RigDescription d = rig.Describe();
  EXPECT_EQ(d.kind, "screen");
  EXPECT_EQ(d.projector_columns, 640);
  EXPECT_EQ(d.projector_rows, 360 - 16);
  EXPECT_EQ(d.camera_width, 640);
  EXPECT_EQ(d.camera_height, 360);
  EXPECT_EQ(d.bit_depth, 8);
  auto setup = ProjectorCameraRigStatsOf(rig);
  ASSERT_TRUE(setup.ok());
  EXPECT_EQ(setup->latency_frames, 2);
  EXPECT_EQ(setup->black_level, 0.0);
  EXPECT_EQ(setup->white_level, 1.0);
  EXPECT_GT(setup->code_pixels, 0);

  // Exclusive ownership and the state machine, as every rig.
  EXPECT_EQ(rig.Capture("alice", RandomPatterns(2, 640, 1)).status().code(), StatusCode::kFailedPrecondition);
  ASSERT_TRUE(rig.Acquire("alice").ok());
  EXPECT_EQ(rig.Acquire("bob").code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(rig.Capture("bob", RandomPatterns(2, 640, 1)).status().code(), StatusCode::kFailedPrecondition);

  long long checked = 0;
  for (unsigned batch = 0; batch < 3; ++batch) {
    const core::PatternSet patterns = RandomPatterns(8, 640, 10 * batch + 3);
    auto images = rig.Capture("alice", patterns);
    ASSERT_TRUE(images.ok()) << images.status().ToString();
    ASSERT_EQ(images->size(), 8u);
    EXPECT_EQ(rig.state(), RigState::kAcquired);
    for (int k = 0; k < 8; ++k) {
      const CameraImage& image = (*images)[static_cast<std::size_t>(k)];
      long long mismatches = 0;
      for (int y = 0; y < d.projector_rows; ++y)
        for (int x = 0; x < 640; ++x) {
          const float want = static_cast<float>(Quantised(patterns.at(k, x), 8)) / 255.0f;
          mismatches += image.pixels[static_cast<std::size_t>(y) * 640 + x] != want;
        }
      EXPECT_EQ(mismatches, 0) << "batch " << batch << " pattern " << k;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 24);
  auto stats = ProjectorCameraRigStatsOf(rig);
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->patterns, 24);
  EXPECT_GT(stats->stale_frames, 0) << stats->ToString();  // every 7th grab is stale: some land on a pattern
  EXPECT_GT(stats->retried_patterns, 0) << stats->ToString();
  EXPECT_EQ(stats->dropped_frames, stats->stale_frames + stats->unreadable_frames);
  EXPECT_GE(stats->frames_waited, 24 * 2);  // the latency, for every pattern
  EXPECT_GT(stats->capture_rate_hz, 0);
  EXPECT_GE(stats->camera_rate_hz, stats->capture_rate_hz);
  EXPECT_FALSE(stats->ToString().empty());
  EXPECT_TRUE(rig.Release("alice").ok());
}

// A latency claimed too short: the frame code catches every early frame; with
// retries the rig still returns the right patterns, without them it fails
// cleanly and stays usable.
TEST_F(HwX11Test, FrameCodeCatchesAnUnderestimatedLatency) {
  ScreenCameraOptions camera_options;
  camera_options.delay_frames = 3;
  ProjectorCameraRigOptions options;
  options.latency_frames = 0;  // trusted, and wrong
  options.settle_frames = 0;
  options.retries = 5;
  auto made = MakeScreenRig(display(), camera_options, options);
  ASSERT_TRUE(made.status.ok()) << made.status.ToString();
  Rig& rig = *made.rig;
  ASSERT_TRUE(rig.Acquire("t").ok());
  const core::PatternSet patterns = RandomPatterns(3, 640, 99);
  auto images = rig.Capture("t", patterns);
  ASSERT_TRUE(images.ok()) << images.status().ToString();
  const float want = static_cast<float>(Quantised(patterns.at(2, 100), 8)) / 255.0f;
  EXPECT_EQ((*images)[2].pixels[100], want);
  auto stats = ProjectorCameraRigStatsOf(rig);
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->latency_frames, 0);
  // Each pattern first meets the 3 frames still in the delay line: old numbers, or
  // (the first pattern) the last calibration frame, which has no readable number.
  EXPECT_EQ(stats->dropped_frames, 3 * 3) << stats->ToString();
  EXPECT_EQ(stats->retried_patterns, 3) << stats->ToString();
  // The same counters through the Rig interface (what sessions report).
  const CaptureStats counted = rig.capture_stats();
  EXPECT_EQ(counted.frames, 3);
  EXPECT_EQ(counted.dropped, 3 * 3);
  EXPECT_EQ(counted.retried, 3);
  EXPECT_GT(counted.rate_hz(), 0);
  ASSERT_TRUE(rig.Release("t").ok());

  options.retries = 1;
  auto strict = MakeScreenRig(display(), camera_options, options);
  ASSERT_TRUE(strict.status.ok()) << strict.status.ToString();
  ASSERT_TRUE(strict.rig->Acquire("t").ok());
  // The first pattern of a capture gets extra grabs (the camera's idle queue); the second one fails.
  auto failed = strict.rig->Capture("t", patterns);
  ASSERT_FALSE(failed.ok());
  EXPECT_NE(failed.status().message().find("did not show frame"), std::string::npos) << failed.status().message();
  EXPECT_NE(failed.status().message().find("pattern 1"), std::string::npos) << failed.status().message();
  EXPECT_EQ(strict.rig->state(), RigState::kAcquired);
  EXPECT_TRUE(strict.rig->Release("t").ok());
}

TEST_F(HwX11Test, SetUpFailsWhenTheCameraDoesNotSeeTheProjector) {
  // The camera looks at a part of the screen the projector does not cover.
  auto made = MakeScreenRig(display(), {}, {}, ScreenRect{0, 0, 320, 180});
  ASSERT_FALSE(made.status.ok());
  EXPECT_EQ(made.status.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(made.status.message().find("sees no flash"), std::string::npos) << made.status.message();

  // The camera sees the pattern area but not the code strip (the bottom rows).
  ScreenRect upper = kProjectorScreen;
  upper.height -= 40;
  auto no_code = MakeScreenRig(display(), {}, {}, upper);
  ASSERT_FALSE(no_code.status.ok());
  EXPECT_NE(no_code.status.message().find("frame-code cell"), std::string::npos) << no_code.status.message();
  // ... which works without a frame code.
  ProjectorCameraRigOptions uncoded;
  uncoded.code_rows = 0;
  auto plain = MakeScreenRig(display(), {}, uncoded, upper);
  ASSERT_TRUE(plain.status.ok()) << plain.status.ToString();
  EXPECT_EQ(plain.rig->Describe().projector_rows, 360);
}

TEST_F(HwX11Test, NarrowerPatternsAreCentredOneToOne) {
  ProjectorCameraRigOptions options;
  options.columns = 512;
  auto made = MakeScreenRig(display(), {}, options);
  ASSERT_TRUE(made.status.ok()) << made.status.ToString();
  EXPECT_EQ(made.rig->Describe().projector_columns, 512);
  ASSERT_TRUE(made.rig->Acquire("t").ok());
  const core::PatternSet patterns = RandomPatterns(1, 512, 5);
  auto images = made.rig->Capture("t", patterns);
  ASSERT_TRUE(images.ok()) << images.status().ToString();
  const std::vector<float>& row = (*images)[0].pixels;  // camera row 0 = projector row 0
  EXPECT_EQ(row[63], 0.0f);                              // left margin: (640 - 512) / 2 = 64 black columns
  for (int x = 0; x < 512; ++x)
    ASSERT_EQ(row[static_cast<std::size_t>(64 + x)], static_cast<float>(Quantised(patterns.at(0, x), 8)) / 255.0f);
  EXPECT_EQ(row[64 + 512], 0.0f);
  EXPECT_TRUE(made.rig->Release("t").ok());

  options.columns = 641;
  EXPECT_EQ(MakeScreenRig(display(), {}, options).status.code(), StatusCode::kInvalidArgument);
}

// Row patterns: one value per projector row above the frame-code strip, drawn
// across the same (centred) columns as column patterns, black elsewhere; the
// frame code still guards every frame.
TEST_F(HwX11Test, RowPatternsAreConstantAlongEachProjectorRow) {
  ProjectorCameraRigOptions options;
  options.columns = 512;
  options.code_rows = 16;
  options.settle_frames = 0;
  auto made = MakeScreenRig(display(), {}, options);
  ASSERT_TRUE(made.status.ok()) << made.status.ToString();
  const RigDescription d = made.rig->Describe();
  EXPECT_TRUE(d.supports_rows);
  EXPECT_EQ(d.scripted_poses, 0);
  ASSERT_EQ(d.projector_rows, 360 - 16);
  ASSERT_TRUE(made.rig->Acquire("t").ok());
  const core::PatternSet patterns = RandomPatterns(2, d.projector_rows, 11);
  auto images = made.rig->Capture("t", patterns, {PatternAxis::kRows, -1});
  ASSERT_TRUE(images.ok()) << images.status().ToString();
  ASSERT_EQ(images->size(), 2u);
  for (int k = 0; k < 2; ++k) {
    const std::vector<float>& frame = (*images)[static_cast<std::size_t>(k)].pixels;  // camera = projector screen
    long long mismatches = 0;
    for (int y = 0; y < d.projector_rows; ++y)
      for (int x = 0; x < 640; ++x) {
        const bool lit = x >= 64 && x < 64 + 512;
        const float want = lit ? static_cast<float>(Quantised(patterns.at(k, y), 8)) / 255.0f : 0.0f;
        mismatches += frame[static_cast<std::size_t>(y) * 640 + x] != want;
      }
    EXPECT_EQ(mismatches, 0) << "pattern " << k;
  }
  // Row patterns have projector_rows values; columns keep N.
  EXPECT_EQ(made.rig->Capture("t", RandomPatterns(1, 512, 3), {PatternAxis::kRows, -1}).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_TRUE(made.rig->Capture("t", RandomPatterns(1, 512, 3)).ok());
}

// Set-up frames (issue 29): a checker drawn through the projector's 2-D
// frames and a stripes frame, each grabbed after the rig's latency (a screen
// camera two frames late), pixel for pixel; the frame-code strip dark. A
// screen camera reports no exposure, so the rig says so.
TEST_F(HwX11Test, SetUpFramesAreShownAndGrabbedAfterTheLatency) {
  ScreenCameraOptions camera_options;
  camera_options.delay_frames = 2;
  ProjectorCameraRigOptions options;
  options.columns = 512;
  auto made = MakeScreenRig(display(), camera_options, options);
  ASSERT_TRUE(made.status.ok()) << made.status.ToString();
  const RigDescription d = made.rig->Describe();
  EXPECT_TRUE(d.supports_setup_frames);
  EXPECT_FALSE(d.supports_exposure);
  ASSERT_TRUE(made.rig->Acquire("t").ok());
  SetupFrame checker;
  checker.kind = SetupFrameKind::kChecker;
  checker.square = 16;
  SetupFrame stripes;
  stripes.kind = SetupFrameKind::kColumns;
  stripes.stripes = 8;
  for (const SetupFrame& frame : {checker, stripes, checker}) {
    SCOPED_TRACE(frame.ToString());
    ASSERT_TRUE(made.rig->Show("t", frame).ok());
    auto image = made.rig->Grab("t");
    ASSERT_TRUE(image.ok()) << image.status().ToString();
    const std::vector<float> want = RenderSetupFrame(frame, 512, d.projector_rows);
    long long mismatches = 0;
    for (int y = 0; y < 360; ++y)
      for (int x = 0; x < 640; ++x) {
        const bool inside = y < d.projector_rows && x >= 64 && x < 64 + 512;
        const float expected = inside ? want[static_cast<std::size_t>(y) * 512 + (x - 64)] : 0.0f;
        mismatches += image->pixels[static_cast<std::size_t>(y) * 640 + x] != expected;
      }
    EXPECT_EQ(mismatches, 0);
  }
  EXPECT_EQ(made.rig->Exposure("t").status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(made.rig->capture_stats().frames, 0);
  EXPECT_TRUE(made.rig->Release("t").ok());
}

// record=FOLDER writes the accepted frames; replay:FOLDER gives them back exactly.
TEST_F(HwX11Test, RecordedCaptureReplaysExactly) {
  const fs::path folder = fs::temp_directory_path() / ("sltune_hw_record_" + std::to_string(getpid()));
  fs::remove_all(folder);
  ProjectorCameraRigOptions options;
  options.record_folder = folder.string();
  auto made = MakeScreenRig(display(), {}, options);
  ASSERT_TRUE(made.status.ok()) << made.status.ToString();
  ASSERT_TRUE(made.rig->Acquire("t").ok());
  auto captured = made.rig->Capture("t", RandomPatterns(3, 640, 42));
  ASSERT_TRUE(captured.ok()) << captured.status().ToString();

  auto replay = CreateRig("replay:" + folder.string() + "?columns=640&bits=8");
  ASSERT_TRUE(replay.ok()) << replay.status().ToString();
  ASSERT_TRUE((*replay)->Acquire("t").ok());
  auto replayed = (*replay)->Capture("t", core::PatternSet(3, 640));
  ASSERT_TRUE(replayed.ok()) << replayed.status().ToString();
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ((*replayed)[static_cast<std::size_t>(k)].pixels, (*captured)[static_cast<std::size_t>(k)].pixels) << k;
    EXPECT_EQ((*replayed)[static_cast<std::size_t>(k)].bit_depth, 8);
  }
  // A recording has no projector to draw rows with.
  EXPECT_FALSE((*replay)->Describe().supports_rows);
  EXPECT_EQ((*replay)->Capture("t", core::PatternSet(1, 768), {PatternAxis::kRows, -1}).status().code(),
            StatusCode::kFailedPrecondition);
  fs::remove_all(folder);
}

TEST_F(HwX11Test, CheckRigReportsWhatItMeasured) {
  ScreenCameraOptions camera_options;
  camera_options.delay_frames = 1;
  auto made = MakeScreenRig(display(), camera_options, {});
  ASSERT_TRUE(made.status.ok()) << made.status.ToString();
  RigCheckOptions check_options;
  check_options.saturation_level = 2;  // the screen reaches full scale exactly
  auto report = CheckRig(*made.rig, check_options);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(made.rig->state(), RigState::kAvailable);  // released again
  EXPECT_EQ(report->description.camera_width, 640);
  EXPECT_EQ(report->description.bit_depth, 8);
  EXPECT_EQ(report->latency_frames, 1);
  EXPECT_GT(report->capture_rate_hz, 0);
  EXPECT_EQ(report->black_level, 0.0);
  EXPECT_EQ(report->white_level, 1.0);
  EXPECT_EQ(report->contrast, 1.0);
  EXPECT_GT(report->saturated_fraction, 0.9);
  EXPECT_FALSE(report->warnings.empty());  // saturation, which a camera must avoid
  EXPECT_EQ(report->noise, 0.0);  // a screen has no noise
  ASSERT_TRUE(report->support_measured) << report->ToString();
  EXPECT_GT(report->truth_pixels, 0);
  EXPECT_LE(report->column_support, 2);  // 1:1 projection, no blur
  EXPECT_TRUE(report->jacobian_exact);
  EXPECT_NE(report->ToString().find("exact"), std::string::npos);
}

}  // namespace
}  // namespace sltune::devices::hw
