// core::CheckJsonNesting, ParseJsonInput(From), ShownJson (json_input.h) and the
// terminal-safe escaping of core::Shown (shown.h): the bounds every reader of
// outside JSON and every message about a client's value rely on.
#include "sltune/core/json_input.h"

#include <gtest/gtest.h>

#include <string>

#include "sltune/core/penalty.h"
#include "sltune/core/shown.h"

namespace sltune::core {
namespace {

std::string Nested(std::size_t levels, char open = '[', char close = ']') {
  return std::string(levels, open) + std::string(levels, close);
}

TEST(JsonNesting, AcceptsUpToTheLimitAndRefusesOneLevelMore) {
  EXPECT_TRUE(CheckJsonNesting(Nested(kMaxJsonDepth)).ok());
  const Status refused = CheckJsonNesting(Nested(kMaxJsonDepth + 1));
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(refused.message(), "not valid JSON at line 1, column 65: nested deeper than 64 levels");
  EXPECT_TRUE(ParseJsonInput(Nested(kMaxJsonDepth)).ok());
}

TEST(JsonNesting, TheCrashingInputsAreRefusedQuicklyAndWithoutRecursion) {
  // 10^5 levels once overflowed sltuned's stack (issue 27); 10^6 is 2 MB.
  for (const std::size_t levels : {std::size_t(100000), std::size_t(1000000)}) {
    for (const std::string& text :
         {Nested(levels), Nested(levels, '{', '}'), "{\"camera\": " + Nested(levels) + "}"}) {
      const auto parsed = ParseJsonInput(text);
      ASSERT_FALSE(parsed.ok()) << levels;
      EXPECT_NE(parsed.status().message().find("nested deeper than 64 levels"), std::string::npos);
      EXPECT_LT(parsed.status().message().size(), 100u);
    }
  }
}

TEST(JsonNesting, BracketsInStringsAndCommentsDoNotCount) {
  const std::string brackets(1000, '[');
  EXPECT_TRUE(CheckJsonNesting("{\"a\": \"" + brackets + "\"}").ok());
  EXPECT_TRUE(CheckJsonNesting("[\"\\\"" + brackets + "\\\\\"]")
                  .ok());  // escaped quote, then an escaped backslash
  EXPECT_FALSE(CheckJsonNesting("[\"\\\\\"" + brackets + "]").ok());  // the string ends after \\ .
  EXPECT_TRUE(CheckJsonNesting("// " + brackets + "\n{}", /*comments=*/true).ok());
  EXPECT_TRUE(CheckJsonNesting("/* " + brackets + " */{}", /*comments=*/true).ok());
  EXPECT_FALSE(CheckJsonNesting("// " + brackets + "\n{}")
                   .ok());  // not JSON without comments, refused either way
  EXPECT_TRUE(ParseJsonInput("// a comment [[[\n{\"x\": 1}", /*comments=*/true).ok());
}

TEST(JsonNesting, ParseFromPrefixesEveryErrorWithItsSource) {
  const auto bad = ParseJsonInputFrom("{\"a\": ", "plan.json");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad.status().message().rfind("plan.json: not valid JSON at line 1, column", 0), 0u);
  const auto deep = ParseJsonInputFrom(Nested(kMaxJsonDepth + 1), "slice 2");
  EXPECT_EQ(deep.status().message(),
            "slice 2: not valid JSON at line 1, column 65: nested deeper than 64 levels");
  const auto good = ParseJsonInputFrom("{\"a\": [1, 2]}", "plan.json");
  ASSERT_TRUE(good.ok());
  EXPECT_EQ((*good)["a"][1], 2);
}

TEST(JsonNesting, ParseErrorsNameAPositionNeverTheBytes) {
  const auto bad = ParseJsonInput("{\"key\": tru" + std::string(5000, 'e') + "}");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().message().rfind("not valid JSON at line 1, column", 0), 0u);
  EXPECT_LT(bad.status().message().size(), 64u);
  EXPECT_EQ(ParseJsonInput("[1e400]").status().message(),
            "not valid JSON: a number is out of range");
}

TEST(JsonNesting, PenaltyTablesOfAnyDepthAreRefusedByTheBound) {
  const auto table =
      ParsePenaltyTable("{\"offsets\": " + Nested(100000) + ", \"values\": []}", "t.json");
  ASSERT_FALSE(table.ok());
  EXPECT_NE(table.status().message().find("nested deeper than 64 levels"), std::string::npos);
}

TEST(ShownJson, StructuresByTheirSizeScalarsByAShortPrefix) {
  EXPECT_EQ(ShownJson(nlohmann::json::parse("[1, 2, 3]")), "an array of 3 items");
  EXPECT_EQ(ShownJson(nlohmann::json::parse("{\"a\": 1}")), "an object of 1 keys");
  EXPECT_EQ(ShownJson(nlohmann::json(2.5)), "2.5");
  EXPECT_EQ(ShownJson(nlohmann::json("a\x1b")), "\"a\\x1b\"");
  EXPECT_EQ(ShownJson(nlohmann::json(std::string(100, 'x'))), Shown(std::string(100, 'x')));
}

TEST(Shown, EscapesC0DelAndC1AndBytesThatAreNotUtf8) {
  EXPECT_EQ(Shown("a\x1b]0;x\x07\r\n"), "\"a\\x1b]0;x\\x07\\x0d\\x0a\"");
  EXPECT_EQ(Shown("\x7f"), "\"\\x7f\"");
  EXPECT_EQ(Shown("sim:\xc2\x9b"
                  "2J"),
            "\"sim:\\u009b2J\"");                              // U+009B, CSI in UTF-8
  EXPECT_EQ(Shown("\xc2\x80\xc2\x9f"), "\"\\u0080\\u009f\"");  // the ends of C1
  EXPECT_EQ(Shown("\x9b"
                  "2J"),
            "\"\\x9b2J\"");                                 // a lone 0x9b: CSI to an 8-bit terminal
  EXPECT_EQ(Shown("\xc0\xaf"), "\"\\xc0\\xaf\"");           // an overlong '/'
  EXPECT_EQ(Shown("\xed\xa0\x80"), "\"\\xed\\xa0\\x80\"");  // a surrogate
}

TEST(Shown, KeepsPrintableUtf8AndNeverCutsACharacterInTwo) {
  EXPECT_EQ(Shown("caf\xc3\xa9 \xc2\xa0 \xe2\x82\xac \xf0\x9f\x98\x80"),
            "\"caf\xc3\xa9 \xc2\xa0 \xe2\x82\xac \xf0\x9f\x98\x80\"");
  // 63 ASCII bytes, then a 2-byte character across the 64-byte cut.
  const std::string value = std::string(63, 'a') + "\xc3\xa9" + "tail";
  EXPECT_EQ(Shown(value), "\"" + std::string(63, 'a') + "...\" (69 bytes)");
  EXPECT_EQ(ShownBare(std::string(200, 'b')), std::string(64, 'b') + "... (200 bytes)");
}

}  // namespace
}  // namespace sltune::core
