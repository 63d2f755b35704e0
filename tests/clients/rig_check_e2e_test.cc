// End to end: `sltune rig check` and the capture counters of `sltune status`,
// with sltuned and sltune as processes. Skipped (with the reason) when
// build/bin has no sltuned or sltune.
#include <gtest/gtest.h>

#include "sltune/testing/cli_process.h"
#include "sltune/testing/daemon_process.h"
#include "sltune/testing/end_to_end_test.h"
#include "sltune/testing/small_board.h"

namespace sltune::client {
namespace {

using testing::CliResult;
using testing::Daemon;
using testing::JsonOut;
using testing::RunSltune;
using json = nlohmann::json;

// The small board, and a copy with a projector defocused far beyond the
// default stride (sigma 3 columns).
nlohmann::json BlurredBoard() {
  nlohmann::json scene = testing::SmallBoardScene();
  scene["projector"]["defocus"] = 3.0;
  return scene;
}

class RigCheckEndToEndTest : public testing::EndToEndTest {
 protected:
  void SetUp() override {
    EndToEndTest::SetUp();
    if (IsSkipped()) return;
    rig_ = testing::WriteSceneFile(dir_.path() / "board.json");
    blurred_ = testing::WriteSceneFile(dir_.path() / "blurred.json", BlurredBoard());
    std::string why;
    ASSERT_TRUE(daemon_.Start(&why)) << why;
  }

  CliResult Cli(std::vector<std::string> args, double timeout_s = 300) {
    args.insert(args.begin(), {"--server", daemon_.socket_address()});
    return RunSltune(dir_.path(), args, timeout_s);
  }
  static bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

  Daemon daemon_{dir_.path()};
  std::string rig_, blurred_;
};

TEST_F(RigCheckEndToEndTest, PrintsWhatItMeasured) {
  const CliResult text = Cli({"rig", "check", rig_});
  ASSERT_EQ(text.exit_code, 0) << text.out << text.err;
  EXPECT_TRUE(Contains(text.out, "camera         160 x 120, 8 bit")) << text.out;
  EXPECT_TRUE(Contains(text.out, "N = 256 columns, 192 rows")) << text.out;
  EXPECT_TRUE(Contains(text.out, "patterns/s")) << text.out;
  EXPECT_TRUE(Contains(text.out, "latency        not measured")) << text.out;
  EXPECT_TRUE(Contains(text.out, "0 frames dropped")) << text.out;
  EXPECT_TRUE(Contains(text.out, "contrast")) << text.out;
  EXPECT_TRUE(Contains(text.out, "counts) per pixel")) << text.out;
  EXPECT_TRUE(Contains(text.out, "against stride B = 7: strided Jacobian exact")) << text.out;
  EXPECT_FALSE(Contains(text.out, "warning:")) << text.out;

  const CliResult as_json = Cli({"--json", "rig", "check", rig_});
  ASSERT_EQ(as_json.exit_code, 0) << as_json.err;
  const json report = JsonOut(as_json);
  EXPECT_EQ(report["rig"].value("camera_width", 0), 160);
  EXPECT_EQ(report["rig"].value("camera_height", 0), 120);
  EXPECT_EQ(report["rig"].value("projector_columns", 0), 256);
  EXPECT_EQ(report["rig"].value("bit_depth", 0), 8);
  EXPECT_GT(report.value("capture_rate_hz", 0.0), 0);
  EXPECT_EQ(report.value("latency_frames", 0), -1);
  EXPECT_GT(report.value("contrast", 0.0), 0.25) << as_json.out;
  EXPECT_GT(report.value("noise", 0.0), 0) << as_json.out;
  EXPECT_TRUE(report.value("jacobian_exact", false)) << as_json.out;
  EXPECT_EQ(report.value("stride", 0), 7);
}

TEST_F(RigCheckEndToEndTest, OptionsReachTheCheck) {
  // A blurred projector: the strided Jacobian is not exact at B = 7, and says so.
  const CliResult blurred = Cli({"rig", "check", blurred_});
  ASSERT_EQ(blurred.exit_code, 0) << blurred.out << blurred.err;
  EXPECT_TRUE(Contains(blurred.out, "strided Jacobian NOT exact")) << blurred.out;
  EXPECT_TRUE(Contains(blurred.out, "warning: column support")) << blurred.out;
  // --stride reaches the check: in a window of 31 columns the blur is seen wider than 7.
  const CliResult wide = Cli({"--json", "rig", "check", blurred_, "--stride", "31"});
  ASSERT_EQ(wide.exit_code, 0) << wide.err;
  EXPECT_EQ(JsonOut(wide).value("stride", 0), 31);
  EXPECT_GT(JsonOut(wide).value("column_support", 0), 7) << wide.out;
  // Without the support: levels and noise frames only.
  const CliResult quick = Cli({"--json", "rig", "check", rig_, "--no-support", "--noise-frames", "4"});
  ASSERT_EQ(quick.exit_code, 0) << quick.err;
  const json report = JsonOut(quick);
  EXPECT_EQ(report.value("captures", std::string()), "6") << quick.out;  // int64 is a JSON string
  EXPECT_FALSE(report.value("support_measured", false));
  const CliResult text = Cli({"rig", "check", rig_, "--no-support", "--noise-frames", "4"});
  EXPECT_TRUE(Contains(text.out, "column support not measured")) << text.out;
}

TEST_F(RigCheckEndToEndTest, BadArgumentsAndUnknownRigsExitWithTheirCodes) {
  const CliResult too_few = Cli({"rig", "check", rig_, "--noise-frames", "1"});
  EXPECT_EQ(too_few.exit_code, 4) << too_few.err;  // INVALID_ARGUMENT
  EXPECT_TRUE(Contains(too_few.err, "noise_frames: must be in [2, 32], got 1")) << too_few.err;
  const CliResult stride = Cli({"rig", "check", rig_, "--stride", "99"});
  EXPECT_EQ(stride.exit_code, 4) << stride.err;
  EXPECT_TRUE(Contains(stride.err, "stride: must be in [2, 64], got 99")) << stride.err;
  EXPECT_EQ(Cli({"rig", "check", rig_, "--stride", "wide"}).exit_code, 1);  // not a number: usage
  EXPECT_EQ(Cli({"rig", "check"}).exit_code, 1);                             // no rig
  EXPECT_EQ(Cli({"rig"}).exit_code, 1);                                      // no subcommand
  // An unknown rig: the same exit code as describing it.
  const CliResult unknown = Cli({"rig", "check", "sim:no-such-preset"});
  EXPECT_TRUE(unknown.exit_code == 3 || unknown.exit_code == 4) << unknown.exit_code << " " << unknown.err;
  EXPECT_EQ(unknown.exit_code, Cli({"rigs", "sim:no-such-preset"}).exit_code);
  EXPECT_TRUE(Contains(unknown.err, "no-such-preset")) << unknown.err;
}

TEST_F(RigCheckEndToEndTest, StatusShowsTheSessionsCaptureRate) {
  const CliResult started = Cli({"--json", "start", "--rig", rig_, "--iterations", "5", "--eval-interval", "0", "--wait"});
  ASSERT_EQ(started.exit_code, 0) << started.out << started.err;
  const CliResult listed = Cli({"--json", "ls"});
  ASSERT_EQ(listed.exit_code, 0) << listed.err;
  const json sessions = JsonOut(listed).value("sessions", json::array());
  ASSERT_EQ(sessions.size(), 1u) << listed.out;
  const std::string id = sessions[0].value("id", std::string());
  const CliResult status = Cli({"--json", "status", id});
  ASSERT_EQ(status.exit_code, 0) << status.err;
  const json session = JsonOut(status);
  EXPECT_GT(session.value("capture_rate_hz", 0.0), 0) << status.out;
  EXPECT_GT(session.value("capture_seconds", 0.0), 0) << status.out;
  EXPECT_EQ(session.value("dropped_frames", std::string("0")), "0") << status.out;  // absent = 0
  const CliResult text = Cli({"status", id});
  EXPECT_TRUE(Contains(text.out, "images/s")) << text.out;
  EXPECT_TRUE(Contains(text.out, "0 frames dropped, 0 captured again")) << text.out;
}

}  // namespace
}  // namespace sltune::client
