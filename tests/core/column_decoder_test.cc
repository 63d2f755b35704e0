// core::DecodeColumns (column_decoder.h): the ZNCC family as Decode then
// RefineColumns, a code's own decoder (own_code.h) as the code decodes, the
// lit mask and the search window applied to both. Images are rendered
// directly from the patterns: pixel x of every row sees projector column x.
#include "sltune/core/column_decoder.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "sltune/core/decode.h"
#include "sltune/core/own_code.h"

namespace sltune::core {
namespace {

constexpr int kColumns = 1024;
constexpr int kRows = 2;

std::vector<float> RenderDirect(const PatternSet& patterns) {
  std::vector<float> images;
  for (int k = 0; k < patterns.num_patterns(); ++k)
    for (int y = 0; y < kRows; ++y)
      for (int x = 0; x < patterns.num_columns(); ++x) images.push_back(0.1f + 0.8f * patterns.at(k, x));
  return images;
}

OwnCode Own(const char* name, int num_patterns = 0) {
  auto code = OwnCodeOfName(name, kColumns, num_patterns);
  EXPECT_TRUE(code.ok()) << code.status().ToString();
  return *code;
}

TEST(OwnCodeTest, EachCodeHasTheKOfItsTwoForms) {
  EXPECT_EQ(Own("gray").num_patterns(), 12);
  EXPECT_FALSE(Own("gray").gray.inverse);
  EXPECT_EQ(Own("gray", 20).num_patterns(), 20);
  EXPECT_EQ(Own("gray-ps").num_patterns(), 15);
  EXPECT_EQ(Own("gray-ps", 22).num_patterns(), 22);
  EXPECT_TRUE(Own("gray-ps", 22).gray_phase_shift.inverse);
  EXPECT_EQ(Own("gray-ps").Name(), "gray-ps");

  auto odd = OwnCodeOfName("gray-ps", kColumns, 4);
  ASSERT_FALSE(odd.ok());
  EXPECT_EQ(odd.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(odd.status().message(),
            "num_patterns for gray-ps with N = 1024 must be 0 or 15 (no inverses) or 22 (with inverses), got 4");
  auto other = OwnCodeOfName("mps16", kColumns, 0);
  ASSERT_FALSE(other.ok());
  EXPECT_EQ(other.status().code(), StatusCode::kNotFound);
}

TEST(ColumnDecoderTest, TheOwnDecoderGivesSubColumnsAndNoScore) {
  for (const OwnCode& code : {Own("gray-ps"), Own("gray-ps", 22), Own("gray"), Own("gray", 20)}) {
    SCOPED_TRACE(code.Name() + " K = " + std::to_string(code.num_patterns()));
    auto patterns = MakeOwnCode(code);
    ASSERT_TRUE(patterns.ok());
    const std::vector<float> images = RenderDirect(*patterns);
    const ImageStack stack{patterns->num_patterns(), kRows, kColumns, images};
    auto decoded = DecodeColumns(ColumnDecoder(code), *patterns, stack, {});
    ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
    EXPECT_EQ(ColumnDecoder(code).Name(), "own");
    for (int p = 0; p < kRows * kColumns; ++p) {
      const int x = p % kColumns;
      ASSERT_EQ(decoded->map.column[p], x) << "pixel " << p;
      ASSERT_NEAR(decoded->column[p], x, 1e-3) << "pixel " << p;
      ASSERT_TRUE(std::isnan(decoded->map.score[p]));
    }
  }
}

TEST(ColumnDecoderTest, TheLitMaskAndTheWindowRefuseForBothFamilies) {
  const OwnCode code = Own("gray-ps");
  auto patterns = MakeOwnCode(code);
  ASSERT_TRUE(patterns.ok());
  const std::vector<float> images = RenderDirect(*patterns);
  const ImageStack stack{patterns->num_patterns(), kRows, kColumns, images};
  std::vector<std::uint8_t> lit(kRows * kColumns, 1);
  lit[10] = lit[kColumns + 500] = 0;
  ColumnDecodeOptions options;
  options.decode.min_column = 5;
  options.decode.max_column = 900;
  auto zncc = Decoder::Create({DecoderKind::kZncc, 1}, patterns->num_patterns());
  ASSERT_TRUE(zncc.ok());
  for (const ColumnDecoder& decoder : {ColumnDecoder(code), ColumnDecoder(*zncc)}) {
    SCOPED_TRACE(decoder.Name());
    auto decoded = DecodeColumns(decoder, *patterns, stack, options, lit);
    ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
    // ZNCC searches only the window, so a pixel outside it matches some
    // column inside; the own decoder decodes every column and refuses one
    // outside the window.
    const bool searches = decoder.zncc() != nullptr;
    for (int p = 0; p < kRows * kColumns; ++p) {
      const int x = p % kColumns;
      const bool inside = x >= 5 && x <= 900;
      const bool decided = lit[p] && (inside || searches);
      ASSERT_EQ(decoded->map.column[p] >= 0, decided) << "pixel " << p;
      ASSERT_EQ(std::isfinite(decoded->column[p]), decided) << "pixel " << p;
      if (!decided) continue;
      ASSERT_GE(decoded->map.column[p], 5);
      ASSERT_LE(decoded->map.column[p], 900);
      if (inside) {
        ASSERT_EQ(decoded->map.column[p], x);
      }
    }
  }
}

TEST(ColumnDecoderTest, TheZnccFamilyIsDecodeThenRefineColumns) {
  auto patterns = MakeOwnCode(Own("gray"));
  ASSERT_TRUE(patterns.ok());
  std::vector<float> images = RenderDirect(*patterns);
  for (std::size_t i = 0; i < images.size(); ++i) images[i] += 0.01f * static_cast<float>((i * 7919) % 13) / 13.0f;
  const ImageStack stack{patterns->num_patterns(), kRows, kColumns, images};
  auto zncc = Decoder::Create({DecoderKind::kZncc, 5}, patterns->num_patterns());
  ASSERT_TRUE(zncc.ok());
  ColumnDecodeOptions options;
  auto decoded = DecodeColumns(*zncc, *patterns, stack, options);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  auto map = Decode(*zncc, *patterns, stack, options.decode);
  ASSERT_TRUE(map.ok());
  auto refined = RefineColumns(*zncc, *patterns, stack, *map, options.subcolumn);
  ASSERT_TRUE(refined.ok());
  EXPECT_EQ(decoded->map.column, map->column);
  for (std::size_t p = 0; p < refined->size(); ++p)
    ASSERT_TRUE(decoded->column[p] == (*refined)[p] || (std::isnan(decoded->column[p]) && std::isnan((*refined)[p])));
}

TEST(ColumnDecoderTest, AMismatchIsRefusedNamingIt) {
  auto patterns = MakeOwnCode(Own("gray-ps"));
  ASSERT_TRUE(patterns.ok());
  const std::vector<float> images = RenderDirect(*patterns);
  const ImageStack stack{patterns->num_patterns(), kRows, kColumns, images};
  auto wrong_k = DecodeColumns(ColumnDecoder(Own("gray-ps", 22)), *patterns, stack, {});
  ASSERT_FALSE(wrong_k.ok());
  EXPECT_EQ(wrong_k.status().message(), "decoder is for K = 22 patterns; the pattern set has K = 15");
  auto short_lit = DecodeColumns(ColumnDecoder(Own("gray-ps")), *patterns, stack, {}, std::vector<std::uint8_t>(3, 1));
  ASSERT_FALSE(short_lit.ok());
  EXPECT_EQ(short_lit.status().message(), "lit must hold width x height = 2048 flags, got 3");
  ColumnDecodeOptions bad;
  bad.decode.max_column = kColumns;
  auto window = DecodeColumns(ColumnDecoder(Own("gray-ps")), *patterns, stack, bad);
  ASSERT_FALSE(window.ok());
  EXPECT_EQ(window.status().message().rfind("decode: max_column must be in [-1, 1023]", 0), 0u)
      << window.status().message();
}

TEST(ColumnDecoderTest, TheOwnThresholdsFollowTheRigsNoise) {
  const CodeDecodeOptions measured = OwnCodeThresholds(0.01, 5.0);
  EXPECT_DOUBLE_EQ(measured.min_contrast, 5.0 * std::sqrt(2.0) * 0.01);
  EXPECT_DOUBLE_EQ(measured.min_modulation, measured.min_contrast);
  EXPECT_DOUBLE_EQ(OwnCodeThresholds(0.0, 5.0).min_contrast, kOwnCodeMinThreshold);
  EXPECT_DOUBLE_EQ(OwnCodeThresholds(std::nan(""), 5.0).min_modulation, kOwnCodeMinThreshold);
  CodeDecodeOptions base;
  base.saturation_level = 2.0;
  EXPECT_EQ(OwnCodeThresholds(0.01, 5.0, base).saturation_level, 2.0);
}

}  // namespace
}  // namespace sltune::core
