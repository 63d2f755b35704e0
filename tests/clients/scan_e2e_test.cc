// End to end: `sltune calibrate` on the virtual rig's scripted board poses,
// `sltune scan` through that calibration, `sltune decode --calibration` on the
// scan's saved captures, and the files read back by a real consumer (Open3D,
// tests/clients/read_scan_open3d.py). sltuned and sltune run as processes;
// skipped (with the reason) when build/bin has no sltuned or sltune.
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "sltune/client/formats.h"
#include "sltune/testing/cli_process.h"
#include "sltune/testing/daemon_process.h"
#include "sltune/testing/end_to_end_test.h"
#include "sltune/testing/files.h"

namespace sltune::client {
namespace {

using testing::CliResult;
using testing::Daemon;
using testing::ReadText;
using testing::RunSltune;
using json = nlohmann::json;

class ScanEndToEndTest : public testing::EndToEndTest {
 protected:
  void SetUp() override {
    EndToEndTest::SetUp();
    if (IsSkipped()) return;
    std::string why;
    ASSERT_TRUE(daemon_.Start(&why)) << why;
  }

  CliResult Cli(std::vector<std::string> args, double timeout_s = 600) {
    args.insert(args.begin(), {"--server", daemon_.socket_address()});
    return RunSltune(dir_.path(), args, timeout_s);
  }

  Daemon daemon_{dir_.path()};
};

// Lines of JSON, one event each (`calibrate --json`).
std::vector<json> JsonLines(const std::string& text) {
  std::vector<json> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) out.push_back(json::parse(line));
  return out;
}

std::string Python3() { return std::filesystem::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3"; }

TEST_F(ScanEndToEndTest, CalibrateScanDecodeAndOpen3dReadsTheFiles) {
  const auto cal = dir_.path() / "calibration.json";
  // Four of the ten scripted poses: enough to calibrate (the accuracy with all
  // ten is tests/devices/calibration_sim_test.cc's).
  const CliResult calibrated = Cli({"--json", "calibrate", "sim:calib", "--poses", "4", "-o", cal.string()});
  ASSERT_EQ(calibrated.exit_code, 0) << calibrated.err << calibrated.out;
  int poses = 0, kept = 0, results = 0;
  for (const json& event : JsonLines(calibrated.out)) {
    if (event.contains("pose")) {
      ++poses;
      kept += event["pose"].value("accepted", false);
    }
    results += event.contains("result");
  }
  EXPECT_EQ(poses, 4);
  EXPECT_EQ(kept, 4);
  ASSERT_EQ(results, 1);
  const json file = json::parse(ReadText(cal));
  EXPECT_EQ(file.at("poses_used").get<int>(), 4);

  // A scan of sim:objects (the same camera and projector) with a code that
  // decodes 98% of the pixels exactly (Gray, K = 12: its own K without -K,
  // issue 30), so that the depth checks the geometry, not the code
  // (docs/scanning.md compares codes).
  const auto scan = dir_.path() / "scan";
  const CliResult scanned = Cli({"--json", "scan", "sim:objects", "--calibration", cal.string(), "--code", "gray",
                                 "--decoder", "zncc", "--score", "--save-images", "-o", scan.string()});
  ASSERT_EQ(scanned.exit_code, 0) << scanned.err << scanned.out;
  const json summary = json::parse(scanned.out);
  const json& counts = summary.at("counts");
  auto count = [&](const char* key) { return std::stoll(counts.value(key, std::string("0"))); };
  EXPECT_EQ(count("points") + count("unlit") + count("inconsistent") + count("undecided") + count("grazing") + count("behind") + count("out_of_range") +
                count("outside_projector") + count("unconverged"),
            count("pixels"));
  EXPECT_EQ(count("pixels"), 640 * 480);
  EXPECT_GT(count("points"), 640 * 480 / 2);
  const json& score = summary.at("score");
  EXPECT_LT(score.at("median_abs_error_mm").get<double>(), 3.0) << summary.dump();
  EXPECT_GT(score.at("within_half_percent").get<double>(), 0.95) << summary.dump();
  // The lit check (on by default): the shadows' pixels are counted unlit and get no point.
  EXPECT_GT(count("unlit"), 0) << summary.dump();
  EXPECT_EQ(score.at("points_off_truth").get<long long>(), 0) << summary.dump();
  EXPECT_GT(summary.at("lit").value("threshold", 0.0), 0.0) << summary.dump();
  for (const char* name : {"cloud.ply", "depth.png", "depth.npy", "intrinsics.json", "cloud.png", "capture_00.png",
                           "capture_11.png", "black.png", "white.png"})
    EXPECT_TRUE(std::filesystem::exists(scan / name)) << name;
  const NpyFloat32 depth = DecodeNpyFloat32(ReadFile(scan / "depth.npy"));
  ASSERT_EQ(depth.shape, (std::vector<std::size_t>{480, 640}));
  long long finite = 0;
  for (float z : depth.values) finite += std::isfinite(z);
  EXPECT_EQ(finite, count("points"));

  // The saved captures decoded again through the same calibration: the same depth, bit for bit.
  const auto decoded = dir_.path() / "decoded";
  std::vector<std::string> args = {"decode", "--code", "gray", "--decoder", "zncc", "--num-columns", "1024",
                                   "--calibration", cal.string(), "-o", decoded.string(),
                                   "--black", (scan / "black.png").string(), "--white", (scan / "white.png").string()};
  for (int k = 0; k < 12; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "capture_%02d.png", k);
    args.push_back((scan / name).string());
  }
  const CliResult again = Cli(args);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_TRUE(ReadFile(decoded / "depth.npy") == ReadFile(scan / "depth.npy")) << "depth.npy differs";
  EXPECT_TRUE(ReadFile(decoded / "cloud.ply") == ReadFile(scan / "cloud.ply")) << "cloud.ply differs";

  // Gray + phase shift at its own K: its own decoder by default, the neighbourhood
  // check's refusals counted, and no point where the projector never shone.
  const CliResult phase = Cli({"--json", "scan", "sim:objects", "--calibration", cal.string(), "--code", "gray-ps",
                               "--score", "-o", (dir_.path() / "phase").string()});
  ASSERT_EQ(phase.exit_code, 0) << phase.err << phase.out;
  const json phase_summary = json::parse(phase.out);
  EXPECT_EQ(phase_summary.at("decoder").get<std::string>(), "own");
  EXPECT_EQ(phase_summary.at("num_patterns").get<int>(), 15);
  EXPECT_GT(phase_summary.at("max_column_jump").get<double>(), 1.0);
  EXPECT_GT(std::stoll(phase_summary.at("counts").value("inconsistent", std::string("0"))), 0);
  EXPECT_EQ(phase_summary.at("score").at("points_off_truth").get<long long>(), 0);
  EXPECT_GT(phase_summary.at("score").at("within_half_percent").get<double>(), 0.95) << phase_summary.dump();

  // A real consumer reads them: Open3D (python3-open3d).
  const std::string command = Python3() + " " + std::string(SLTUNE_SOURCE_DIR) + "/tests/clients/read_scan_open3d.py " +
                              scan.string() + " > " + (dir_.path() / "open3d.out").string() + " 2> " +
                              (dir_.path() / "open3d.err").string();
  const int status = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(status)) << command;
  if (WEXITSTATUS(status) == 77) GTEST_SKIP() << ReadText(dir_.path() / "open3d.err");
  ASSERT_EQ(WEXITSTATUS(status), 0) << ReadText(dir_.path() / "open3d.err");
  const json read = json::parse(ReadText(dir_.path() / "open3d.out"));
  EXPECT_EQ(read.at("points").get<long long>(), count("points"));
  EXPECT_NEAR(read.at("fx").get<double>(), file.at("camera").at("fx").get<double>(), 1e-9);
}

// Issue 30's small mismatches that the CLI shows: `rigs SPEC` prints the
// rig's row support and scripted poses (docs/cli.md), and `eval
// --tune-decoder` without --decoder tunes zncc-nn5 (its help) instead of
// refusing zncc5.
TEST_F(ScanEndToEndTest, RigsSpecShowsRowsAndPosesAndEvalTunesZnccNnByDefault) {
  const CliResult rig = Cli({"rigs", "sim:calib"});
  ASSERT_EQ(rig.exit_code, 0) << rig.err;
  EXPECT_NE(rig.out.find("scripted poses"), std::string::npos) << rig.out;
  EXPECT_NE(rig.out.find("supported (patterns along rows"), std::string::npos) << rig.out;
  EXPECT_NE(rig.out.find("simulated"), std::string::npos) << rig.out;
  const CliResult listed = Cli({"--json", "rigs", "sim:calib"});
  ASSERT_EQ(listed.exit_code, 0) << listed.err;
  const json info = json::parse(listed.out);
  const int poses = info.value("scripted_poses", 0);
  EXPECT_GT(poses, 0);
  EXPECT_NE(rig.out.find("scripted poses  " + std::to_string(poses)), std::string::npos) << rig.out;

  const CliResult tuned = Cli({"--json", "eval", "--rig", "sim:board", "--code", "hamiltonian", "--tune-decoder", "2"});
  ASSERT_EQ(tuned.exit_code, 0) << tuned.err;
  EXPECT_EQ(json::parse(tuned.out).at("decoder").value("kind", std::string()), "zncc-nn5") << tuned.out;
}

TEST_F(ScanEndToEndTest, RefusesWhatCannotWork) {
  // No calibration file, a rig without rows for calibration, a calibration of another rig.
  EXPECT_NE(Cli({"scan", "sim:objects", "--code", "mps16"}).exit_code, 0);
  std::ofstream(dir_.path() / "bad.json") << R"({"format": "sltune-calibration", "version": 1, "extra": 1})";
  const CliResult bad = Cli({"scan", "sim:objects", "--calibration", (dir_.path() / "bad.json").string(), "--code",
                             "mps16"});
  EXPECT_EQ(bad.exit_code, 4) << bad.err;
  EXPECT_NE(bad.err.find("calibration_json"), std::string::npos) << bad.err;
  const CliResult nothing = Cli({"calibrate", "sim:objects", "--interval", "0", "--poses", "1"});
  EXPECT_EQ(nothing.exit_code, 4) << nothing.err;  // no board in sim:objects: 0 poses kept
}

}  // namespace
}  // namespace sltune::client
