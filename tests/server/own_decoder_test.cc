// A code's own decoder over the real gRPC server (issue 30): gray-ps is
// decoded by its phase unless told otherwise, "own" is refused for patterns
// without one, a scan with it is reproduced bit for bit by Decode from the
// scan's frames, and both take the white frame as the cloud's texture.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "sltune/devices/rig.h"
#include "sltune/devices/sim/evaluation_truth.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/scan/calibration_json.h"
#include "tuner_server.h"
#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

using ::testing::HasSubstr;

class OwnDecoderTest : public InProcessDaemonTest {
 protected:
  void SetUp() override { StartDaemon(); }

  grpc::Status Evaluate(const std::string& code, int k, const std::string& decoder, v1::EvaluateResponse* response) {
    v1::EvaluateRequest request;
    request.set_rig("sim:board");
    request.mutable_patterns()->set_code(code);
    request.mutable_patterns()->set_num_patterns(k);
    if (!decoder.empty()) request.mutable_decoder()->set_spec(decoder);
    return Call(*stub_, &v1::Tuner::Stub::Evaluate, request, response);
  }
};

// The scene's own geometry as a calibration file: the scan checks the decode.
std::string TrueCalibrationJson(const std::string& spec) {
  auto rig = devices::CreateRig(spec);
  EXPECT_TRUE(rig.ok());
  if (!rig.ok()) return "";
  auto scene = devices::sim::SceneOf(**rig);
  EXPECT_TRUE(scene.ok());
  return scene.ok() ? scan::CalibrationToJson(devices::sim::TrueCalibration(*scene)) : "";
}

TEST_F(OwnDecoderTest, GrayPhaseShiftIsDecodedByItsPhaseByDefault) {
  v1::EvaluateResponse evaluated;
  grpc::Status status = Evaluate("gray-ps", 0, "", &evaluated);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(evaluated.decoder().kind(), "own");
  EXPECT_EQ(evaluated.patterns().decoder(), "own");
  EXPECT_EQ(evaluated.patterns().num_patterns(), 15);
  EXPECT_GT(evaluated.metrics().exact(), 0.9);

  v1::EvaluateResponse inverse;
  status = Evaluate("gray-ps", 22, "own", &inverse);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(inverse.patterns().num_patterns(), 22);
  EXPECT_GT(inverse.metrics().exact(), 0.9);

  v1::EvaluateResponse by_zncc;  // a ZNCC decoder when asked for one
  status = Evaluate("gray-ps", 0, "zncc5", &by_zncc);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(by_zncc.decoder().kind(), "zncc5");

  v1::EvaluateResponse gray;  // Gray stays ZNCC's by default; its own decoder on request
  status = Evaluate("gray", 0, "", &gray);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(gray.decoder().kind(), core::kDefaultDecoderSpec);
  status = Evaluate("gray", 20, "own", &gray);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(gray.decoder().kind(), "own");
  EXPECT_GT(gray.metrics().valid_pixels(), 0);
}

TEST_F(OwnDecoderTest, OwnIsRefusedWhereThereIsNone) {
  v1::EvaluateResponse response;
  grpc::Status status = Evaluate("hamiltonian", 4, "own", &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(status.error_message(), HasSubstr("decoder.spec own (a code's own decoder) needs patterns.code gray or gray-ps"));
  status = Evaluate("gray-ps", 5, "", &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(status.error_message(),
              HasSubstr("patterns.num_patterns for gray-ps with N = 1024 must be 0 or 15 (no inverses) or 22 (with inverses), got 5"));
  v1::EvaluateRequest tuned;
  tuned.set_rig("sim:board");
  tuned.mutable_patterns()->set_code("gray-ps");
  tuned.mutable_decoder()->set_spec("own");
  tuned.mutable_decoder()->set_tune_iterations(2);
  status = Call(*stub_, &v1::Tuner::Stub::Evaluate, tuned, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(status.error_message(), HasSubstr("decoder.tune_iterations needs a zncc-nn decoder, got own"));
}

TEST_F(OwnDecoderTest, DecodeOfAScansFramesGivesItsDepthAndItsWhiteTexture) {
  v1::ScanRequest scan;
  scan.set_rig("sim:objects");
  scan.mutable_patterns()->set_code("gray-ps");
  scan.set_calibration_json(TrueCalibrationJson("sim:objects"));
  scan.set_return_images(true);
  // A scan with its frames is about 17 MB: more than gRPC's default 4 MB a client takes.
  grpc::ChannelArguments arguments;
  arguments.SetMaxReceiveMessageSize(-1);
  auto stub = v1::Tuner::NewStub(
      grpc::CreateCustomChannel(server_->addresses().front(), grpc::InsecureChannelCredentials(), arguments));
  v1::ScanResponse scanned;
  grpc::Status status = Call(*stub, &v1::Tuner::Stub::Scan, scan, &scanned);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(scanned.decoder().kind(), "own");
  const v1::ScanCounts& counts = scanned.geometry().counts();
  EXPECT_GT(counts.points(), 640 * 480 / 2);
  EXPECT_GT(counts.unlit(), 0);
  ASSERT_EQ(scanned.images_size(), 15);

  v1::DecodeRequest decode;
  decode.mutable_patterns()->set_code("gray-ps");
  decode.set_num_columns(1024);
  *decode.mutable_images() = scanned.images();
  *decode.mutable_black_image() = scanned.black_image();
  *decode.mutable_white_image() = scanned.white_image();
  decode.set_calibration_json(scan.calibration_json());
  v1::DecodeResponse decoded;
  status = Call(*stub, &v1::Tuner::Stub::Decode, decode, &decoded);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(decoded.geometry().counts().points(), counts.points());
  EXPECT_EQ(decoded.geometry().counts().unlit(), counts.unlit());
  ASSERT_EQ(decoded.subcolumn().values_size(), scanned.column().values_size());
  for (int p = 0; p < scanned.column().values_size(); ++p) {
    const float a = scanned.column().values(p), b = decoded.subcolumn().values(p);
    ASSERT_TRUE(a == b || (std::isnan(a) && std::isnan(b))) << "pixel " << p;
  }
  // The texture: the white frame, in both (8-bit levels: the frame's values / 255).
  ASSERT_EQ(scanned.intensity().values_size(), 640 * 480);
  EXPECT_EQ(scanned.intensity().values_size(), decoded.intensity().values_size());
  const std::string& white = scanned.white_image().data();
  ASSERT_EQ(scanned.white_image().bit_depth(), 8);
  ASSERT_EQ(white.size(), static_cast<std::size_t>(640 * 480));
  for (int p = 0; p < 640 * 480; p += 97) {
    const float level = static_cast<unsigned char>(white[static_cast<std::size_t>(p)]) / 255.0f;
    ASSERT_NEAR(scanned.intensity().values(p), level, 1e-6) << "pixel " << p;
    ASSERT_EQ(scanned.intensity().values(p), decoded.intensity().values(p)) << "pixel " << p;
  }
}

}  // namespace
}  // namespace sltune::server
