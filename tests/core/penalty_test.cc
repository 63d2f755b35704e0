#include "sltune/core/penalty.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "numbers.h"  // core/src: kNaN, kInf

namespace sltune::core {
namespace {

// Offsets covering negative, zero, the rounding ties and far values.
const std::vector<double> kProbeOffsets = {-1e6,  -250.0, -7.5,  -4.0, -2.5,  -1.5, -1.2, -0.5,
                                           -0.49, -1e-9,  0.0,   0.3,  0.49,  0.5,  0.51, 1.0,
                                           1.5,   2.6,    4.685, 5.0,  37.25, 1e6};

// The definitions of penalty.h, written out independently of the implementation.
double ToleranceDefinition(double x, int eps) { return std::abs(std::ceil(x - 0.5)) <= eps ? 0.0 : 1.0; }
double HuberDefinition(double x, double s) {
  return std::abs(x) <= s ? x * x / 2 : s * (std::abs(x) - s / 2);
}
double CauchyDefinition(double x, double s) { return s * s / 2 * std::log(1 + (x / s) * (x / s)); }
double TukeyDefinition(double x, double s) {
  if (std::abs(x) > s) return s * s / 6;
  return s * s / 6 * (1 - std::pow(1 - (x / s) * (x / s), 3));
}

void ExpectMatchesDefinition(const Penalty& penalty, const std::function<double(double)>& rho) {
  SCOPED_TRACE(penalty.ToString());
  for (double x : kProbeOffsets) {
    const double expected = rho(x);
    const double tolerance = 1e-13 * std::max(1.0, std::abs(expected));
    EXPECT_NEAR(penalty(x), expected, tolerance) << "x = " << x;
  }
}

TEST(PenaltyTest, ToleranceMatchesDefinition) {
  for (int eps : {0, 1, 2, 5}) {
    ExpectMatchesDefinition(Penalty::Tolerance(eps),
                            [eps](double x) { return ToleranceDefinition(x, eps); });
  }
}

TEST(PenaltyTest, ToleranceRoundsHalfUp) {
  // [x] = ceil(x - 0.5): column n = 11 with g = 10.5 is "no error", as in the
  // metrics (round(10.5) = 11), and n = 10 is one column off.
  const Penalty tol0 = Penalty::Tolerance(0);
  EXPECT_EQ(tol0(0.0), 0.0);
  EXPECT_EQ(tol0(0.49), 0.0);
  EXPECT_EQ(tol0(-0.49), 0.0);
  EXPECT_EQ(tol0(0.5), 0.0);
  EXPECT_EQ(tol0(-0.5), 1.0);
  EXPECT_EQ(tol0(0.51), 1.0);
  const Penalty tol2 = Penalty::Tolerance(2);
  EXPECT_EQ(tol2(2.49), 0.0);
  EXPECT_EQ(tol2(-2.49), 0.0);
  EXPECT_EQ(tol2(2.5), 0.0);   // ties round up: [2.5] = 2 ...
  EXPECT_EQ(tol2(-2.5), 1.0);  // ... and [-2.5] = -3
  EXPECT_EQ(tol2(3.49), 1.0);
  EXPECT_EQ(tol2(1e300), 1.0);
  EXPECT_EQ(tol2(-kInf), 1.0);
  EXPECT_EQ(tol2.tolerance(), 2);
}

TEST(PenaltyTest, L1AndL2MatchDefinition) {
  ExpectMatchesDefinition(Penalty::L1(), [](double x) { return std::abs(x); });
  ExpectMatchesDefinition(Penalty::L2(), [](double x) { return x * x; });
  EXPECT_EQ(Penalty::L1()(-3.25), 3.25);
  EXPECT_EQ(Penalty::L2()(-3.0), 9.0);
}

TEST(PenaltyTest, MEstimatorsMatchDefinition) {
  for (double s : {0.5, 1.0, 2.0, 4.685}) {
    ExpectMatchesDefinition(Penalty::Huber(s), [s](double x) { return HuberDefinition(x, s); });
    ExpectMatchesDefinition(Penalty::Cauchy(s), [s](double x) { return CauchyDefinition(x, s); });
    ExpectMatchesDefinition(Penalty::Tukey(s), [s](double x) { return TukeyDefinition(x, s); });
  }
  // A few values worked by hand.
  EXPECT_DOUBLE_EQ(Penalty::Huber(1.0)(0.5), 0.125);
  EXPECT_DOUBLE_EQ(Penalty::Huber(1.0)(-3.0), 2.5);
  EXPECT_DOUBLE_EQ(Penalty::Huber(2.0)(2.0), 2.0);
  EXPECT_DOUBLE_EQ(Penalty::Cauchy(1.0)(1.0), 0.5 * std::log(2.0));
  EXPECT_DOUBLE_EQ(Penalty::Cauchy(2.0)(-2.0), 2.0 * std::log(2.0));
  EXPECT_DOUBLE_EQ(Penalty::Tukey(3.0)(-3.0), 1.5);
  EXPECT_DOUBLE_EQ(Penalty::Tukey(3.0)(100.0), 1.5);
  EXPECT_DOUBLE_EQ(Penalty::Tukey(2.0)(1.0), 4.0 / 6.0 * (1.0 - 0.75 * 0.75 * 0.75));
}

TEST(PenaltyTest, ContinuousPenaltiesAreAccurateNearZero) {
  // Tukey's 1 - (1 - w)^3 cancels badly if written naively; near 0 it is ~S^2 w / 2.
  const double s = 4.685;
  const double x = 1e-6;
  EXPECT_NEAR(Penalty::Tukey(s)(x), x * x / 2, 1e-12 * x * x);
  EXPECT_NEAR(Penalty::Cauchy(s)(x), x * x / 2, 1e-12 * x * x);
  EXPECT_EQ(Penalty::Huber(s)(0.0), 0.0);
  EXPECT_EQ(Penalty::Tukey(s)(0.0), 0.0);
  EXPECT_EQ(Penalty::Cauchy(s)(0.0), 0.0);
}

TEST(PenaltyTest, ExtremeOffsets) {
  const std::vector<Penalty> penalties = {Penalty::Tolerance(1), Penalty::L1(),
                                          Penalty::L2(),         Penalty::Huber(1.0),
                                          Penalty::Cauchy(1.0),  Penalty::Tukey(4.685)};
  for (const Penalty& p : penalties) {
    EXPECT_TRUE(std::isnan(p(kNaN))) << p.ToString();
  }
  EXPECT_EQ(Penalty::L1()(kInf), kInf);
  EXPECT_EQ(Penalty::L2()(-kInf), kInf);
  EXPECT_EQ(Penalty::Huber(1.0)(-kInf), kInf);
  EXPECT_EQ(Penalty::Cauchy(1.0)(kInf), kInf);
  EXPECT_DOUBLE_EQ(Penalty::Tukey(4.685)(-kInf), 4.685 * 4.685 / 6);
  EXPECT_EQ(Penalty::Tolerance(1)(kInf), 1.0);
  // Cauchy grows like S^2 log|x/S| and must stay finite where (x/S)^2 overflows.
  const double far = 1e300;
  EXPECT_NEAR(Penalty::Cauchy(2.0)(far), 4.0 * std::log(far / 2.0), 1e-12 * std::log(far));
  EXPECT_NEAR(Penalty::Cauchy(2.0)(-far), 4.0 * std::log(far / 2.0), 1e-12 * std::log(far));
  EXPECT_EQ(Penalty::L2()(1e200), kInf);  // the true value is above the double range
}

TEST(PenaltyTest, FactoriesClampOutOfRangeArguments) {
  EXPECT_EQ(Penalty::Tolerance(-3).tolerance(), 0);
  EXPECT_EQ(Penalty::Tolerance(2000000).tolerance(), kMaxPenaltyTolerance);
  EXPECT_EQ(Penalty::Huber(-1.0).scale(), kMinPenaltyScale);
  EXPECT_EQ(Penalty::Cauchy(1e300).scale(), kMaxPenaltyScale);
  EXPECT_EQ(Penalty::Tukey(kNaN).scale(), kDefaultTukeyScale);
  EXPECT_EQ(Penalty::Huber(kNaN).scale(), kDefaultHuberScale);
}

// ---- Fill

Penalty MakeTable() {
  StatusOr<Penalty> table = Penalty::Table({-2, -1, 0, 1, 3}, {0.75, 0.25, 0.0, 0.5, 0.9}, 2.0);
  EXPECT_TRUE(table.ok()) << table.status().ToString();
  return *table;
}

std::vector<Penalty> AllKinds() {
  return {Penalty::Tolerance(0), Penalty::Tolerance(2), Penalty::L1(),         Penalty::L2(),
          Penalty::Huber(1.5),   Penalty::Cauchy(2.0),  Penalty::Tukey(4.685), MakeTable()};
}

template <typename T>
void ExpectFillMatchesOperator(const Penalty& penalty, T g, int first, int count) {
  SCOPED_TRACE(::testing::Message() << penalty.ToString() << " g=" << g << " first=" << first
                                  << " count=" << count);
  std::vector<T> out(count + 1, T(-12345));  // sentinel past the end
  penalty.Fill<T>(g, first, count, out.data());
  EXPECT_EQ(out[count], T(-12345)) << "Fill wrote past count";
  for (int i = 0; i < count; ++i) {
    const double expected = penalty(static_cast<double>(first + i) - static_cast<double>(g));
    if (std::isnan(expected)) {
      EXPECT_TRUE(std::isnan(out[i])) << "n=" << first + i;
    } else if constexpr (std::is_same_v<T, double>) {
      EXPECT_DOUBLE_EQ(out[i], expected) << "n=" << first + i;
    } else if (std::abs(expected) > std::numeric_limits<float>::max()) {
      EXPECT_EQ(out[i], std::numeric_limits<float>::infinity()) << "n=" << first + i;
    } else {
      // Float arithmetic on the float-rounded offset.
      EXPECT_NEAR(out[i], expected, 2e-6 * std::max(1.0, std::abs(expected))) << "n=" << first + i;
    }
  }
}

template <typename T>
void ExpectFillMatchesOperatorForAllKinds() {
  const std::vector<double> centres = {0.0,  3.25,  3.5,   -2.5,  1000.7, 8191.5,
                                       1e-7, -1e-7, 40.49, 12.51, 0.5,    -0.5};
  for (const Penalty& penalty : AllKinds()) {
    for (double g : centres) {
      ExpectFillMatchesOperator<T>(penalty, static_cast<T>(g), -8, 64);
      ExpectFillMatchesOperator<T>(penalty, static_cast<T>(g), static_cast<int>(g) - 10, 21);
    }
    ExpectFillMatchesOperator<T>(penalty, T(3840.25), 0, 3840);
    ExpectFillMatchesOperator<T>(penalty, T(1e30), 0, 16);  // every column far away
    ExpectFillMatchesOperator<T>(penalty, T(-1e30), 0, 16);
    ExpectFillMatchesOperator<T>(penalty, std::numeric_limits<T>::infinity(), 0, 8);
    ExpectFillMatchesOperator<T>(penalty, -std::numeric_limits<T>::infinity(), 0, 8);
    ExpectFillMatchesOperator<T>(penalty, std::numeric_limits<T>::quiet_NaN(), 0, 8);
    ExpectFillMatchesOperator<T>(penalty, T(5.5), 5, 1);  // single column
    ExpectFillMatchesOperator<T>(penalty, T(5.5), 5, 0);  // nothing to do
  }
}

TEST(PenaltyFillTest, MatchesOperatorDouble) { ExpectFillMatchesOperatorForAllKinds<double>(); }
TEST(PenaltyFillTest, MatchesOperatorFloat) { ExpectFillMatchesOperatorForAllKinds<float>(); }

TEST(PenaltyFillTest, ToleranceZeroRunIsWhereRoundedOffsetIsSmall) {
  // g = 10.3: offsets n - g round to 0 only at n = 10; tol:2 covers n = 8..12.
  std::vector<double> out(20);
  Penalty::Tolerance(2).Fill<double>(10.3, 0, 20, out.data());
  for (int n = 0; n < 20; ++n) EXPECT_EQ(out[n], n >= 8 && n <= 12 ? 0.0 : 1.0) << n;
  // A tie: g = 10.5 rounds to 11 in the metrics, so tol:0 is 0 at n = 11 only
  // (offsets 0.5 -> 0 and -0.5 -> -1).
  Penalty::Tolerance(0).Fill<double>(10.5, 0, 20, out.data());
  for (int n = 0; n < 20; ++n) EXPECT_EQ(out[n], n == 11 ? 0.0 : 1.0) << n;
}

TEST(PenaltyFillTest, TableFillsDefaultOutsideAndGapsInside) {
  const Penalty table = MakeTable();  // offsets -2..1 and 3; 2 is a gap
  std::vector<float> out(10);
  table.Fill<float>(4.0f, 0, 10, out.data());
  const std::vector<float> expected = {2.0f, 2.0f, 0.75f, 0.25f, 0.0f,
                                       0.5f, 2.0f, 0.9f,  2.0f,  2.0f};
  for (int n = 0; n < 10; ++n) EXPECT_EQ(out[n], expected[n]) << n;
}

// ---- Parsing

TEST(ParsePenaltyTest, AcceptsEveryFormAndPrintsCanonicalSpecs) {
  const std::vector<std::pair<std::string, std::string>> cases = {{"tol:0", "tol:0"},
                                                                  {"tol:1", "tol:1"},
                                                                  {"tol:007", "tol:7"},
                                                                  {"tol:1000000", "tol:1000000"},
                                                                  {"l1", "l1"},
                                                                  {"l2", "l2"},
                                                                  {"huber", "huber:1"},
                                                                  {"huber:2", "huber:2"},
                                                                  {"huber:0.25", "huber:0.25"},
                                                                  {"cauchy", "cauchy:1"},
                                                                  {"cauchy:1.5", "cauchy:1.5"},
                                                                  {"tukey", "tukey:4.685"},
                                                                  {"tukey:4.685", "tukey:4.685"},
                                                                  {"huber:1e-6", "huber:1e-06"},
                                                                  {"huber:1e6", "huber:1e+06"},
                                                                  {"cauchy:2.0e0", "cauchy:2"}};
  for (const auto& [spec, canonical] : cases) {
    StatusOr<Penalty> penalty = ParsePenalty(spec);
    ASSERT_TRUE(penalty.ok()) << spec << ": " << penalty.status().ToString();
    EXPECT_EQ(penalty->ToString(), canonical) << spec;
    // The canonical form parses back to the same penalty.
    StatusOr<Penalty> again = ParsePenalty(canonical);
    ASSERT_TRUE(again.ok()) << canonical;
    EXPECT_EQ(again->kind(), penalty->kind());
    EXPECT_EQ(again->scale(), penalty->scale());
    EXPECT_EQ(again->tolerance(), penalty->tolerance());
  }
  EXPECT_EQ(ParsePenalty("tol:3")->kind(), PenaltyKind::kTolerance);
  EXPECT_EQ(ParsePenalty("tol:3")->tolerance(), 3);
  EXPECT_EQ(ParsePenalty("cauchy:1.5")->kind(), PenaltyKind::kCauchy);
  EXPECT_EQ(ParsePenalty("cauchy:1.5")->scale(), 1.5);
  EXPECT_EQ(ParsePenalty("tukey")->scale(), 4.685);
}

TEST(ParsePenaltyTest, RefusesBadSpecsNamingTheProblem) {
  // spec -> a fragment the message must contain (besides the spec itself).
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "unknown penalty"},
      {"L1", "unknown penalty \"L1\""},
      {" l1", "unknown penalty"},
      {"l3", "expected one of tol:E, l1, l2"},
      {"tol", "tolerance is missing"},
      {"tol:", "tolerance is missing"},
      {"tol:1x", "tolerance \"1x\" is not an integer"},
      {"tol:1.5", "is not an integer"},
      {"tol:+1", "is not an integer"},
      {"tol: 1", "is not an integer"},
      {"tol:-1", "tolerance must be in 0..1000000, got -1"},
      {"tol:1000001", "tolerance must be in 0..1000000"},
      {"tol:99999999999999999999999", "out of range"},
      {"l1:3", "l1 takes no parameter"},
      {"l2:", "l2 takes no parameter"},
      {"huber:", "scale is empty"},
      {"huber:-1", "scale must be > 0"},
      {"huber:0", "scale must be > 0"},
      {"cauchy:nan", "scale must be a finite number"},
      {"tukey:inf", "scale must be a finite number"},
      {"huber:2x", "scale \"2x\" is not a number"},
      {"cauchy:abc", "is not a number"},
      {"tukey:1e9", "scale must be in [1e-06, 1e+06]"},
      {"huber:1e-7", "scale must be in [1e-06, 1e+06]"},
      {"huber:1:2", "is not a number"},
      {"table", "table needs a file"},
      {"table:", "table needs a file"},
  };
  for (const auto& [spec, fragment] : cases) {
    StatusOr<Penalty> penalty = ParsePenalty(spec);
    ASSERT_FALSE(penalty.ok()) << "accepted '" << spec << "'";
    EXPECT_EQ(penalty.status().code(), StatusCode::kInvalidArgument) << spec;
    const std::string& message = penalty.status().message();
    EXPECT_NE(message.find("penalty spec \"" + spec + "\""), std::string::npos) << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << "spec '" << spec << "': " << message;
  }
}

// Found by fuzz_penalty: a spec (or its parameter) was echoed whole, so a
// megabyte of spec made a megabyte of message. Shown cuts it to a prefix.
TEST(ParsePenaltyTest, MessagesShowAShortPrefixOfALongSpec) {
  for (const std::string& spec : {"huber:" + std::string(100000, '7') + "x", std::string(100000, 'q'),
                                  "tol:" + std::string(5000, '1')}) {
    StatusOr<Penalty> penalty = ParsePenalty(spec);
    ASSERT_FALSE(penalty.ok());
    EXPECT_LT(penalty.status().message().size(), 400u) << penalty.status().message().substr(0, 400);
    EXPECT_NE(penalty.status().message().find("bytes)"), std::string::npos) << penalty.status().message().substr(0, 400);
  }
  StatusOr<Penalty> table = ParsePenaltyTable("{\"" + std::string(50000, 'k') + "\": 1}", "t.json");
  ASSERT_FALSE(table.ok());
  EXPECT_LT(table.status().message().size(), 400u);
}

TEST(ParsePenaltyTest, TableWithoutReaderIsAFailedPrecondition) {
  StatusOr<Penalty> penalty = ParsePenalty("table:rho.json");
  ASSERT_FALSE(penalty.ok());
  EXPECT_EQ(penalty.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(penalty.status().message().find("reader"), std::string::npos);
}

// ---- Tables

constexpr const char* kTableJson =
    R"({"offsets": [-1, 0, 1, 4], "values": [0.5, 0, 0.25, 0.125], "default": 3})";

void ExpectIsExampleTable(const Penalty& table) {
  EXPECT_EQ(table.kind(), PenaltyKind::kTable);
  EXPECT_EQ(table.ToString(), "table");
  // Ties round up ([x] = ceil(x - 0.5)): 0.5 -> 0, 1.5 -> 1, 4.5 -> 4, -0.5 -> -1.
  const std::map<double, double> expected = {{-1.2, 0.5}, {-0.5, 0.5},   {-0.49, 0.0}, {0.0, 0.0},
                                             {0.49, 0.0}, {0.5, 0.0},    {0.51, 0.25}, {1.4, 0.25},
                                             {1.5, 0.25}, {1.51, 3.0},   {2.0, 3.0},   {3.6, 0.125},
                                             {4.0, 0.125}, {4.5, 0.125}, {4.51, 3.0},
                                             {-1.5, 3.0}, {-1e300, 3.0}, {1e300, 3.0}, {kInf, 3.0}};
  for (const auto& [x, rho] : expected) EXPECT_EQ(table(x), rho) << "x = " << x;
  EXPECT_TRUE(std::isnan(table(kNaN)));
}

TEST(PenaltyTableTest, FromJsonText) {
  StatusOr<Penalty> table = ParsePenaltyTable(kTableJson, "inline");
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  ExpectIsExampleTable(*table);
}

TEST(PenaltyTableTest, DefaultIsOptional) {
  StatusOr<Penalty> table = ParsePenaltyTable(R"({"offsets": [0], "values": [0]})", "t");
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  EXPECT_EQ((*table)(0.0), 0.0);
  EXPECT_EQ((*table)(1.0), 1.0);
}

TEST(PenaltyTableTest, ThroughAReader) {
  std::vector<std::string> requested;
  const TextFileReader reader = [&requested](const std::string& path) -> StatusOr<std::string> {
    requested.push_back(path);
    if (path == "configs/rho.json") return std::string(kTableJson);
    return NotFound("no such file: " + path);
  };
  StatusOr<Penalty> table = ParsePenalty("table:configs/rho.json", reader);
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  ExpectIsExampleTable(*table);
  ASSERT_EQ(requested.size(), 1u);
  EXPECT_EQ(requested[0], "configs/rho.json");

  StatusOr<Penalty> missing = ParsePenalty("table:missing/rho.json", reader);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);  // the reader's code is kept
  EXPECT_NE(missing.status().message().find("cannot read 'missing/rho.json'"), std::string::npos)
      << missing.status().message();
}

TEST(PenaltyTableTest, BadJsonFromAReaderNamesThePath) {
  const TextFileReader reader = [](const std::string&) -> StatusOr<std::string> {
    return std::string(R"({"offsets": [0, 0], "values": [1, 2]})");
  };
  StatusOr<Penalty> table = ParsePenalty("table:dup.json", reader);
  ASSERT_FALSE(table.ok());
  EXPECT_NE(table.status().message().find("penalty table 'dup.json'"), std::string::npos)
      << table.status().message();
  EXPECT_NE(table.status().message().find("offsets[1] = 0 is listed twice"), std::string::npos)
      << table.status().message();
}

TEST(PenaltyTableTest, RefusesBadJsonNamingTheField) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "not valid JSON at line 1, column"},
      {"{\"offsets\": [0], \"values\": [1]", "not valid JSON at line 1, column"},
      {"[1, 2]", "not a JSON object"},
      {R"({"values": [1]})", "'offsets' must be an array"},
      {R"({"offsets": 0, "values": [1]})", "'offsets' must be an array"},
      {R"({"offsets": [0]})", "'values' must be an array"},
      {R"({"offsets": [0], "values": [1], "defualt": 2})", "unknown key \"defualt\""},
      {R"({"offsets": [0, 1], "values": [1]})", "has 2 offsets but 1 values"},
      {R"({"offsets": [], "values": []})", "needs at least one offset"},
      {R"({"offsets": [0.5], "values": [1]})", "offsets[0] must be an integer"},
      {R"({"offsets": ["1"], "values": [1]})", "offsets[0] must be an integer"},
      {R"({"offsets": [0, 8193], "values": [1, 2]})", "offsets[1] = 8193 is outside [-8192, 8192]"},
      {R"({"offsets": [-99999999999999], "values": [1]})", "is outside [-8192, 8192]"},
      {R"({"offsets": [18446744073709551615], "values": [1]})", "is outside [-8192, 8192]"},
      {R"({"offsets": [0], "values": ["x"]})", "values[0] must be a number"},
      {R"({"offsets": [0], "values": [1e300]})", "values[0] must be a finite number"},
      {R"({"offsets": [0], "values": [1], "default": null})", "'default' must be a number"},
      {R"({"offsets": [0], "values": [1], "default": -1e13})", "default must be a finite number"},
  };
  for (const auto& [json, fragment] : cases) {
    StatusOr<Penalty> table = ParsePenaltyTable(json, "src.json");
    ASSERT_FALSE(table.ok()) << "accepted " << json;
    EXPECT_EQ(table.status().code(), StatusCode::kInvalidArgument);
    const std::string& message = table.status().message();
    EXPECT_NE(message.find("penalty table 'src.json'"), std::string::npos) << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << json << " -> " << message;
  }
}

TEST(PenaltyTableTest, FactoryRefusesBadEntries) {
  EXPECT_FALSE(Penalty::Table({}, {}, 1.0).ok());
  EXPECT_FALSE(Penalty::Table({0, 1}, {1.0}, 1.0).ok());
  EXPECT_FALSE(Penalty::Table({0, 0}, {1.0, 2.0}, 1.0).ok());
  EXPECT_FALSE(Penalty::Table({0}, {kNaN}, 1.0).ok());
  EXPECT_FALSE(Penalty::Table({0}, {1.0}, kInf).ok());
  EXPECT_FALSE(Penalty::Table({-9000}, {1.0}, 1.0).ok());
  const StatusOr<Penalty> nan_default = Penalty::Table({0}, {1.0}, kNaN);
  ASSERT_FALSE(nan_default.ok());
  EXPECT_NE(nan_default.status().message().find("default"), std::string::npos);
  EXPECT_TRUE(Penalty::Table({-8192, 8192}, {1.0, 2.0}, 0.0).ok());
}

}  // namespace
}  // namespace sltune::core
