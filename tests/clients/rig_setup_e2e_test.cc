// End to end: `sltune rig show`, `rig preview` and `rig exposure` on the
// virtual rig, with sltuned and sltune as processes (issue 29, section 3). The
// scene file is an exclusive rig in the daemon's config, so that a show holds
// it as a physical rig is held. Skipped (with the reason) when build/bin has
// no sltuned or sltune.
#include <signal.h>

#include <chrono>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "sltune/client/formats.h"
#include "sltune/client/process.h"
#include "sltune/testing/cli_process.h"
#include "sltune/testing/daemon_process.h"
#include "sltune/testing/end_to_end_test.h"
#include "sltune/testing/files.h"
#include "sltune/testing/small_board.h"

namespace sltune::client {
namespace rig_setup_e2e_test {
namespace {

using testing::CliResult;
using testing::Daemon;
using testing::JsonOut;
using testing::ReadText;
using testing::RunSltune;
using json = nlohmann::json;

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

class RigSetupEndToEndTest : public testing::EndToEndTest {
 protected:
  void SetUp() override {
    EndToEndTest::SetUp();
    if (IsSkipped()) return;
    rig_ = testing::WriteSceneFile(dir_.path() / "board.json");
    const auto config = dir_.path() / "sltuned.json";
    std::ofstream(config) << json{{"exclusive_rigs", json::array({rig_})}}.dump();
    daemon_ = std::make_unique<Daemon>(dir_.path(), std::vector<std::string>{"--config", config.string()});
    std::string why;
    ASSERT_TRUE(daemon_->Start(&why)) << why;
  }

  CliResult Cli(std::vector<std::string> args, double timeout_s = 60) {
    args.insert(args.begin(), {"--server", daemon_->socket_address()});
    return RunSltune(dir_.path(), args, timeout_s);
  }
  std::string Holder() { return JsonOut(Cli({"--json", "rigs", rig_})).value("holder", std::string()); }

  std::unique_ptr<Daemon> daemon_;
  std::string rig_;
};

TEST_F(RigSetupEndToEndTest, AShowHoldsTheRigUntilCtrlCAndThePreviewSeesIt) {
  const std::string sltune = (testing::BinDir() / "sltune").string();
  auto show = Subprocess::Spawn({sltune, "--server", daemon_->socket_address(), "rig", "show", rig_, "checker",
                                 "--square", "16", "--timeout", "120"},
                                dir_.path() / "show.out", dir_.path() / "show.err");
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!Contains(Holder(), "rig-show-")) {
    ASSERT_TRUE(show->Running()) << ReadText(dir_.path() / "show.err");
    ASSERT_LT(std::chrono::steady_clock::now(), give_up) << "the show never took its rig";
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_TRUE(Contains(ReadText(dir_.path() / "show.out"), "showing checker of 16 px squares")) << ReadText(dir_.path() / "show.out");

  // Held: a session that will not wait, and a rig check, are refused naming the show.
  const CliResult session = Cli({"start", "--rig", rig_, "--iterations", "5"});
  EXPECT_EQ(session.exit_code, 4) << session.out << session.err;  // FAILED_PRECONDITION
  EXPECT_TRUE(Contains(session.err, "is held by a rig show (rig-show-")) << session.err;
  const CliResult check = Cli({"rig", "check", rig_, "--no-support"});
  EXPECT_EQ(check.exit_code, 4);
  EXPECT_TRUE(Contains(check.err, "a rig show (rig-show-")) << check.err;
  EXPECT_TRUE(Contains(Cli({"rig", "exposure", rig_, "--auto"}).err, "a rig show (rig-show-"));

  // The preview grabs under the show, what it shows: a sharp checker is lit in part.
  const CliResult preview = Cli({"--json", "rig", "preview", rig_});
  ASSERT_EQ(preview.exit_code, 0) << preview.err;
  const json seen = JsonOut(preview);
  EXPECT_TRUE(Contains(seen.value("shown", std::string()), "checker of 16 px squares, shown by a rig show (rig-show-"))
      << preview.out;
  EXPECT_GT(seen.value("focus", 0.0), 0.0) << preview.out;
  EXPECT_GT(seen.value("lit_fraction", 0.0), 0.1) << preview.out;
  EXPECT_LT(seen.value("lit_fraction", 1.0), 0.9) << preview.out;

  // Ctrl-C: the rig is released.
  show->Signal(SIGINT);
  ASSERT_TRUE(show->Wait(30).has_value()) << "rig show still runs after SIGINT";
  const auto released_by = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!Holder().empty()) {
    ASSERT_LT(std::chrono::steady_clock::now(), released_by) << "the rig stayed held: " << Holder();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const CliResult after = Cli({"--json", "start", "--rig", rig_, "--iterations", "2", "--eval-interval", "0", "--wait"});
  EXPECT_EQ(after.exit_code, 0) << after.err;
}

TEST_F(RigSetupEndToEndTest, AShowEndsAtItsTimeout) {
  const CliResult shown = Cli({"rig", "show", rig_, "gray", "0.5", "--timeout", "1"});
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  EXPECT_TRUE(Contains(shown.out, "showing gray 0.5 on")) << shown.out;
  EXPECT_TRUE(Contains(shown.out, "timeout of 1 s: the frame is down and the rig released")) << shown.out;
  EXPECT_TRUE(Holder().empty());
  const CliResult bad = Cli({"rig", "show", rig_, "gray", "2"});
  EXPECT_EQ(bad.exit_code, 4);
  EXPECT_TRUE(Contains(bad.err, "frame.level must be in [0, 1], got 2")) << bad.err;
  const CliResult timeout = Cli({"rig", "show", rig_, "white", "--timeout", "7200"});
  EXPECT_EQ(timeout.exit_code, 4);
  EXPECT_TRUE(Contains(timeout.err, "timeout_s must be in (0, 3600], got 7200")) << timeout.err;
  EXPECT_EQ(Cli({"rig", "show", rig_, "purple"}).exit_code, 1);  // usage
}

TEST_F(RigSetupEndToEndTest, PreviewWritesAValidPng) {
  const auto png = dir_.path() / "frame.png";
  const CliResult text = Cli({"rig", "preview", rig_, "-o", png.string()});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_TRUE(Contains(text.out, "160 x 120, 8 bit; white, shown for this preview")) << text.out;
  EXPECT_TRUE(Contains(text.out, "focus")) << text.out;
  EXPECT_TRUE(Contains(text.out, "histogram")) << text.out;
  const std::string bytes = ReadText(png);
  ASSERT_GT(bytes.size(), 8u);
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  const v1::Frame frame = FrameFromImage(bytes, png.string(), 8);  // decodes, or throws
  EXPECT_EQ(frame.width(), 160);
  EXPECT_EQ(frame.height(), 120);
}

TEST_F(RigSetupEndToEndTest, ExposureAutoMeetsTheTargetAndBadValuesAreRefused) {
  const CliResult found = Cli({"--json", "rig", "exposure", rig_, "--auto"});
  ASSERT_EQ(found.exit_code, 0) << found.err;
  const json result = JsonOut(found);
  EXPECT_GE(result.value("white_level", 0.0), 0.80) << found.out;
  EXPECT_LE(result.value("white_level", 1.0), 0.90) << found.out;
  EXPECT_LT(result.value("saturated_fraction", 1.0), 0.001) << found.out;
  EXPECT_TRUE(Contains(result.value("keep", std::string()), "\"exposure\": ")) << found.out;
  const CliResult text = Cli({"rig", "exposure", rig_, "--auto"});
  EXPECT_TRUE(Contains(text.out, "keep it: \"camera\": {\"exposure\": ")) << text.out;

  const CliResult negative = Cli({"rig", "exposure", rig_, "--set", "-5"});
  EXPECT_EQ(negative.exit_code, 4) << negative.err;
  EXPECT_TRUE(Contains(negative.err, "exposure_us must be in (0, 1e+09], got -5")) << negative.err;
  const CliResult nan = Cli({"rig", "exposure", rig_, "--set", "nan"});
  EXPECT_NE(nan.exit_code, 0);
  const CliResult beyond = Cli({"rig", "exposure", rig_, "--set", "99000000"});
  EXPECT_EQ(beyond.exit_code, 4) << beyond.err;
  EXPECT_TRUE(Contains(beyond.err, "(the camera's range), got 9.9e+07")) << beyond.err;
  const CliResult set = Cli({"rig", "exposure", rig_, "--set", "2500"});
  EXPECT_EQ(set.exit_code, 0) << set.err;
  EXPECT_TRUE(Contains(set.out, "exposure 2500 us")) << set.out;
}

}  // namespace
}  // namespace rig_setup_e2e_test
}  // namespace sltune::client
