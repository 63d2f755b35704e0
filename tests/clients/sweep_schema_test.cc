// docs/sweep-plans.md shows the plan file's keys as plan_schema.h states them
// (the parser's defaults and limits): each table row is that key's
// {name, type, default, allowed}, no key is missing, and the page's example
// is a plan the parser reads.
#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <sstream>

#include "sltune/sweep/plan.h"
#include "sltune/sweep/plan_schema.h"

namespace sltune::sweep {
namespace {

std::string Page() {
  std::ifstream in(std::string(SLTUNE_SOURCE_DIR) + "/docs/sweep-plans.md");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The table rows between `heading` and the next heading.
std::vector<std::string> TableRows(const std::string& page, const std::string& heading) {
  const auto start = page.find(heading);
  EXPECT_NE(start, std::string::npos) << heading;
  const auto end = page.find("\n## ", start + heading.size());
  std::istringstream in(page.substr(start, end - start));
  std::vector<std::string> rows;
  for (std::string line; std::getline(in, line);)
    if (line.rfind("| `", 0) == 0) rows.push_back(line);
  return rows;
}

void ExpectTableShows(const std::vector<KeySchema>& keys, const std::vector<std::string>& rows) {
  ASSERT_EQ(rows.size(), keys.size());
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const KeySchema& k = keys[i];
    EXPECT_EQ(rows[i],
              "| `" + k.name + "` | " + k.type + " | " + k.fallback + " | " + k.allowed + " |");
  }
}

TEST(SweepSchemaTest, ThePageShowsEveryPlanKeyAsTheParserHasIt) {
  ExpectTableShows(PlanKeys(), TableRows(Page(), "## The plan"));
  ExpectTableShows(PointKeys(), TableRows(Page(), "## A point"));
  ExpectTableShows(ReferenceKeys(), TableRows(Page(), "## A reference code"));
}

// A reference's keys, defaults and limits as ReferenceKeys() states them; a
// bad entry is refused naming the file and the key.
TEST(SweepSchemaTest, AReferenceIsReadAsTheSchemaSays) {
  nlohmann::json plan = {{"format", kPlanFormat},
                         {"version", kPlanVersion},
                         {"points", {{{"id", "a"}, {"factor", "f"}, {"value", 1}}}},
                         {"references", {{{"id", "gray-ps"}, {"code", "gray-ps"}}}}};
  const Plan parsed = ParsePlan(plan, "p.json").value();
  ASSERT_EQ(parsed.references.size(), 1u);
  EXPECT_EQ(parsed.references[0].code, "gray-ps");
  EXPECT_EQ(parsed.references[0].num_patterns, 0);  // the code's own K
  EXPECT_EQ(parsed.references[0].decoder, "");      // the daemon's default
  EXPECT_EQ(parsed.FindReference("gray-ps"), 0);
  EXPECT_EQ(parsed.FindPoint("gray-ps"), -1);
  // The canonical form keeps them, and reads back to the same hash.
  const Plan again = ParsePlan(PlanToJson(parsed), "again").value();
  EXPECT_EQ(again.hash, parsed.hash);
  EXPECT_EQ(again.references.at(0).id, "gray-ps");
  // A plan without references has the hash it had before they existed: no key in its canonical form.
  nlohmann::json without = plan;
  without.erase("references");
  EXPECT_FALSE(PlanToJson(ParsePlan(without, "p").value()).contains("references"));
  EXPECT_NE(ParsePlan(without, "p").value().hash, parsed.hash);

  auto error = [&](const std::function<void(nlohmann::json&)>& change) {
    nlohmann::json bad = plan;
    change(bad);
    const core::Status status = ParsePlan(bad, "p.json").status();
    EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument);
    return status.message();
  };
  std::string message = error([](auto& p) { p["references"][0]["colour"] = "red"; });
  EXPECT_NE(message.find("p.json: references[0]: unknown field \"colour\""), std::string::npos)
      << message;
  message = error([](auto& p) { p["references"][0]["num_patterns"] = core::kMaxPatterns + 1; });
  EXPECT_NE(message.find("p.json: references[0].num_patterns must be in " +
                         kReferencePatternsRange.Text()),
            std::string::npos)
      << message;
  message = error([](auto& p) { p["references"][0]["num_patterns"] = "15"; });
  EXPECT_NE(message.find("p.json: references[0].num_patterns: wrong type"), std::string::npos)
      << message;
  message = error([](auto& p) { p["references"][0].erase("code"); });
  EXPECT_NE(message.find("p.json: references[0].code: required"), std::string::npos) << message;
  message = error([](auto& p) { p["references"][0]["id"] = "a"; });  // a point's id
  EXPECT_NE(message.find("p.json: references[0].id: \"a\" is used twice"), std::string::npos)
      << message;
  message = error([](auto& p) { p["references"][0]["id"] = "../x"; });
  EXPECT_NE(message.find("p.json: references[0].id: 1 to 64 of"), std::string::npos) << message;
  message = error([](auto& p) { p["references"] = {{"code", "gray"}}; });
  EXPECT_NE(message.find("p.json: references must be an array"), std::string::npos) << message;
}

TEST(SweepSchemaTest, TheSchemaIsWhatTheParserDoes) {
  // Defaults: a plan of one point and nothing else states them.
  const nlohmann::json minimal = {{"format", kPlanFormat},
                                  {"version", kPlanVersion},
                                  {"points", {{{"id", "a"}, {"factor", "f"}, {"value", 1}}}}};
  const Plan plan = ParsePlan(minimal, "p").value();
  EXPECT_EQ(plan.name, kDefaultPlanName);
  EXPECT_EQ(plan.train_rig, kDefaultTrainRig);
  EXPECT_EQ(plan.test_rig, kDefaultTestRig);
  EXPECT_EQ(plan.capture_rate_hz, kDefaultCaptureRateHz);
  EXPECT_EQ(plan.checkpoint_interval, kDefaultCheckpointInterval);
  EXPECT_EQ(plan.groups.at(0).iterations, kDaemonDefaultIterations);
  EXPECT_TRUE(plan.points.at(0).use_base);
  // Every key of the tables is accepted; one more is not.
  for (const KeySchema& key : PlanKeys()) {
    nlohmann::json with = minimal;
    if (!with.contains(key.name)) with[key.name] = nullptr;
    const core::Status status = ParsePlan(with, "p").status();
    EXPECT_EQ(status.message().find("unknown field"), std::string::npos)
        << key.name << ": " << status.message();
  }
  nlohmann::json extra = minimal;
  extra["points"][0]["colour"] = "red";
  EXPECT_NE(ParsePlan(extra, "p").status().message().find("points[0]: unknown field \"colour\""),
            std::string::npos);
  // The limits of the tables.
  nlohmann::json slow = minimal;
  slow["checkpoint_interval"] = 0;
  EXPECT_NE(ParsePlan(slow, "p").status().message().find("checkpoint_interval must be in " +
                                                         core::kIntervalRange.Text()),
            std::string::npos);
  nlohmann::json long_id = minimal;
  long_id["points"][0]["id"] = std::string(kMaxIdLength + 1, 'a');
  EXPECT_NE(ParsePlan(long_id, "p").status().message().find("points[0].id: 1 to 64 of"),
            std::string::npos);
  EXPECT_FALSE(ParsePlan(minimal, "p", 100.5).ok());
  EXPECT_TRUE(ParsePlan(minimal, "p", 100).ok());
}

TEST(SweepSchemaTest, ThePagesExampleIsAPlan) {
  const std::string page = Page();
  const auto start = page.find("```json\n");
  ASSERT_NE(start, std::string::npos);
  const auto end = page.find("```", start + 8);
  const core::StatusOr<Plan> plan =
      ParsePlan(nlohmann::json::parse(page.substr(start + 8, end - start - 8)), "example");
  ASSERT_TRUE(plan.ok()) << plan.status().message();
  EXPECT_EQ(plan->groups.size(), 4u);  // as the page says: three sessions and fast's
  ASSERT_EQ(plan->references.size(), 1u);  // and one reference code, no session
  EXPECT_EQ(plan->references[0].code, "gray-ps");
  EXPECT_EQ(plan->points[static_cast<std::size_t>(plan->FindPoint("iterations=200"))].group,
            plan->points[static_cast<std::size_t>(plan->FindPoint("iterations=1000"))].group);
}

}  // namespace
}  // namespace sltune::sweep
