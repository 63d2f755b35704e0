// The calibration file: exact round trip, and what it refuses.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <string>

#include "sltune/scan/calibration_json.h"
#include "synthetic_rig.h"

namespace sltune::scan {
namespace calibration_json_test {

// A calibration whose numbers need all 17 digits, with a used and a dropped
// pose (one never fitted).
Calibration Awkward() {
  Calibration c = testing::VirtualRigCalibration();
  c.camera.matrix = cv::Matx33d(600.0 + 1.0 / 3.0, 0, 319.5 + 1e-13, 0, 601.0 / 7.0 * 7.0 + 0.1 + 0.2, 239.5, 0, 0, 1);
  c.camera.distortion = {-0.1234567890123456789, 0.01 / 3.0, 1e-17, -2.5e-300, 0.0};
  c.camera.rms_px = 0.07071067811865475;
  c.projector.matrix(0, 2) = 511.5 - 1.0 / 9.0;
  c.projector.distortion = {0.05, 0, 0, 0, std::nextafter(0.0, 1.0)};
  c.projector.rms_px = 0.1 + 0.2;
  c.stereo_rms_px = std::sqrt(2.0) / 10.0;
  c.poses = {PoseReport{54, 0.061, 0.072, true, ""}, PoseReport{54, 1.7, 2.25, false, "stereo fit's projector rms 2.25 px"},
             PoseReport{54, 0.05, 0.06, true, ""}, PoseReport{53, 0.04, 0.08, true, ""},
             PoseReport{10, testing::kNaN, testing::kNaN, false, "only 10 of 54 corners"}};
  c.poses_used = 3;
  c.corners_used = 161;
  return c;
}

void ExpectSameBits(double a, double b, const std::string& what) {
  EXPECT_EQ(std::memcmp(&a, &b, sizeof(double)), 0) << what << ": " << a << " vs " << b;
}

TEST(ScanCalibrationJson, RoundTripIsExact) {
  const Calibration c = Awkward();
  ASSERT_TRUE(c.Check().ok()) << c.Check().ToString();
  const std::string text = CalibrationToJson(c);
  const auto back = CalibrationFromJson(text);
  ASSERT_TRUE(back.ok()) << back.status().ToString() << "\n" << text;
  for (int i = 0; i < 9; ++i) {
    ExpectSameBits(back->camera.matrix.val[i], c.camera.matrix.val[i], "camera.matrix");
    ExpectSameBits(back->projector.matrix.val[i], c.projector.matrix.val[i], "projector.matrix");
    ExpectSameBits(back->R.val[i], c.R.val[i], "R");
  }
  for (int i = 0; i < 5; ++i) {
    ExpectSameBits(back->camera.distortion[i], c.camera.distortion[i], "camera.distortion");
    ExpectSameBits(back->projector.distortion[i], c.projector.distortion[i], "projector.distortion");
  }
  for (int i = 0; i < 3; ++i) ExpectSameBits(back->T[i], c.T[i], "T");
  ExpectSameBits(back->camera.rms_px, c.camera.rms_px, "rms.camera");
  ExpectSameBits(back->projector.rms_px, c.projector.rms_px, "rms.projector");
  ExpectSameBits(back->stereo_rms_px, c.stereo_rms_px, "rms.stereo");
  EXPECT_EQ(back->board.inner_columns, 9);
  ExpectSameBits(back->board.square_m, c.board.square_m, "board.square_m");
  ASSERT_EQ(back->poses.size(), c.poses.size());
  for (std::size_t i = 0; i < c.poses.size(); ++i) {
    EXPECT_EQ(back->poses[i].corners, c.poses[i].corners);
    EXPECT_EQ(back->poses[i].used, c.poses[i].used);
    EXPECT_EQ(back->poses[i].dropped_because, c.poses[i].dropped_because);
    if (std::isnan(c.poses[i].camera_rms_px)) {
      EXPECT_TRUE(std::isnan(back->poses[i].camera_rms_px));
    } else {
      ExpectSameBits(back->poses[i].camera_rms_px, c.poses[i].camera_rms_px, "pose rms");
    }
  }
  EXPECT_EQ(back->poses_used, 3);
  EXPECT_EQ(back->corners_used, 161);
  EXPECT_EQ(CalibrationToJson(*back), text);  // and so the text too
}

TEST(ScanCalibrationJson, TheFileReadsAsDocumented) {
  const nlohmann::json j = nlohmann::json::parse(CalibrationToJson(Awkward()));
  EXPECT_EQ(j["format"], "sltune-calibration");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["camera"]["width"], 640);
  EXPECT_EQ(j["projector"]["height"], 768);
  EXPECT_EQ(j["R"].size(), 9u);
  EXPECT_DOUBLE_EQ(j["R"][2].get<double>(), Awkward().R(0, 2));  // row-major
  EXPECT_DOUBLE_EQ(j["baseline_m"].get<double>(), 0.12);
  EXPECT_TRUE(j["poses"][4]["camera_rms_px"].is_null());
  EXPECT_FALSE(j["poses"][0].contains("dropped_because"));
  EXPECT_EQ(j["poses"][1]["dropped_because"], "stereo fit's projector rms 2.25 px");
}

// The file with one edit: `key` (a JSON pointer) set to `value`, or removed.
std::string Edited(const std::string& pointer, const nlohmann::json& value, bool remove = false) {
  nlohmann::json j = nlohmann::json::parse(CalibrationToJson(Awkward()));
  if (remove) {
    j.erase(pointer);
  } else {
    j[nlohmann::json::json_pointer(pointer)] = value;
  }
  return j.dump(1);
}

std::string ErrorOf(const std::string& text) {
  const auto result = CalibrationFromJson(text);
  EXPECT_FALSE(result.ok());
  if (result.ok()) return "";
  EXPECT_EQ(result.status().code(), core::StatusCode::kInvalidArgument);
  return result.status().message();
}

TEST(ScanCalibrationJson, RefusesUnknownKeys) {
  EXPECT_EQ(ErrorOf(Edited("/colour", 1)),
            "colour is not a field of a calibration (fields: R, T, baseline_m, board, camera, corners_used, format, "
            "poses, poses_used, projector, rms, version)");
  EXPECT_EQ(ErrorOf(Edited("/camera/fxx", 600)),
            "camera.fxx is not a field of camera (fields: cx, cy, distortion, fx, fy, height, width)");
  EXPECT_EQ(ErrorOf(Edited("/poses/0/note", "x")).substr(0, 32), "poses[0].note is not a field of ");
  EXPECT_EQ(ErrorOf(Edited("/rms/total", 1)).substr(0, 31), "rms.total is not a field of rms");
}

TEST(ScanCalibrationJson, RefusesOutOfRangeAndMissingValuesNamingTheKey) {
  EXPECT_EQ(ErrorOf(Edited("/camera/fx", -1)), "camera.fx must be in (0, 1e+06], got -1");
  EXPECT_EQ(ErrorOf(Edited("/projector/width", 0)), "projector.width must be in [16, 16384], got 0");
  EXPECT_EQ(ErrorOf(Edited("/projector/width", 1.5)), "projector.width must be an integer, got 1.5");
  EXPECT_EQ(ErrorOf(Edited("/camera/distortion/1", 1e5)), "camera.distortion[1] must be in [-10000, 10000], got 1e+05");
  EXPECT_EQ(ErrorOf(Edited("/camera/distortion", {1, 2})), "camera.distortion must be an array of 5 numbers, got an array of 2 items");
  EXPECT_EQ(ErrorOf(Edited("/board/square_m", "3cm")), "board.square_m must be a number, got \"3cm\"");
  EXPECT_EQ(ErrorOf(Edited("/board/inner_rows", 9)).substr(0, 60),
            "board.inner_columns and board.inner_rows must be one odd and");
  EXPECT_EQ(ErrorOf(Edited("/T/2", 2000)), "T[2] must be in [-1000, 1000], got 2000");
  EXPECT_EQ(ErrorOf(Edited("/rms/stereo", -0.1)), "rms.stereo must be in [0, 1e+06], got -0.1");
  EXPECT_EQ(ErrorOf(Edited("/poses/0/camera_rms_px", nullptr)),
            "poses[0]: a used pose's camera_rms_px and projector_rms_px must be numbers");
  EXPECT_EQ(ErrorOf(Edited("/poses/1/used", true)),
            "poses[1].dropped_because must be a non-empty string exactly when used is false");
  EXPECT_EQ(ErrorOf(Edited("/poses_used", 4)), "poses_used must count the used poses (3), got 4");
  // |T| of the rig's T is 0.11999999999999998, not 0.12: the message shows the
  // number exactly.
  EXPECT_EQ(ErrorOf(Edited("/baseline_m", 0.13)), "baseline_m must be |T| = 0.11999999999999998, got 0.13");
  EXPECT_EQ(ErrorOf(Edited("/version", 2)), "version must be 1 (the version this program reads), got 2");
  EXPECT_EQ(ErrorOf(Edited("/format", "opencv")), "format must be \"sltune-calibration\", got \"opencv\"");
  EXPECT_EQ(ErrorOf(Edited("projector", nullptr, true)), "projector is missing");
  // A rotation that is not one, and a singular matrix cannot be written: fx
  // is refused at 0 and the skew and last row are not in the file at all.
  nlohmann::json j = nlohmann::json::parse(CalibrationToJson(Awkward()));
  j["R"] = {1, 0, 0, 0, 1, 0, 0, 0, 0.5};
  EXPECT_EQ(ErrorOf(j.dump()).substr(0, 40), "R must be a rotation (R^T R = I, det R =");
  EXPECT_EQ(ErrorOf(Edited("/projector/fy", 0)), "projector.fy must be in (0, 1e+06], got 0");
}

TEST(ScanCalibrationJson, SyntaxErrorsGiveAPositionAndNoEcho) {
  const std::string file = CalibrationToJson(Awkward());
  const std::size_t at = file.find("\"fx\"");
  ASSERT_NE(at, std::string::npos);
  // (Not text.insert: GCC 12's -Wrestrict misfires on it, bug 105329.)
  const std::string text = file.substr(0, at) + "@" + file.substr(at);
  const std::string message = ErrorOf(text);
  EXPECT_EQ(message.substr(0, 34), "calibration: not valid JSON at lin");
  EXPECT_NE(message.find("line 12, column 5"), std::string::npos) << message;
  EXPECT_EQ(ErrorOf("{\"format\": "), "calibration: not valid JSON at line 1, column 12");
  EXPECT_EQ(ErrorOf("[1, 2]"), "a calibration must be a JSON object {...}, got an array of 2 items");
  // Outside text is cut to a short prefix.
  const std::string long_key(5000, 'K');
  const std::string refused = ErrorOf(Edited("/" + long_key, 1));
  EXPECT_LT(refused.size(), 300u);
  EXPECT_EQ(refused.find(std::string(100, 'K')), std::string::npos);
  const std::string long_value = ErrorOf(Edited("/format", std::string(5000, 'V')));
  EXPECT_LT(long_value.size(), 200u);
  EXPECT_NE(long_value.find("(5000 bytes)"), std::string::npos) << long_value;
  EXPECT_EQ(ErrorOf(std::string(kMaxCalibrationFileBytes + 1, ' ')),
            "a calibration file must be at most 1048576 bytes, got 1048577");
}

// Once a stack overflow through the daemon's Scan and Decode (issue 27): the
// refusal dumped the nested value, which recursed once per level.
TEST(ScanCalibrationJson, DeepNestingIsRefusedAtTheBoundWherePutItIs) {
  for (const std::size_t levels : {std::size_t(100000), std::size_t(1000000)}) {
    const std::string deep = std::string(levels, '[') + std::string(levels, ']');
    const std::string head = R"({"format": "sltune-calibration", "version": 1, )";
    for (const std::string& text : {deep, R"({"format": )" + deep + "}", head + R"("camera": )" + deep + "}",
                                    head + R"("poses": [)" + deep + "]}"}) {
      const auto result = CalibrationFromJson(text);
      ASSERT_FALSE(result.ok());
      // 10^6 levels (2 MB) is also past the file's size; either refusal is bounded.
      EXPECT_TRUE(result.status().message().find("nested deeper than 64 levels") != std::string::npos ||
                  result.status().message().find("at most 1048576 bytes") != std::string::npos)
          << result.status().message();
      EXPECT_LT(result.status().message().size(), 200u);
    }
  }
  // A wrong value's refusal shows its kind and size, not its serialisation.
  EXPECT_EQ(ErrorOf(Edited("/camera", nlohmann::json::array({1, 2, 3}))),
            "camera must be an object {...}, got an array of 3 items");
}

}  // namespace calibration_json_test
}  // namespace sltune::scan
