// The sweep library's plans, slices and run facts (sltune/sweep/plan.h,
// run_facts.h): pure functions of JSON whose errors are Status.
#include <gtest/gtest.h>

#include <set>

#include "sltune/sweep/plan.h"
#include "sltune/sweep/run_facts.h"

namespace sltune::sweep {
namespace {

using json = nlohmann::json;

// The plan, failing the test when it does not parse.
Plan Parsed(const json& in, const std::string& source, double scale = 1) {
  core::StatusOr<Plan> plan = ParsePlan(in, source, scale);
  EXPECT_TRUE(plan.ok()) << plan.status().message();
  return plan.ok() ? *plan : Plan{};
}

TEST(SweepSliceTest, ParsesIOverN) {
  const Slice a = ParseSlice("0/1").value();
  EXPECT_EQ(a.index, 0);
  EXPECT_EQ(a.count, 1);
  const Slice b = ParseSlice("3/4").value();
  EXPECT_EQ(b.index, 3);
  EXPECT_EQ(b.count, 4);
  EXPECT_EQ(b.ToString(), "3/4");
  EXPECT_TRUE(b.Holds(7));
  EXPECT_FALSE(b.Holds(8));
}

TEST(SweepSliceTest, BadSlicesNameTheFlagAndTheRange) {
  core::Status status = ParseSlice("0/0").status();
  EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("--slice"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("n must be in [1, 100000], got 0"), std::string::npos)
      << status.message();

  status = ParseSlice("3/2").status();
  EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("i must be in [0, 1], got 3"), std::string::npos)
      << status.message();

  for (const char* junk :
       {"junk", "", "1", "1/", "/2", "-1/2", "1/2x", " 1/2", "1/-2", "1.0/2", "1//2"}) {
    status = ParseSlice(junk).status();
    EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument) << junk;
    EXPECT_NE(status.message().find("--slice: expected i/n"), std::string::npos)
        << junk << ": " << status.message();
  }
  status = ParseSlice("5/3", "slice.json: slice").status();
  EXPECT_NE(status.message().find("slice.json: slice: 5/3: i must be in [0, 2], got 5"),
            std::string::npos)
      << status.message();
}

TEST(SweepPlanTest, DefaultPlanSharesTheBaseAndSlicesPartitionIt) {
  const Plan plan = Parsed(DefaultPlanJson(false), "default");
  // The values at the daemon's defaults are the base session, trained once.
  const int base = plan.points[static_cast<std::size_t>(plan.FindPoint("window=full"))].group;
  for (const char* id :
       {"K=4", "decoder=zncc-nn5", "B=7", "jacobian_interval=15", "jacobian_samples=1",
        "ground_truth_interval=50", "minibatch=0.15", "window=96-1007"})
    EXPECT_EQ(plan.points[static_cast<std::size_t>(plan.FindPoint(id))].group, base) << id;
  // The iteration curve's checkpoints come from one session.
  const int curve = plan.points[static_cast<std::size_t>(plan.FindPoint("iterations=100"))].group;
  EXPECT_NE(curve, base);
  EXPECT_EQ(plan.points[static_cast<std::size_t>(plan.FindPoint("iterations=700"))].group, curve);
  EXPECT_EQ(plan.groups[static_cast<std::size_t>(curve)].checkpoints,
            (std::vector<int>{100, 200, 300, 400, 700}));
  EXPECT_EQ(plan.points[static_cast<std::size_t>(plan.FindPoint("iterations=1000"))].checkpoint,
            -1);  // the end
  EXPECT_LT(plan.groups.size(), plan.points.size());
  // The classic codes at their own K (issue 30): one evaluation each, no session.
  ASSERT_EQ(plan.references.size(), 2u);
  EXPECT_EQ(plan.references[0].code, "gray");
  EXPECT_EQ(plan.references[1].code, "gray-ps");
  for (const auto& r : plan.references) {
    EXPECT_EQ(r.num_patterns, 0) << r.id;
    EXPECT_EQ(r.decoder, "") << r.id;  // gray-ps: the daemon's default is its own decoder
  }

  for (int n = 1; n <= 5; ++n) {
    std::multiset<std::string> seen;
    for (int i = 0; i < n; ++i)
      for (int p : plan.PointsOf(Slice{i, n}))
        seen.insert(plan.points[static_cast<std::size_t>(p)].id);
    EXPECT_EQ(seen.size(), plan.points.size()) << n << " slices";
    for (const Point& p : plan.points)
      EXPECT_EQ(seen.count(p.id), 1u) << p.id << ", " << n << " slices";
  }
  // Same JSON, same plan; the canonical form reads back to the same hash.
  EXPECT_EQ(Parsed(DefaultPlanJson(false), "again").hash, plan.hash);
  EXPECT_EQ(Parsed(PlanToJson(plan), "canonical").hash, plan.hash);
  EXPECT_NE(Parsed(DefaultPlanJson(false), "scaled", 0.5).hash, plan.hash);
}

// Any scale in the documented range parses the built-in plans: a checkpoint
// that is no multiple of the scaled interval moves to the nearest one (or the
// session's end), and every kept checkpoint is one (issue 33: 0.05 and 0.25
// failed on points[13]).
TEST(SweepPlanTest, EveryScaleInTheRangeParsesTheBuiltInPlans) {
  for (const bool presets : {false, true})
    for (const double scale : {0.01, 0.05, 0.1, 0.25, 0.33, 0.5, 0.77, 1.0, 2.5, 7.0}) {
      const core::StatusOr<Plan> plan = ParsePlan(DefaultPlanJson(presets), "built-in", scale);
      ASSERT_TRUE(plan.ok()) << scale << ": " << plan.status().message();
      for (const Group& group : plan->groups)
        for (int checkpoint : group.checkpoints) {
          EXPECT_EQ(checkpoint % plan->checkpoint_interval, 0) << scale;
          EXPECT_GT(checkpoint, 0) << scale;
          EXPECT_LT(checkpoint, group.iterations) << scale;
        }
    }
  // Unscaled, a checkpoint off the interval is still refused.
  json bad = DefaultPlanJson(false);
  for (json& point : bad["points"])
    if (point.contains("checkpoint")) {
      point["checkpoint"] = point["checkpoint"].get<int>() + 1;
      break;
    }
  const core::StatusOr<Plan> refused = ParsePlan(bad, "plan.json");
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("must be a multiple of checkpoint_interval"), std::string::npos)
      << refused.status().message();
}

TEST(SweepPlanTest, TheTunedFamilySharesItsSessions) {
  const Plan plan = Parsed(DefaultPlanJson(true), "default");
  auto group = [&](const char* id) {
    const int p = plan.FindPoint(id);
    EXPECT_GE(p, 0) << id;
    return p < 0 ? -1 : plan.points[static_cast<std::size_t>(p)].group;
  };
  auto family = [&](const char* id) {
    return plan.points[static_cast<std::size_t>(plan.FindPoint(id))].family;
  };
  // The paper preset is the defaults: the paper iteration curve's session, as is the ladder's first
  // step.
  EXPECT_EQ(group("preset=paper"), group("iterations=1000"));
  EXPECT_EQ(group("ladder=0.paper"), group("iterations=1000"));
  // accurate's session is the tuned curve; the ladder's balanced step is the balanced preset's.
  EXPECT_EQ(group("preset=accurate"), group("tuned_iterations=300"));
  EXPECT_EQ(group("ladder=5.balanced"), group("preset=balanced"));
  EXPECT_NE(group("preset=balanced"), group("tuned_iterations=300"));  // run apart: a check
  EXPECT_EQ(family("preset=paper"), "paper");
  EXPECT_EQ(family("K=4"), "paper");
  EXPECT_EQ(family("preset=balanced"), "tuned");
  EXPECT_EQ(family("ladder=9.converged"), "tuned");
  // The family is part of the canonical plan.
  EXPECT_EQ(Parsed(PlanToJson(plan), "canonical").hash, plan.hash);
  json changed = DefaultPlanJson(true);
  changed["points"][0]["family"] = "other";
  EXPECT_NE(Parsed(changed, "changed").hash, plan.hash);
}

TEST(SweepRunFactsTest, SessionsAtOnceAddUpOverlappingSlicesOnly) {
  auto slice = [](long long start, long long end, int parallel) {
    return json{{"started_unix_ms", start}, {"finished_unix_ms", end}, {"parallel", parallel}};
  };
  EXPECT_EQ(MostSessionsAtOnce(json::array({slice(0, 10, 2), slice(20, 30, 2)})),
            2);  // one after another
  EXPECT_EQ(MostSessionsAtOnce(json::array({slice(0, 10, 1), slice(5, 30, 1)})),
            2);  // side by side
  EXPECT_EQ(MostSessionsAtOnce(json::array({slice(0, 10, 1), slice(5, 30, 1), slice(11, 12, 3)})),
            4);
  EXPECT_EQ(MostSessionsAtOnce(json::array()), 0);
}

TEST(SweepRunFactsTest, SchedulersTextNamesEachSlicesJob) {
  json slices = json::array();
  slices.push_back({{"slice", "0/2"},
                    {"scheduler",
                     {{"name", "slurm"},
                      {"job_id", "8"},
                      {"array_job_id", "7"},
                      {"array_task_id", "0"},
                      {"node", "n1"},
                      {"restarts", "1"},
                      {"cluster", "c"},
                      {"version", "22.05.8"}}}});
  slices.push_back({{"slice", "1/2"},
                    {"scheduler",
                     {{"name", "slurm"},
                      {"job_id", "9"},
                      {"array_job_id", "7"},
                      {"array_task_id", "1"},
                      {"node", "n2"},
                      {"cluster", "c"},
                      {"version", "22.05.8"}}}});
  EXPECT_EQ(SchedulersText(slices),
            "Slurm 22.05.8 (cluster c) through `deploy/slurm/sweep.sbatch`: slice 0/2 as job 7_0 "
            "on node n1 "
            "(started 2 times: requeued or resubmitted) and slice 1/2 as job 7_1 on node n2");
  EXPECT_EQ(SchedulersText(json::array({json{{"slice", "0/1"}, {"scheduler", nullptr}}})), "");
  EXPECT_EQ(
      SchedulersText(json::array({json{
          {"slice", "0/1"}, {"scheduler", {{"name", "kubernetes"}, {"completion_index", "0"}}}}})),
      "Kubernetes: slice 0/1 as completion index 0");
}

}  // namespace
}  // namespace sltune::sweep
