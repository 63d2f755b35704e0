// Requests a hostile client can send, through a real daemon (issue 27): JSON
// nested 10^5 and 10^6 levels deep where the API takes JSON text, strings of
// a megabyte, control characters (C0, DEL, C1) and malformed ids in every
// kind of field. Each reply must be a bounded, terminal-safe refusal naming
// the field, and the daemon must answer the next call.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "request_limits.h"
#include "sltune/scan/calibration_json.h"
#include "sltune/v1/field_limits.pb.h"
#include "tuner_server.h"
#include "tuner_service_test_util.h"

namespace sltune::server {
namespace {

using ::testing::HasSubstr;

// What a message may not hold: a C0 byte, DEL, or C1 in UTF-8 (U+0080-U+009F).
bool HasControlCharacter(const std::string& text) {
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c == 0x7f) return true;
    if (c == 0xc2 && i + 1 < text.size() && static_cast<unsigned char>(text[i + 1]) < 0xa0)
      return true;
    if (c >= 0x80 && c <= 0x9f) return true;  // a lone C1 byte (not UTF-8 at all)
  }
  return false;
}

std::string Deep(std::size_t levels) { return std::string(levels, '[') + std::string(levels, ']'); }

class HostileRequestsTest : public InProcessDaemonTest {
 protected:
  void SetUp() override { StartDaemon(); }

  // A refusal as the API promises it: the code, the field named, at most
  // 1 KiB, no control character, and the daemon still answering.
  void ExpectRefused(const grpc::Status& status, grpc::StatusCode code, const std::string& text) {
    EXPECT_EQ(status.error_code(), code) << status.error_code() << ": " << status.error_message();
    EXPECT_THAT(status.error_message(), HasSubstr(text));
    EXPECT_LE(status.error_message().size(), 1024u);
    EXPECT_FALSE(HasControlCharacter(status.error_message())) << status.error_message();
    v1::VersionInfo version;
    EXPECT_TRUE(Call(*stub_, &v1::Tuner::Stub::GetVersion, v1::GetVersionRequest(), &version).ok())
        << "the daemon stopped answering";
  }

  v1::ScanRequest ScanOf(const std::string& calibration_json) {
    v1::ScanRequest request;
    request.set_rig("sim:objects");
    request.mutable_patterns()->set_code("gray");
    request.set_calibration_json(calibration_json);
    return request;
  }

  v1::DecodeRequest DecodeOf(const std::string& calibration_json) {
    v1::DecodeRequest request;
    request.mutable_patterns()->set_code("gray");
    request.set_num_columns(64);  // Gray: 8 patterns for N = 64, without inverses
    request.mutable_decoder()->set_spec("zncc");
    for (int k = 0; k < 8; ++k) {
      v1::Frame* frame = request.add_images();
      frame->set_width(8);
      frame->set_height(8);
      frame->set_bit_depth(8);
      frame->set_format(v1::PIXEL_FORMAT_GRAY8);
      frame->set_data(std::string(64, static_cast<char>(30 * k)));
    }
    request.set_calibration_json(calibration_json);
    return request;
  }

};

// Once a SIGSEGV of sltuned (d9fb782): the refusal dumped the value, which recursed per level.
TEST_F(HostileRequestsTest, DeeplyNestedCalibrationJsonIsRefusedByScanAndDecode) {
  const std::string head = R"({"format": "sltune-calibration", "version": 1, )";
  for (const std::size_t levels : {std::size_t(100000), std::size_t(400000)}) {
    for (const std::string& json : {Deep(levels), R"({"format": )" + Deep(levels) + "}",
                                    head + R"("camera": )" + Deep(levels) + "}",
                                    head + R"("poses": [)" + Deep(levels) + "]}"}) {
      SCOPED_TRACE(json.substr(0, 60));
      v1::ScanResponse scanned;
      ExpectRefused(Call(*stub_, &v1::Tuner::Stub::Scan, ScanOf(json), &scanned),
                    grpc::StatusCode::INVALID_ARGUMENT,
                    "calibration_json: calibration: not valid JSON at line 1");
      v1::DecodeResponse decoded;
      ExpectRefused(Call(*stub_, &v1::Tuner::Stub::Decode, DecodeOf(json), &decoded),
                    grpc::StatusCode::INVALID_ARGUMENT, "nested deeper than 64 levels");
    }
  }
  // 10^6 levels (2 MB) is past the field's 1 MiB, refused before it is read.
  v1::ScanResponse scanned;
  ExpectRefused(Call(*stub_, &v1::Tuner::Stub::Scan, ScanOf(Deep(1000000)), &scanned),
                grpc::StatusCode::INVALID_ARGUMENT,
                "calibration_json: at most 1048576 bytes, got 2000000");
}

TEST_F(HostileRequestsTest, TheCalibrationFieldsLimitIsTheCalibrationReadersOwn) {
  const auto* field = v1::ScanRequest::descriptor()->FindFieldByName("calibration_json");
  EXPECT_EQ(field->options().GetExtension(v1::max_bytes), scan::kMaxCalibrationFileBytes);
  field = v1::DecodeRequest::descriptor()->FindFieldByName("calibration_json");
  EXPECT_EQ(field->options().GetExtension(v1::max_bytes), scan::kMaxCalibrationFileBytes);
}

// Once echoed raw (d9fb782): C1 was not escaped, and a warm start's session id
// was looked up unchecked and came back in a NOT_FOUND.
TEST_F(HostileRequestsTest, ControlCharactersNeverComeBackRaw) {
  v1::RigInfo rig;
  v1::GetRigRequest get_rig;
  get_rig.set_spec(
      "sim:\xc2\x9b"
      "2J\x1b[2J\x7f");  // proto3 strings are UTF-8: a lone 0x9b cannot arrive
  ExpectRefused(Call(*stub_, &v1::Tuner::Stub::GetRig, get_rig, &rig),
                grpc::StatusCode::INVALID_ARGUMENT, "\\u009b2J\\x1b[2J\\x7f");

  v1::CreateSessionRequest create;
  create.set_rig("sim:board");
  create.mutable_warm_start()->mutable_patterns()->mutable_session()->set_session_id(
      "\x1b]0;pwned\x07\r\n");
  v1::Session session;
  ExpectRefused(Call(*stub_, &v1::Tuner::Stub::CreateSession, create, &session),
                grpc::StatusCode::INVALID_ARGUMENT,
                "warm_start.patterns.session.session_id: must be an id of 1 to 128 letters");
  EXPECT_THAT(Call(*stub_, &v1::Tuner::Stub::CreateSession, create, &session).error_message(),
              HasSubstr("\\x1b]0;pwned\\x07\\x0d\\x0a"));
}

// Once NOT_FOUND (d9fb782): the documented answer to a malformed id is INVALID_ARGUMENT.
TEST_F(HostileRequestsTest, MalformedIdsAreInvalidWhereverTheyAre) {
  for (const std::string& bad :
       std::vector<std::string>{"../../etc", "/etc/passwd", ".hidden", std::string(129, 's')}) {
    SCOPED_TRACE(bad);
    v1::CreateSessionRequest create;
    create.set_rig("sim:board");
    create.mutable_warm_start()->mutable_decoder()->mutable_session()->set_session_id(bad);
    v1::Session session;
    ExpectRefused(Call(*stub_, &v1::Tuner::Stub::CreateSession, create, &session),
                  grpc::StatusCode::INVALID_ARGUMENT, "warm_start.decoder.session.session_id:");
    v1::EvaluateRequest evaluate;
    evaluate.set_rig("sim:board");
    evaluate.mutable_patterns()->mutable_session()->set_session_id("s-1");
    evaluate.mutable_patterns()->mutable_session()->set_checkpoint_id(bad);
    evaluate.mutable_decoder()->set_spec("zncc");
    v1::EvaluateResponse evaluated;
    ExpectRefused(Call(*stub_, &v1::Tuner::Stub::Evaluate, evaluate, &evaluated),
                  grpc::StatusCode::INVALID_ARGUMENT,
                  "patterns.session.checkpoint_id: must be an id");
  }
}

// Once unbounded (decoder.weights.kind) or echoed up to 937 bytes (d9fb782).
TEST_F(HostileRequestsTest, LongStringsAreRefusedByLengthAndEchoedAtMost64Bytes) {
  v1::DecodeRequest decode = DecodeOf("");
  decode.mutable_decoder()->mutable_weights()->set_kind(std::string(1 << 20, 'k'));
  v1::DecodeResponse decoded;
  ExpectRefused(Call(*stub_, &v1::Tuner::Stub::Decode, decode, &decoded),
                grpc::StatusCode::INVALID_ARGUMENT,
                "decoder.weights.kind: at most 4096 bytes, got 1048576");

  const std::string long_value(937, 'x');
  const std::string cut = std::string(64, 'x') + "...\" (937 bytes)";
  const std::string too_much(65, 'x');
  v1::Session session;
  for (const char* field : {"preset", "decoder", "penalty"}) {
    SCOPED_TRACE(field);
    v1::CreateSessionRequest create;
    create.set_rig("sim:board");
    auto* spec = create.mutable_spec();
    spec->GetReflection()->SetString(spec, spec->GetDescriptor()->FindFieldByName(field),
                                     long_value);
    const grpc::Status status = Call(*stub_, &v1::Tuner::Stub::CreateSession, create, &session);
    ExpectRefused(status, grpc::StatusCode::INVALID_ARGUMENT, cut);
    EXPECT_THAT(status.error_message(), ::testing::Not(HasSubstr(too_much)));
  }
  v1::EvaluateRequest evaluate;
  evaluate.set_rig("sim:board");
  evaluate.mutable_patterns()->set_code(long_value);
  evaluate.mutable_decoder()->set_spec("zncc");
  v1::EvaluateResponse evaluated;
  grpc::Status status = Call(*stub_, &v1::Tuner::Stub::Evaluate, evaluate, &evaluated);
  ExpectRefused(status, grpc::StatusCode::INVALID_ARGUMENT, cut);
  EXPECT_THAT(status.error_message(), ::testing::Not(HasSubstr(too_much)));
  evaluate.mutable_patterns()->set_code("gray");
  evaluate.mutable_decoder()->set_spec(long_value);
  status = Call(*stub_, &v1::Tuner::Stub::Evaluate, evaluate, &evaluated);
  ExpectRefused(status, grpc::StatusCode::INVALID_ARGUMENT, cut);
  EXPECT_THAT(status.error_message(), ::testing::Not(HasSubstr(too_much)));
}

TEST(RequestStrings, TheWalkReachesRepeatedMessagesAndMapKeysAndNamesTheirPath) {
  v1::CalibrateRequest calibrate;
  calibrate.set_rig(std::string(4097, 'r'));
  EXPECT_EQ(CheckRequestStrings(calibrate).message(), "rig: at most 4096 bytes, got 4097");
  v1::DecodeRequest decode;
  (*decode.mutable_decoder()->mutable_weights()->mutable_layout())[std::string(5000, 'L')] = 1;
  EXPECT_EQ(CheckRequestStrings(decode).message(),
            "decoder.weights.layout[0].key: at most 4096 bytes, got 5000");
  v1::CreateSessionRequest create;
  create.set_name(std::string(513, 'n'));
  EXPECT_EQ(CheckRequestStrings(create).message(), "name: at most 512 bytes, got 513");
  create.set_name("ok");
  create.mutable_warm_start()->mutable_patterns()->mutable_session()->set_session_id(
      "s-20260101-120000-ab12");
  create.mutable_warm_start()->mutable_patterns()->mutable_session()->set_checkpoint_id(
      "c-00000300");
  EXPECT_TRUE(CheckRequestStrings(create).ok());
}

}  // namespace
}  // namespace sltune::server
