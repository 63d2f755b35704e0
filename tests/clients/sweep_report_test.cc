// The sweep report's sentences come from the plan: rendered for two plans of
// different shapes (the built-in plan, whose `paper` family varies one factor
// around a base of 400 iterations, and deploy/sweep-plans/real.json, whose
// base is empty and unused) from small synthetic results, each sentence about
// the plan is checked against that plan.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include "sltune/sweep/plan.h"
#include "sltune/sweep/report.h"

namespace sltune::sweep {
namespace {

using json = nlohmann::json;

json ReadPlanFile(const std::string& relative) {
  std::ifstream in(std::string(SLTUNE_SOURCE_DIR) + "/" + relative);
  std::stringstream text;
  text << in.rdbuf();
  return json::parse(text.str());
}

// What the daemon would resolve a spec to, in miniature: the tuned presets
// run Adam at 0.01, everything else the defaults (RMSprop 1e-3 halved every 350).
json Resolved(const json& spec) {
  const std::string preset = spec.value("preset", "");
  const bool tuned = preset == "fast" || preset == "balanced" || preset == "accurate";
  json resolved = {{"optimizer", tuned ? "OPTIMIZER_KIND_ADAM" : "OPTIMIZER_KIND_RMSPROP"},
                   {"learning_rate", tuned ? 0.01 : 0.001},
                   {"lr_decay_every", tuned ? 0 : 350},
                   {"lr_decay_factor", 0.5},
                   {"iterations", spec.value("iterations", tuned ? 300 : 1000)},
                   {"num_patterns", spec.value("num_patterns", 4)},
                   {"decoder", spec.value("decoder", "zncc-nn5")},
                   {"jacobian_interval", spec.value("jacobian_interval", tuned ? 30 : 15)},
                   {"seed", "1"}};
  if (spec.contains("optimizer")) resolved["optimizer"] = spec["optimizer"];
  return resolved;
}

// A merged results file for every point of `plan_json`, with made-up metrics.
json SyntheticMerged(const json& plan_json) {
  const Plan plan = ParsePlan(plan_json, "plan").value();
  json points = json::array();
  for (std::size_t i = 0; i < plan.points.size(); ++i) {
    const Point& p = plan.points[i];
    const Group& group = plan.groups[static_cast<std::size_t>(p.group)];
    const int iterations = p.checkpoint > 0 ? p.checkpoint : std::max(group.iterations, 300);
    const double exact = 0.5 + 0.4 * static_cast<double>(i % 7) / 7;
    points.push_back(
        {{"id", p.id},
         {"factor", p.factor},
         {"family", p.family},
         {"value", p.value},
         {"group", p.group},
         {"plan_hash", plan.hash},
         {"iterations", iterations},
         {"metrics", {{"exact", exact}, {"within1", exact + 0.05}, {"mean_abs_error", 1.5}}},
         {"cost",
          {{"captures", 10 * iterations + static_cast<int>(i)},
           {"rig_time_s", iterations / 1.5},
           {"compute_s", iterations * 0.01},
           {"decode_s_per_frame", 0.02},
           {"decode_repeats", 1}}},
         {"truth", "simulator"},
         {"resolved_spec", Resolved(p.effective_spec)},
         {"finished_unix_ms", 1797608070446LL}});
  }
  json slices = json::array({json{{"slice", "0/2"},
                                  {"parallel", 2},
                                  {"host_cpus", 2},
                                  {"started_unix_ms", 1797600000000LL},
                                  {"finished_unix_ms", 1797609000000LL}},
                             json{{"slice", "1/2"},
                                  {"parallel", 2},
                                  {"host_cpus", 2},
                                  {"started_unix_ms", 1797600000000LL},
                                  {"finished_unix_ms", 1797609000000LL}}});
  return {{"format", kResultsFormat}, {"version", 1},     {"plan", PlanToJson(plan)},
          {"plan_hash", plan.hash},   {"slices", slices}, {"points", points},
          {"missing", json::array()}};
}

std::string Rendered(const json& plan_json) {
  const core::StatusOr<Report> report =
      RenderReport(SyntheticMerged(plan_json), DefaultReportPlaces());
  EXPECT_TRUE(report.ok()) << report.status().message();
  return report.ok() ? report->markdown : "";
}

// The line of `text` that starts with `prefix` ("" when none does).
std::string LineStartingWith(const std::string& text, const std::string& prefix) {
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (line.rfind(prefix, 0) == 0) return line;
  return "";
}

// Sentences that described one plan (or the project) whatever the plan was.
void ExpectNoFixedProse(const std::string& page) {
  for (const char* fixed :
       {"vary one factor around the base above", "RMSprop lr 1e-3 halved every 350", "cmake",
        "test_slurm.py", "Slurm 22.05", "deploy/sweep.sh", "the paper's HDMI", "U[0.45, 0.55]"})
    EXPECT_EQ(page.find(fixed), std::string::npos) << fixed;
}

TEST(SweepReportTest, TheBuiltInPlansSentencesDescribeItsBaseAndFamilies) {
  const std::string page = Rendered(DefaultPlanJson(true));
  ExpectNoFixedProse(page);
  const std::string base = LineStartingWith(page, "- **Base**");
  EXPECT_NE(base.find("`{\"iterations\":400}`"), std::string::npos) << base;
  EXPECT_NE(base.find("The base session (`K=4`"), std::string::npos) << base;
  EXPECT_NE(base.find("RMSprop, learning rate 0.001 halved every 350 iterations; 400 iterations"),
            std::string::npos)
      << base;
  const std::string paper = LineStartingWith(page, "- **Family `paper`**");
  EXPECT_NE(paper.find("every point is the base with one change of its own"), std::string::npos)
      << paper;
  EXPECT_NE(paper.find("RMSprop"), std::string::npos) << paper;
  const std::string tuned = LineStartingWith(page, "- **Family `tuned`**");
  EXPECT_NE(tuned.find("every point has a spec of its own (`use_base: false`)"), std::string::npos)
      << tuned;
  EXPECT_NE(tuned.find("Adam, learning rate 0.01 constant"), std::string::npos) << tuned;
  EXPECT_NE(page.find("on `sim:board`"), std::string::npos);
  // The iteration curve's checkpoint at the base's 400 iterations has the base's spec otherwise:
  // the check applies.
  EXPECT_NE(page.find("- Check: the longer session's checkpoint `iterations=400`"),
            std::string::npos);
  EXPECT_NE(page.find("### decode column window: the base session's patterns and decoder\n"),
            std::string::npos);
  EXPECT_NE(page.find("This run had 2 slices"), std::string::npos);
  EXPECT_NE(page.find("### iterations: around the base, checkpoints of one session\n"),
            std::string::npos);
  EXPECT_NE(page.find("### K, the number of patterns: around the base\n"), std::string::npos);
}

TEST(SweepReportTest, ThePlanOfRealJsonIsDescribedAsItIs) {
  const std::string page = Rendered(ReadPlanFile("deploy/sweep-plans/real.json"));
  ExpectNoFixedProse(page);
  const std::string base = LineStartingWith(page, "- **Base**");
  EXPECT_NE(base.find("`{}`: no point of this plan uses it"), std::string::npos) << base;
  EXPECT_EQ(page.find("The base session"), std::string::npos);
  EXPECT_EQ(page.find("every point is the base"), std::string::npos);
  EXPECT_EQ(page.find("- Check:"), std::string::npos);  // no base session to check against
  const std::string paper = LineStartingWith(page, "- **Family `paper`**");
  EXPECT_NE(paper.find("every point has a spec of its own"), std::string::npos) << paper;
  EXPECT_NE(paper.find("RMSprop, learning rate 0.001 halved every 350 iterations; 1000 iterations"),
            std::string::npos)
      << paper;
  const std::string tuned = LineStartingWith(page, "- **Family `tuned`**");
  EXPECT_NE(tuned.find("Adam, learning rate 0.01 constant"), std::string::npos) << tuned;
  EXPECT_EQ(tuned.find("RMSprop"), std::string::npos) << tuned;
  EXPECT_NE(page.find("on `sim:board_real`"), std::string::npos);
  EXPECT_NE(page.find("on a rig the optimiser never saw"),
            std::string::npos);  // tuned and scored apart
  EXPECT_NE(page.find("scored on `sim:objects_real`"), std::string::npos);
  EXPECT_NE(page.find("### iterations: specs of their own, checkpoints of one session\n"),
            std::string::npos);
}

TEST(SweepReportTest, APlanScoredOnItsTrainingRigSaysSo) {
  nlohmann::json plan = DefaultPlanJson(false);
  plan["test_rig"] = plan["train_rig"];
  const std::string page = Rendered(plan);
  EXPECT_NE(page.find("on the rig they were tuned on"), std::string::npos);
  EXPECT_EQ(page.find("never saw"), std::string::npos);
  EXPECT_EQ(LineStartingWith(page, "- **Family `tuned`**"), "");  // no presets, no tuned family
}

TEST(SweepReportTest, ThePagesFiguresAreItsLinks) {
  const core::StatusOr<Report> report =
      RenderReport(SyntheticMerged(DefaultPlanJson(true)), DefaultReportPlaces());
  ASSERT_TRUE(report.ok()) << report.status().message();
  for (const auto& [name, bytes] : report->figures) {
    if (name == "results.json") continue;
    EXPECT_EQ(bytes.substr(1, 3), "PNG") << name;
    EXPECT_NE(report->markdown.find("./" + name), std::string::npos)
        << name;  // the page beside its pictures
  }
  EXPECT_EQ(report->figures.size(),
            6u);  // results.json and five plots (two families: the fronts too)
}

// The built-in plan's reference codes (gray, gray-ps): a row each in their
// table with their K as captures, a finding against the base, and, merged
// before one was written, the missing one named; a merge made before
// references existed renders without the section.
TEST(SweepReportTest, ReferenceCodesHaveTheirRowsAndFinding) {
  json merged = SyntheticMerged(DefaultPlanJson(false));
  const Plan plan = ParsePlan(merged.at("plan"), "merged").value();
  ASSERT_EQ(plan.references.size(), 2u);
  merged["references"] = json::array(
      {{{"id", "gray-ps"},
        {"code", "gray-ps"},
        {"plan_hash", plan.hash},
        {"num_patterns", 15},
        {"decoder", "own"},
        {"metrics", {{"exact", 0.975}, {"within1", 0.99}, {"mean_abs_error", 0.125}}},
        {"cost", {{"captures_per_scan", 15}, {"scan_rig_time_s", 1.0}, {"decode_s_per_frame", 0.5}}},
        {"patterns_contrast", {{"min", 0.0}, {"max", 1.0}, {"std", 0.25}}}}});
  merged["missing_references"] = json::array({"gray"});
  const core::StatusOr<Report> report = RenderReport(merged, DefaultReportPlaces());
  ASSERT_TRUE(report.ok()) << report.status().message();
  const std::string& page = report->markdown;
  EXPECT_NE(page.find("## Reference codes\n"), std::string::npos) << page;
  std::string row = LineStartingWith(page, "| `gray-ps` |");
  row.erase(std::unique(row.begin(), row.end(), [](char a, char b) { return a == ' ' && b == ' '; }),
            row.end());  // the table's padding
  EXPECT_EQ(row, "| `gray-ps` | gray-ps | 15 | own | 97.5% | 99.0% | 0.12 | 1.0 s | 0.500 s | "
                 "[0.00, 1.00], 0.25 |")
      << page;
  EXPECT_NE(page.find("1 reference code(s) have no result: `gray`."), std::string::npos) << page;
  const std::string finding = LineStartingWith(page, "- **Reference codes**");
  EXPECT_NE(finding.find("best `gray-ps` (gray-ps, K = 15) with 97.5% no error"),
            std::string::npos)
      << finding;
  EXPECT_NE(page.find("2 reference codes)"), std::string::npos);
  // Not among the points: no factor table or front lists it.
  EXPECT_EQ(page.find("`gray-ps` (base)"), std::string::npos);
  for (const auto& [name, bytes] : report->figures) {
    if (name == "results.json") continue;
    EXPECT_EQ(bytes.substr(1, 3), "PNG") << name;
  }

  json before = SyntheticMerged(DefaultPlanJson(false));
  before.erase("references");
  const core::StatusOr<Report> old = RenderReport(before, DefaultReportPlaces());
  ASSERT_TRUE(old.ok()) << old.status().message();
  EXPECT_EQ(old->markdown.find("## Reference codes"), std::string::npos);
  before["references"] = "gray";
  EXPECT_FALSE(RenderReport(before, DefaultReportPlaces()).ok());
}

TEST(SweepReportTest, TheDefaultFolderIsItsOwn) {
  const ReportPlaces places = DefaultReportPlaces();
  EXPECT_EQ(places.doc, std::filesystem::path("sweep-report/report.md"));
  EXPECT_EQ(places.figures, std::filesystem::path("sweep-report"));
}

TEST(SweepReportTest, NotAMergedFileIsRefused) {
  const core::StatusOr<Report> report =
      RenderReport(json{{"format", "other"}}, DefaultReportPlaces());
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(report.status().message().find("run sltune sweep merge first"), std::string::npos);
}

}  // namespace
}  // namespace sltune::sweep
