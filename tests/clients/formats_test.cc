// The CLI's file formats: exact .npy bytes, CSV text, JSON and 16-bit PNG
// round trips, and errors that name the offending field.
#include <cmath>
#include <cstring>
#include <string>

#include <gtest/gtest.h>

#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"

#include "command_error.h"

namespace sltune::client {
namespace {

v1::PatternSet MakePatterns(int k, int n) {
  v1::PatternSet patterns;
  patterns.set_num_patterns(k);
  patterns.set_num_columns(n);
  for (int p = 0; p < k; ++p)
    for (int c = 0; c < n; ++c)
      patterns.add_values(0.5f + 0.5f * std::sin(0.37f * static_cast<float>(c) + static_cast<float>(p)));
  patterns.set_session_id("s-20261213-120000-abcd");
  patterns.set_iteration(250);
  patterns.set_checkpoint_id("c-00000250");
  patterns.set_rig("sim:board");
  patterns.set_decoder("zncc-nn5");
  return patterns;
}

void ExpectSameValues(const v1::PatternSet& a, const v1::PatternSet& b) {
  ASSERT_EQ(a.num_patterns(), b.num_patterns());
  ASSERT_EQ(a.num_columns(), b.num_columns());
  ASSERT_EQ(a.values_size(), b.values_size());
  for (int i = 0; i < a.values_size(); ++i) ASSERT_EQ(a.values(i), b.values(i)) << "value " << i;
}

TEST(NpyTest, HeaderBytesFollowTheSpecExactly) {
  // 10-byte preamble + HEADER_LEN 118 = 128, a multiple of 64: the dict
  // (62 characters), 55 spaces, '\n'.
  const std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (4, 1024), }";
  ASSERT_EQ(dict.size(), 62u);
  const std::string expected = std::string("\x93NUMPY\x01\x00", 8) + std::string("\x76\x00", 2) + dict +
                               std::string(55, ' ') + "\n";
  const std::string header = NpyHeader({4, 1024});
  EXPECT_EQ(header, expected);
  EXPECT_EQ(header.size(), 128u);
}

TEST(NpyTest, OneDimensionalShapeIsAPythonOneTuple) {
  const std::string header = NpyHeader({5});
  EXPECT_NE(header.find("'shape': (5,), }"), std::string::npos) << header;
  EXPECT_EQ(header.size() % 64, 0u);
  EXPECT_EQ(header.back(), '\n');
}

TEST(NpyTest, DataIsLittleEndianFloat32AfterTheHeader) {
  const std::string bytes = EncodeNpyFloat32({1.0f, -2.5f}, {1, 2});
  // The header of shape (1, 2) is 10 + 59 + 1 bytes, padded to 128.
  ASSERT_EQ(bytes.size(), 128u + 8u);
  // 1.0f = 0x3f800000, -2.5f = 0xc0200000, least significant byte first.
  EXPECT_EQ(bytes.substr(128), std::string("\x00\x00\x80\x3f\x00\x00\x20\xc0", 8));
}

TEST(NpyTest, PatternsRoundTripKByN) {
  const v1::PatternSet patterns = MakePatterns(4, 37);
  const NpyFloat32 array = DecodeNpyFloat32(PatternsToNpy(patterns));
  ASSERT_EQ(array.shape, (std::vector<std::size_t>{4, 37}));
  ASSERT_EQ(array.values.size(), 4u * 37u);
  for (int i = 0; i < patterns.values_size(); ++i) EXPECT_EQ(array.values[static_cast<std::size_t>(i)], patterns.values(i));
}

TEST(NpyTest, NanSurvives) {
  const NpyFloat32 array = DecodeNpyFloat32(EncodeNpyFloat32({NAN, 3.0f}, {2}));
  EXPECT_TRUE(std::isnan(array.values[0]));
  EXPECT_EQ(array.values[1], 3.0f);
}

TEST(NpyTest, RefusesWhatItCannotRead) {
  EXPECT_NE(ErrorOf([] { DecodeNpyFloat32("not numpy"); }).find("magic"), std::string::npos);
  std::string wrong_type = EncodeNpyFloat32({1, 2}, {2});
  wrong_type.replace(wrong_type.find("<f4"), 3, "<f8");
  EXPECT_NE(ErrorOf([&] { DecodeNpyFloat32(wrong_type); }).find("<f4"), std::string::npos);
  std::string truncated = EncodeNpyFloat32({1, 2}, {2});
  truncated.pop_back();
  EXPECT_NE(ErrorOf([&] { DecodeNpyFloat32(truncated); }).find("size"), std::string::npos);
  EXPECT_THROW(EncodeNpyFloat32({1, 2, 3}, {2, 2}), CommandError);
  // Found by fuzz_pattern_files: a shape that is not a number threw
  // std::invalid_argument from std::stoull; one whose product wraps to the
  // data's size was read as that many floats.
  std::string not_a_number = EncodeNpyFloat32({1, 2}, {2});
  not_a_number.replace(not_a_number.find("(2,)"), 4, "(x2,)");
  EXPECT_NE(ErrorOf([&] { DecodeNpyFloat32(not_a_number); }).find("whole numbers"), std::string::npos);
  std::string wrapping = EncodeNpyFloat32({1, 2}, {2, 1});
  const std::size_t length = wrapping.size();
  const std::string huge = "(4611686018427387906, 4)";  // 2^64 + 8 floats' worth of bytes: 8 after wrapping
  wrapping.replace(wrapping.find("(2, 1)"), 6, huge);
  wrapping.erase(wrapping.find('\n') - (huge.size() - 6), huge.size() - 6);  // from the header's padding
  ASSERT_EQ(wrapping.size(), length);
  EXPECT_NE(ErrorOf([&] { DecodeNpyFloat32(wrapping); }).find("does not match the shape"), std::string::npos);
}

TEST(FloatTextTest, ShortestTextThatReadsBack) {
  EXPECT_EQ(FloatText(0.1f), "0.1");
  EXPECT_EQ(FloatText(1.0f), "1");
  EXPECT_EQ(FloatText(0.0f), "0");
  EXPECT_EQ(FloatText(1e-7f), "1e-07");
  for (float v : {0.123456789f, 1.0f / 3.0f, 0.99999994f, 1.17549435e-38f})
    EXPECT_EQ(std::strtof(FloatText(v).c_str(), nullptr), v) << FloatText(v);
}

TEST(CsvTest, HeaderThenOneRowPerColumn) {
  v1::PatternSet patterns;
  patterns.set_num_patterns(2);
  patterns.set_num_columns(3);
  for (float v : {0.0f, 0.5f, 1.0f, 0.25f, 0.1f, 0.75f}) patterns.add_values(v);
  EXPECT_EQ(PatternsToCsv(patterns),
            "column,pattern_0,pattern_1\n"
            "0,0,0.25\n"
            "1,0.5,0.1\n"
            "2,1,0.75\n");
}

TEST(CsvTest, RoundTripIsExact) {
  const v1::PatternSet patterns = MakePatterns(3, 50);
  ExpectSameValues(PatternsFromCsv(PatternsToCsv(patterns)), patterns);
}

// Found by fuzz_pattern_files: a header without rows read as K x 0 patterns,
// and fields were read with strtof (garbage as 0, "nan" and 7 accepted).
TEST(CsvTest, RefusesWhatIsNotAPatternSet) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"column,pattern_0,pattern_1\n", "no column rows"},
      {"column\n0\n", "names no pattern"},
      {"column,pattern_0\n0,0.5x\n", "line 2, value 1: expected a number in [0, 1]"},
      {"column,pattern_0\n0,\n", "line 2 has 0 values, expected 1"},
      {"column,pattern_0,pattern_1\n0,,1\n", "line 2, value 1: expected a number in [0, 1]"},
      {"column,pattern_0\n0,0.5\n\n1,nan\n", "line 4, value 1: expected a number in [0, 1]"},
      {"column,pattern_0,pattern_1\n0,0.5,7\n", "line 2, value 2: expected a number in [0, 1]"},
      {"column,pattern_0,pattern_1\n0,0.5\n", "line 2 has 1 values, expected 2"},
  };
  for (const auto& [text, expected] : cases) {
    try {
      PatternsFromCsv(text);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const CommandError& error) {
      EXPECT_NE(std::string(error.what()).find(expected), std::string::npos) << error.what();
    }
  }
}

TEST(JsonTest, RoundTripIsExactWithProvenance) {
  const v1::PatternSet patterns = MakePatterns(4, 64);
  const std::string text = PatternsToJson(patterns);
  const v1::PatternSet back = PatternsFromJson(text);
  ExpectSameValues(back, patterns);
  EXPECT_EQ(back.session_id(), patterns.session_id());
  EXPECT_EQ(back.iteration(), 250);
  EXPECT_EQ(back.checkpoint_id(), "c-00000250");
  EXPECT_EQ(back.rig(), "sim:board");
  EXPECT_EQ(back.decoder(), "zncc-nn5");
}

TEST(JsonTest, DocumentedLayout) {
  v1::PatternSet patterns;
  patterns.set_num_patterns(2);
  patterns.set_num_columns(2);
  for (float v : {0.1f, 0.2f, 1.0f, 0.0f}) patterns.add_values(v);
  EXPECT_EQ(PatternsToJson(patterns),
            "{\n"
            "  \"format\": \"sltune-patterns\",\n"
            "  \"version\": 1,\n"
            "  \"num_patterns\": 2,\n"
            "  \"num_columns\": 2,\n"
            "  \"session_id\": \"\",\n"
            "  \"iteration\": 0,\n"
            "  \"checkpoint_id\": \"\",\n"
            "  \"rig\": \"\",\n"
            "  \"decoder\": \"\",\n"
            "  \"patterns\": [\n"
            "    [0.1, 0.2],\n"
            "    [1.0, 0.0]\n"
            "  ]\n"
            "}\n");
}

TEST(JsonTest, MinimalFileNeedsOnlyPatterns) {
  const v1::PatternSet patterns = PatternsFromJson(R"({"patterns": [[0, 1, 0.5], [1, 0, 0.25]]})");
  EXPECT_EQ(patterns.num_patterns(), 2);
  EXPECT_EQ(patterns.num_columns(), 3);
  EXPECT_EQ(patterns.values(5), 0.25f);
}

TEST(JsonTest, ErrorsNameTheField) {
  EXPECT_NE(ErrorOf([] { PatternsFromJson("{", "p.json"); }).find("p.json: not valid JSON"), std::string::npos);
  EXPECT_NE(ErrorOf([] { PatternsFromJson(R"({"num_patterns": 2})"); }).find("patterns: required"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { PatternsFromJson(R"({"patterns": [[0, 1], [0]]})"); }).find("patterns[1]: must be an array of 2"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { PatternsFromJson(R"({"patterns": [[0, 1.5]]})"); }).find("patterns[0][1]: is 1.5, outside [0, 1]"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { PatternsFromJson(R"({"patterns": [[0, "a"]]})"); }).find("patterns[0][1]: must be a number"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { PatternsFromJson(R"({"num_columns": 3, "patterns": [[0, 1]]})"); }).find("num_columns"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { PatternsFromJson(R"({"version": 2, "patterns": [[0]]})"); }).find("version"),
            std::string::npos);
}

TEST(PngTest, BandsHold16BitValuesExactly) {
  v1::PatternSet patterns;
  patterns.set_num_patterns(2);
  patterns.set_num_columns(4);
  for (float v : {0.0f, 1.0f, 0.5f, 0.25f, 1.0f / 65535.0f, 0.75f, 2.0f, -1.0f}) patterns.add_values(v);
  const Image16 image = DecodePng16(PatternsToPng(patterns, 3));  // through PNG bytes
  ASSERT_EQ(image.width, 4);
  ASSERT_EQ(image.height, 6);
  const std::uint16_t expected[2][4] = {{0, 65535, 32768, 16384}, {1, 49151, 65535, 0}};  // clamped to [0, 1]
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 4; ++x) EXPECT_EQ(image.at(x, y), expected[y / 3][x]) << y << "," << x;
}

TEST(PngTest, BandsRoundTripWithin16BitQuantisation) {
  const v1::PatternSet patterns = MakePatterns(4, 100);
  const v1::PatternSet back = PatternsFromBands(DecodePng16(PatternsToPng(patterns, 8)), 4);
  ASSERT_EQ(back.values_size(), patterns.values_size());
  for (int i = 0; i < patterns.values_size(); ++i) EXPECT_NEAR(back.values(i), patterns.values(i), 0.5 / 65535 + 1e-7);
}

TEST(MapTest, ColumnMapIsColumnPlusOneAndZeroWhenUndecided) {
  const Image16 image = ColumnMapToImage16({0, 5, -1, 1023}, 2, 2);
  EXPECT_EQ(image.at(0, 0), 1);
  EXPECT_EQ(image.at(1, 0), 6);
  EXPECT_EQ(image.at(0, 1), 0);
  EXPECT_EQ(image.at(1, 1), 1024);
}

TEST(PngTest, RefusesEightBitWhereSixteenIsNeeded) {
  EXPECT_THROW(DecodePng16(EncodePng8(2, 1, {0, 255})), CommandError);
  // An empty file made OpenCV throw its own cv::Exception (fuzz_camera_image).
  EXPECT_THROW(DecodePng16(""), CommandError);
  EXPECT_THROW(DecodePng16("not a png"), CommandError);
}

TEST(CameraImageTest, GreyPngsBecomeFramesAndOtherBytesAreRefused) {
  const v1::Frame frame = FrameFromImage(EncodePng8(3, 2, {0, 10, 20, 30, 40, 255}), "a.png", 0);
  EXPECT_EQ(frame.width(), 3);
  EXPECT_EQ(frame.height(), 2);
  EXPECT_EQ(frame.format(), v1::PIXEL_FORMAT_GRAY8);
  EXPECT_EQ(frame.data(), std::string("\x00\x0a\x14\x1e\x28\xff", 6));
  Image16 image16{2, 1, {7, 65535}};
  const v1::Frame frame16 = FrameFromImage(EncodePng(image16), "b.png", 12);
  EXPECT_EQ(frame16.format(), v1::PIXEL_FORMAT_GRAY16_LE);
  EXPECT_EQ(frame16.bit_depth(), 12);
  // The bare signature reaches libpng, which refuses it; anything else is refused
  // before OpenCV picks a codec (a TIFF header, a JPEG 2000 box: never decoded).
  const std::vector<std::pair<std::string, std::string>> refused = {
      {std::string(), "not a PNG file"},
      {std::string("not an image"), "not a PNG file"},
      {std::string("II*\0\x08\0\0\0", 8), "not a PNG file"},
      {std::string("\0\0\0\x0cjP  \r\n\x87\n", 12), "not a PNG file"},
      {std::string("\x89PNG\r\n\x1a\n"), "not an image OpenCV can read"}};
  for (const auto& [bytes, why] : refused) {
    try {
      FrameFromImage(bytes, "bad.png", 0);
      ADD_FAILURE() << "accepted " << bytes.size() << " bytes";
    } catch (const CommandError& error) {
      EXPECT_NE(std::string(error.what()).find("bad.png: " + why), std::string::npos) << error.what();
    }
    EXPECT_THROW(DecodePng16(bytes), CommandError);
  }
}

// JSON nested 10^5 and 10^6 levels deep in the files the CLI reads: refused
// at the bound with a position, never walked (issue 27).
TEST(DeepJsonTest, PatternFilesSpecFilesAndPlansAreRefusedAtTheBound) {
  for (const std::size_t levels : {std::size_t(100000), std::size_t(1000000)}) {
    const std::string deep = std::string(levels, '[') + std::string(levels, ']');
    for (const std::string& text : {deep, R"({"patterns": )" + deep + "}"}) {
      const std::string message = ErrorOf([&] { PatternsFromJson(text, "p.json"); });
      EXPECT_NE(message.find("p.json: not valid JSON at line 1"), std::string::npos) << message;
      EXPECT_NE(message.find("nested deeper than 64 levels"), std::string::npos) << message;
    }
    const std::string plan = ErrorOf([&] { ParseJsonText(R"({"families": )" + deep + "}", "plan.json"); });
    EXPECT_NE(plan.find("plan.json: not valid JSON at line 1, column 77"), std::string::npos) << plan;
  }
}

}  // namespace
}  // namespace sltune::client
