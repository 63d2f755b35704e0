// sltune sweep: slices, plans and merging as functions; then end to end with
// sltuned and sltune as processes: a tiny plan on a quarter-size board run as
// two slices and merged gives exactly the metrics of the unsliced run (fixed
// seeds, deterministic simulator), and merge refuses overlapping, missing
// and foreign slices. The end-to-end part is skipped when build/bin lacks
// sltuned or sltune.
#include "sweep.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <set>
#include <thread>

#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/sweep/plan.h"
#include "sltune/sweep/run_facts.h"
#include "sltune/testing/cli_process.h"
#include "sltune/testing/daemon_process.h"
#include "sltune/testing/end_to_end_test.h"
#include "sltune/testing/files.h"
#include "sltune/testing/small_board.h"

namespace sltune::client::sweep {
namespace {

using json = nlohmann::json;
using sltune::sweep::DefaultPlanJson;
using sltune::sweep::kPlanFormat;
using testing::CliResult;
using testing::Daemon;
using testing::ReadText;
using testing::RunSltune;

// The message and code of what `fn` throws (CommandError), or "" / kOk.
template <typename Fn>
std::pair<ExitCode, std::string> Thrown(Fn fn) {
  try {
    fn();
  } catch (const CommandError& e) {
    return {e.code(), e.what()};
  }
  return {ExitCode::kOk, ""};
}

// The CLI's side of the library: its errors as exit codes, the plan's
// TuningSpec fields checked against the API.
TEST(SweepCliTest, ASliceFlagIsAUsageError) {
  auto [code, message] = Thrown([] { ParseSliceFlag("3/2"); });
  EXPECT_EQ(code, ExitCode::kUsage);
  EXPECT_NE(message.find("--slice: 3/2: i must be in [0, 1], got 3"), std::string::npos) << message;
  EXPECT_EQ(ParseSliceFlag("1/2").ToString(), "1/2");
}

TEST(SweepCliTest, LibraryErrorsMapToTheirExitCodes) {
  EXPECT_EQ(ExitCodeForSweepStatus(core::InvalidArgument("x")), ExitCode::kInvalid);
  EXPECT_EQ(ExitCodeForSweepStatus(core::NotFound("cannot read x")), ExitCode::kLocalIo);
  EXPECT_EQ(ExitCodeForSweepStatus(core::Internal("cannot write x")), ExitCode::kLocalIo);
  EXPECT_EQ(ExitCodeForSweepStatus(core::ResourceExhausted("cannot write x")), ExitCode::kLocalIo);
  auto [code, message] = Thrown([] { LoadPlan("/nonexistent/plan.json", 1); });
  EXPECT_EQ(code, ExitCode::kLocalIo);
  EXPECT_NE(message.find("cannot read /nonexistent/plan.json"), std::string::npos) << message;
}

TEST(SweepPlanTest, BadPlansNameTheField) {
  json plan = DefaultPlanJson(false);
  plan["points"][0]["spec"] = {{"num_pattern", 3}};
  auto [code, message] =
      Thrown([&] { ValueOrThrow(sltune::sweep::ParsePlan(plan, "p.json", 1, ApiSpecCheck())); });
  EXPECT_EQ(code, ExitCode::kInvalid);
  EXPECT_NE(message.find("p.json: points[0].spec"), std::string::npos) << message;
  EXPECT_NE(message.find("num_pattern"), std::string::npos) << message;

  plan = DefaultPlanJson(false);
  const int curve = ValueOrThrow(sltune::sweep::ParsePlan(plan, "p")).FindPoint("iterations=100");
  plan["points"][static_cast<std::size_t>(curve)]["checkpoint"] = 130;
  std::tie(code, message) =
      Thrown([&] { ValueOrThrow(sltune::sweep::ParsePlan(plan, "p.json", 1, ApiSpecCheck())); });
  EXPECT_NE(message.find("checkpoint must be a multiple of checkpoint_interval 50"),
            std::string::npos)
      << message;
  plan["points"][static_cast<std::size_t>(curve)]["checkpoint"] = 2500;
  std::tie(code, message) =
      Thrown([&] { ValueOrThrow(sltune::sweep::ParsePlan(plan, "p.json", 1, ApiSpecCheck())); });
  EXPECT_NE(message.find("checkpoint must be in [1, 1000]"), std::string::npos) << message;

  // The plan's rate is the API's (0, 1e+05]: the plan once allowed 1e6, which every session then
  // refused.
  plan = DefaultPlanJson(false);
  plan["capture_rate_hz"] = 5e5;
  std::tie(code, message) =
      Thrown([&] { ValueOrThrow(sltune::sweep::ParsePlan(plan, "p.json", 1, ApiSpecCheck())); });
  EXPECT_NE(message.find("p.json: capture_rate_hz must be in (0, 1e+05], got 5e+05"),
            std::string::npos)
      << message;

  plan = DefaultPlanJson(false);
  plan["points"][1]["id"] = plan["points"][0]["id"];
  std::tie(code, message) =
      Thrown([&] { ValueOrThrow(sltune::sweep::ParsePlan(plan, "p.json", 1, ApiSpecCheck())); });
  EXPECT_NE(message.find("points[1].id: \"K=3\" is used twice"), std::string::npos) << message;

  std::tie(code, message) =
      Thrown([&] { ValueOrThrow(sltune::sweep::ParsePlan(DefaultPlanJson(false), "p.json", 0)); });
  EXPECT_NE(message.find("iterations_scale must be in (0, 100], got "), std::string::npos) << message;
}

// ---- end to end --------------------------------------------------------------------------

json TinyPlan(const std::string& rig) {
  auto point = [](const std::string& id, const std::string& factor, const json& value,
                  const json& spec) {
    return json{{"id", id}, {"factor", factor}, {"value", value}, {"spec", spec}};
  };
  json points = json::array();
  // Two schedule families: the report draws a front for each.
  points.push_back(point("K=3", "num_patterns", 3, {{"num_patterns", 3}}));
  points.back()["family"] = "other";
  points.push_back(point("K=4", "num_patterns", 4, json::object()));
  points.back()["family"] = "base";
  points.push_back(point("decoder=zncc3", "decoder", "zncc3", {{"decoder", "zncc3"}}));
  points.back()["family"] = "other";
  points.push_back(point("iterations=0", "iterations", 0, {{"iterations", 0}}));
  for (int c : {10, 20, 30}) {
    json p = point("iterations=" + std::to_string(c), "iterations", c, {{"iterations", 30}});
    p["checkpoint"] = c;
    points.push_back(p);
  }
  json window = point("window=64-191", "column_window", "64-191", json::object());
  window["min_column"] = 64;
  window["max_column"] = 191;
  points.push_back(window);
  return {{"format", kPlanFormat},
          {"version", 1},
          {"name", "tiny"},
          {"description", "sweep_test"},
          {"train_rig", rig},
          {"test_rig", rig},
          {"capture_rate_hz", 15},
          {"checkpoint_interval", 10},
          {"base",
           {{"iterations", 20},
            {"learning_rate", 0.005},
            {"eval_interval", 10},
            {"ground_truth_interval", 10},
            {"jacobian_interval", 5},
            {"seed", 3}}},
          {"points", points}};
}

class SweepEndToEndTest : public testing::EndToEndTest {
 protected:
  void SetUp() override {
    EndToEndTest::SetUp();
    if (IsSkipped()) return;
    plan_file_ = (dir_.path() / "tiny.json").string();
    std::ofstream(plan_file_) << TinyPlan(testing::WriteSceneFile(dir_.path() / "board.json")).dump(2);
  }

  CliResult Sweep(const std::string& server, std::vector<std::string> args,
                  double timeout_s = 300) {
    args.insert(args.begin(), {"--server", server, "sweep"});
    return RunSltune(dir_.path(), args, timeout_s);
  }
  std::string Dir(const std::string& name) const { return (dir_.path() / name).string(); }

  // point id -> its result file's JSON
  static std::map<std::string, json> Results(const std::filesystem::path& dir) {
    std::map<std::string, json> out;
    for (const auto& entry : std::filesystem::directory_iterator(dir / "points")) {
      const json r = json::parse(ReadText(entry.path()));
      out[r.at("id").get<std::string>()] = r;
    }
    return out;
  }

  std::string plan_file_;
};

TEST_F(SweepEndToEndTest, TwoSlicesMergeToTheUnslicedRunAndMergeRefusesBadSlices) {
  Daemon daemon(dir_.path(), {"--max-running-virtual", "2"});
  std::string why;
  ASSERT_TRUE(daemon.Start(&why)) << why;
  const std::string server = daemon.socket_address();

  // Unsliced, through a private daemon (nothing answers at --server).
  const std::string nobody = "unix:" + Dir("nobody.sock");
  const CliResult all =
      Sweep(nobody, {"run", "--plan", plan_file_, "--out", Dir("all"), "--parallel", "2"});
  ASSERT_EQ(all.exit_code, 0) << all.out << all.err;
  EXPECT_NE(all.out.find("starting a private one"), std::string::npos) << all.out;
  // Two slices through the running daemon's queue.
  for (const char* slice : {"0/2", "1/2"}) {
    const CliResult run = Sweep(server, {"run", "--plan", plan_file_, "--slice", slice, "--out",
                                         Dir(std::string("s") + slice[0]), "--parallel", "2"});
    ASSERT_EQ(run.exit_code, 0) << slice << ": " << run.out << run.err;
  }

  const Plan plan =
      ValueOrThrow(sltune::sweep::ParsePlan(json::parse(ReadText(plan_file_)), "tiny"));
  ASSERT_EQ(plan.groups.size(), 5u);  // K=3; base (K=4, window); zncc3; iterations 0; iterations 30
  const auto unsliced = Results(Dir("all")), s0 = Results(Dir("s0")), s1 = Results(Dir("s1"));
  ASSERT_EQ(unsliced.size(), plan.points.size());
  EXPECT_EQ(s0.size() + s1.size(), plan.points.size());
  for (const auto& [id, r] : s0) EXPECT_FALSE(s1.count(id)) << id << " in both slices";

  const CliResult merge = Sweep(server, {"merge", Dir("s0"), Dir("s1"), "-o", Dir("merged.json")});
  ASSERT_EQ(merge.exit_code, 0) << merge.out << merge.err;
  const json merged = json::parse(ReadText(Dir("merged.json")));
  ASSERT_EQ(merged.at("points").size(), plan.points.size());
  EXPECT_TRUE(merged.at("missing").empty());
  for (std::size_t i = 0; i < plan.points.size(); ++i) {
    const json& r = merged["points"][i];
    const std::string id = r.at("id").get<std::string>();
    EXPECT_EQ(id, plan.points[i].id) << "plan order";
    ASSERT_TRUE(unsliced.count(id)) << id;
    const json& u = unsliced.at(id);
    // Fixed seeds and a deterministic simulator: the same numbers, sliced or not.
    EXPECT_EQ(r.at("metrics"), u.at("metrics")) << id;
    EXPECT_EQ(r.at("cost").at("captures"), u.at("cost").at("captures")) << id;
    EXPECT_EQ(r.at("iterations"), u.at("iterations")) << id;
    EXPECT_GT(r.at("metrics").at("valid_pixels").get<long long>(), 0) << id;
    EXPECT_GT(r.at("cost").at("decode_s_per_frame").get<double>(), 0) << id;
    // The contrast the patterns reach (issue 18) and why the session ended.
    const json& contrast = r.at("patterns_contrast");
    EXPECT_LE(contrast.at("min").get<double>(), contrast.at("p05").get<double>()) << id;
    EXPECT_LE(contrast.at("p05").get<double>(), contrast.at("p95").get<double>()) << id;
    EXPECT_LE(contrast.at("p95").get<double>(), contrast.at("max").get<double>()) << id;
    EXPECT_GE(contrast.at("min").get<double>(), 0.0) << id;
    EXPECT_LE(contrast.at("max").get<double>(), 1.0) << id;
    EXPECT_GT(contrast.at("std").get<double>(), 0.0) << id;
    if (r.at("iterations") == r.at("session_iterations")) {  // written at the session's end
      EXPECT_NE(r.at("state_reason").get<std::string>().find("iterations done"), std::string::npos)
          << id;
    }
  }
  // What the plan says each point is.
  auto result = [&](const std::string& id) { return unsliced.at(id); };
  EXPECT_EQ(result("K=3").at("num_patterns"), 3);
  EXPECT_EQ(result("K=4").at("num_patterns"), 4);
  EXPECT_EQ(result("decoder=zncc3").at("decoder"), "zncc3");
  EXPECT_EQ(result("iterations=0").at("iterations"), 0);
  EXPECT_EQ(result("iterations=10").at("iterations"), 10);
  EXPECT_EQ(result("iterations=30").at("iterations"), 30);
  // Checkpoints of one session: same session, costs growing with iterations.
  EXPECT_EQ(result("iterations=10").at("session_id"), result("iterations=30").at("session_id"));
  EXPECT_LT(result("iterations=10").at("cost").at("captures").get<long long>(),
            result("iterations=20").at("cost").at("captures").get<long long>());
  EXPECT_LT(result("iterations=20").at("cost").at("captures").get<long long>(),
            result("iterations=30").at("cost").at("captures").get<long long>());
  // The window re-decodes the base session's patterns: same session and training cost.
  EXPECT_EQ(result("window=64-191").at("session_id"), result("K=4").at("session_id"));
  EXPECT_EQ(result("window=64-191").at("cost").at("captures"),
            result("K=4").at("cost").at("captures"));
  EXPECT_NE(result("window=64-191").at("metrics"), result("K=4").at("metrics"));
  // The first 20 iterations of the 30-iteration session are the base session's (same spec and
  // seed).
  EXPECT_EQ(result("iterations=20").at("metrics"), result("K=4").at("metrics"));
  EXPECT_EQ(result("iterations=20").at("cost").at("captures"),
            result("K=4").at("cost").at("captures"));

  // Resumable: a second run of a slice finds everything done.
  const CliResult again =
      Sweep(server, {"run", "--plan", plan_file_, "--slice", "0/2", "--out", Dir("s0")});
  ASSERT_EQ(again.exit_code, 0) << again.out << again.err;
  EXPECT_NE(again.out.find("done before, skipped"), std::string::npos) << again.out;
  // A directory belongs to one slice.
  const CliResult other_slice =
      Sweep(server, {"run", "--plan", plan_file_, "--slice", "1/2", "--out", Dir("s0")});
  EXPECT_EQ(other_slice.exit_code, 4) << other_slice.err;
  EXPECT_NE(other_slice.err.find("holds slice 0/2, not 1/2"), std::string::npos) << other_slice.err;

  // Missing: one slice alone.
  CliResult bad = Sweep(server, {"merge", Dir("s0"), "-o", Dir("m.json")});
  EXPECT_EQ(bad.exit_code, 4);
  EXPECT_NE(bad.err.find("points have no result"), std::string::npos) << bad.err;
  bad = Sweep(server, {"merge", Dir("s0"), "--allow-missing", "-o", Dir("partial.json")});
  EXPECT_EQ(bad.exit_code, 0) << bad.err;
  EXPECT_EQ(json::parse(ReadText(Dir("partial.json"))).at("missing").size(), s1.size());
  // Overlap: the unsliced run and a slice hold the same points.
  bad = Sweep(server, {"merge", Dir("all"), Dir("s0"), "-o", Dir("m.json")});
  EXPECT_EQ(bad.exit_code, 4);
  EXPECT_NE(bad.err.find("overlapping slices"), std::string::npos) << bad.err;
  // The same slice twice.
  std::filesystem::copy(Dir("s0"), Dir("s0copy"), std::filesystem::copy_options::recursive);
  bad = Sweep(server, {"merge", Dir("s0"), Dir("s0copy"), Dir("s1"), "-o", Dir("m.json")});
  EXPECT_EQ(bad.exit_code, 4);
  EXPECT_NE(bad.err.find("slice 0/2 is given twice"), std::string::npos) << bad.err;
  // A foreign plan: a slice of a plan that differs (here only in its name).
  std::filesystem::copy(Dir("s1"), Dir("foreign"), std::filesystem::copy_options::recursive);
  json foreign = json::parse(ReadText(Dir("foreign") + "/plan.json"));
  foreign["name"] = "another";
  std::ofstream(Dir("foreign") + "/plan.json") << foreign.dump(2);
  bad = Sweep(server, {"merge", Dir("s0"), Dir("foreign"), "-o", Dir("m.json")});
  EXPECT_EQ(bad.exit_code, 4);
  EXPECT_NE(bad.err.find("slices of different plans cannot be merged"), std::string::npos)
      << bad.err;
  // A run into a directory of another plan is refused too.
  bad = Sweep(server, {"run", "--out", Dir("s1"), "--slice", "1/2"});
  EXPECT_EQ(bad.exit_code, 4);
  EXPECT_NE(bad.err.find("holds results of another plan"), std::string::npos) << bad.err;
  // Slice errors on the command line name the flag and range (exit 1).
  bad = Sweep(server, {"run", "--plan", plan_file_, "--slice", "3/2", "--out", Dir("x")});
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("--slice: 3/2: i must be in [0, 1], got 3"), std::string::npos) << bad.err;

  // The report: the document names every point, and the plots are PNGs.
  const CliResult report =
      Sweep(server, {"report", Dir("merged.json"), "--doc", Dir("doc/tradeoffs.md"), "--figures",
                     Dir("doc/tradeoffs")});
  ASSERT_EQ(report.exit_code, 0) << report.out << report.err;
  const std::string doc = ReadText(Dir("doc/tradeoffs.md"));
  for (const sltune::sweep::Point& p : plan.points)
    EXPECT_NE(doc.find(p.value.is_string() ? p.value.get<std::string>() : p.value.dump()),
              std::string::npos)
        << p.id;
  EXPECT_NE(doc.find("tradeoffs/accuracy_vs_captures.png"), std::string::npos);
  // Two families: their fronts on one plot, and the best of each within capture budgets.
  EXPECT_NE(doc.find("## The fronts, one per family"), std::string::npos) << doc;
  EXPECT_NE(doc.find("| at most"), std::string::npos) << doc;
  EXPECT_NE(doc.find("patterns: range, std"), std::string::npos) << doc;
  for (const char* png : {"accuracy_vs_captures.png", "accuracy_vs_time.png", "iterations.png",
                          "factors.png", "fronts_vs_captures.png"}) {
    const std::string bytes = ReadText(Dir("doc/tradeoffs/") + png);
    ASSERT_GT(bytes.size(), 8u) << png;
    EXPECT_EQ(bytes.substr(1, 3), "PNG") << png;
  }
}

// Reference codes (issue 30): slice 0 evaluates each once on the test rig (no
// session) and writes DIR/references/ID.json; a rerun does not evaluate them
// again; another slice does not run them; merge and report carry their rows;
// a code the daemon refuses fails the run naming the field.
TEST_F(SweepEndToEndTest, ReferenceCodesAreEvaluatedOnceAndReported) {
  Daemon daemon(dir_.path());
  std::string why;
  ASSERT_TRUE(daemon.Start(&why)) << why;
  const std::string server = daemon.socket_address();
  json plan = TinyPlan("sim:" + (dir_.path() / "board.json").string());
  plan["points"] = json::array({plan["points"][3], plan["points"][1]});  // iterations=0, K=4
  ASSERT_EQ(plan["points"][0]["id"], "iterations=0");
  plan["points"][1]["spec"] = {{"iterations", 2}};  // a second session, for slice 1/2
  plan["references"] = json::array(
      {{{"id", "gray"}, {"code", "gray"}},
       {{"id", "gray-ps"}, {"code", "gray-ps"}, {"num_patterns", 0}, {"decoder", ""}},
       {{"id", "mps16-zncc3"}, {"code", "mps16"}, {"num_patterns", 4}, {"decoder", "zncc3"}}});
  const std::string plan_file = Dir("refs.json");
  std::ofstream(plan_file) << plan.dump(2);

  const CliResult run = Sweep(server, {"run", "--plan", plan_file, "--slice", "0/2", "--out",
                                       Dir("r0")});
  ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("[reference 2/3] gray-ps: gray-ps K = "), std::string::npos) << run.out;
  std::map<std::string, json> references;
  for (const char* id : {"gray", "gray-ps", "mps16-zncc3"}) {
    const std::string path = Dir("r0") + "/references/" + id + ".json";
    ASSERT_TRUE(std::filesystem::exists(path)) << id << ": " << run.out;
    references[id] = json::parse(ReadText(path));
    const json& r = references[id];
    EXPECT_EQ(r.at("id"), id);
    EXPECT_GT(r.at("metrics").at("valid_pixels").get<long long>(), 0) << id;
    EXPECT_GT(r.at("num_patterns").get<int>(), 0) << id;
    EXPECT_EQ(r.at("cost").at("captures_per_scan"), r.at("num_patterns")) << id;
    EXPECT_GT(r.at("cost").at("decode_s_per_frame").get<double>(), 0) << id;
  }
  // The codes' own K and decoders, as the daemon chose them: more patterns than a
  // 4-pattern code (one bit each), gray-ps decoded by its phase.
  EXPECT_GT(references["gray"].at("num_patterns").get<int>(), 4);
  EXPECT_GT(references["gray-ps"].at("num_patterns"), references["gray"].at("num_patterns"));
  EXPECT_EQ(references["gray-ps"].at("decoder"), "own");
  EXPECT_EQ(references["mps16-zncc3"].at("num_patterns"), 4);
  EXPECT_EQ(references["mps16-zncc3"].at("decoder"), "zncc3");
  EXPECT_NE(references["gray-ps"].at("metrics"), references["gray"].at("metrics"));

  // A rerun evaluates nothing again: each reference is skipped, its file as it was.
  const CliResult again = Sweep(server, {"run", "--plan", plan_file, "--slice", "0/2", "--out",
                                         Dir("r0")});
  ASSERT_EQ(again.exit_code, 0) << again.out << again.err;
  EXPECT_NE(again.out.find("[reference 1/3] gray: done before, skipped"), std::string::npos)
      << again.out;
  EXPECT_EQ(again.out.find("K = "), std::string::npos) << again.out;
  for (const auto& [id, r] : references)
    EXPECT_EQ(json::parse(ReadText(Dir("r0") + "/references/" + id + ".json")), r) << id;
  // Slice 1/2 holds no reference.
  const CliResult other = Sweep(server, {"run", "--plan", plan_file, "--slice", "1/2", "--out",
                                         Dir("r1")});
  ASSERT_EQ(other.exit_code, 0) << other.out << other.err;
  EXPECT_FALSE(std::filesystem::exists(Dir("r1") + "/references"));
  EXPECT_NE(other.out.find("0 of 3 reference codes"), std::string::npos) << other.out;

  // Merged (plan order) and reported: a row per reference with its K.
  CliResult merge = Sweep(server, {"merge", Dir("r1"), "-o", Dir("m.json")});
  EXPECT_EQ(merge.exit_code, 4) << merge.out << merge.err;  // slice 0's points and references
  merge = Sweep(server, {"merge", Dir("r0"), Dir("r1"), "-o", Dir("merged.json")});
  ASSERT_EQ(merge.exit_code, 0) << merge.out << merge.err;
  const json merged = json::parse(ReadText(Dir("merged.json")));
  ASSERT_EQ(merged.at("references").size(), 3u);
  EXPECT_EQ(merged["references"][1], references["gray-ps"]);
  EXPECT_TRUE(merged.at("missing_references").empty());
  const CliResult report =
      Sweep(server, {"report", Dir("merged.json"), "--doc", Dir("doc/report.md")});
  ASSERT_EQ(report.exit_code, 0) << report.out << report.err;
  std::string doc = ReadText(Dir("doc/report.md"));
  doc.erase(std::unique(doc.begin(), doc.end(), [](char a, char b) { return a == ' ' && b == ' '; }),
            doc.end());  // the tables' padding
  EXPECT_NE(doc.find("## Reference codes"), std::string::npos) << doc;
  const std::string k = std::to_string(references["gray-ps"].at("num_patterns").get<int>());
  EXPECT_NE(doc.find("| `gray-ps` | gray-ps | " + k + " | own | "), std::string::npos) << doc;
  EXPECT_NE(doc.find("| `mps16-zncc3` | mps16 | 4 | zncc3 | "), std::string::npos) << doc;

  // A code the daemon does not know: the run fails naming the field (--only runs it alone).
  json bad = plan;
  bad["references"] = json::array({{{"id", "nonsense"}, {"code", "nonsense"}}});
  std::ofstream(Dir("bad.json")) << bad.dump(2);
  const CliResult refused =
      Sweep(server, {"run", "--plan", Dir("bad.json"), "--out", Dir("bad"), "--only", "nonsense"});
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.err.find("nonsense failed"), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("patterns.code must be one of"), std::string::npos) << refused.err;
  EXPECT_FALSE(std::filesystem::exists(Dir("bad") + "/references/nonsense.json"));
  EXPECT_FALSE(std::filesystem::exists(Dir("bad") + "/points/iterations=0.json"));  // --only
}

// A cluster's per-job TMPDIR can be deeper than a unix socket's path allows
// (Slurm sites set it in a TaskProlog): the private daemon keeps its state
// there but puts its socket in a short folder of /tmp, and removes both.
TEST_F(SweepEndToEndTest, APrivateDaemonStartsUnderATmpdirTooDeepForASocket) {
  std::filesystem::path deep = dir_.path() / "node-local-scratch";
  while (deep.string().size() < 110) deep /= "job-0123456789";
  std::filesystem::create_directories(deep);
  json plan = TinyPlan("sim:" + (dir_.path() / "board.json").string());
  plan["points"] = json::array({plan["points"][3]});  // iterations=0: one short session
  ASSERT_EQ(plan["points"][0]["id"], "iterations=0");
  const std::string plan_file = Dir("one.json");
  std::ofstream(plan_file) << plan.dump(2);
  auto socket_dirs = [] {
    std::set<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator("/tmp"))
      if (entry.path().filename().string().rfind("sltune-sweep-socket-", 0) == 0)
        names.insert(entry.path().string());
    return names;
  };
  const std::set<std::string> before = socket_dirs();
  const char* old_tmpdir = std::getenv("TMPDIR");
  const std::string saved = old_tmpdir ? old_tmpdir : "";
  ::setenv("TMPDIR", deep.c_str(), 1);  // this test's process only: sltune inherits it
  const CliResult run =
      Sweep("unix:" + Dir("nobody.sock"), {"run", "--plan", plan_file, "--out", Dir("deep")});
  if (old_tmpdir)
    ::setenv("TMPDIR", saved.c_str(), 1);
  else
    ::unsetenv("TMPDIR");
  ASSERT_EQ(run.exit_code, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("starting a private one"), std::string::npos) << run.out;
  EXPECT_TRUE(std::filesystem::exists(Dir("deep") + "/points/iterations=0.json"));
  // The daemon's folder under TMPDIR and its socket folder in /tmp are gone.
  EXPECT_TRUE(std::filesystem::is_empty(deep)) << deep;
  EXPECT_EQ(socket_dirs(), before);
}

// SIGTERM (a Slurm requeue, scancel, Ctrl-C) while a session trains: the
// sweep stops its private daemon, says once why the sessions in flight end,
// reports none of them as failed, keeps the points done, and dies of the signal.
TEST_F(SweepEndToEndTest, SigtermStopsQuietlyAndKeepsThePointsDone) {
  json plan = TinyPlan("sim:" + (dir_.path() / "board.json").string());
  // A checkpoint point early in a long session: it is written while the session still runs.
  plan["points"] = json::array({plan["points"][4], plan["points"][6]});
  plan["points"][0]["spec"]["iterations"] = 400;
  plan["points"][1] = {{"id", "iterations=400"},
                       {"factor", "iterations"},
                       {"value", 400},
                       {"spec", {{"iterations", 400}}}};  // at the session's end
  const std::string plan_file = Dir("long.json");
  std::ofstream(plan_file) << plan.dump(2);
  const auto out = dir_.path() / "term.out", err = dir_.path() / "term.err";
  auto sweep = Subprocess::Spawn(
      {(testing::BinDir() / "sltune").string(), "--server", "unix:" + Dir("nobody.sock"), "sweep",
       "run", "--plan", plan_file, "--out", Dir("term")},
      out, err);
  const auto point = dir_.path() / "term" / "points" / "iterations=10.json";
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  while (!std::filesystem::exists(point) && sweep->Running() &&
         std::chrono::steady_clock::now() < give_up)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(std::filesystem::exists(point)) << ReadText(out) << ReadText(err);
  ASSERT_TRUE(sweep->Running()) << "the session ended before the signal: " << ReadText(out);
  sweep->Signal(SIGTERM);
  const std::optional<int> status = sweep->Wait(120);
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(*status, 128 + SIGTERM);
  const std::string errors = ReadText(err);
  EXPECT_NE(errors.find("stopping on a signal"), std::string::npos) << errors;
  EXPECT_EQ(errors.find("failed:"), std::string::npos) << errors;
  EXPECT_TRUE(std::filesystem::exists(point));
  EXPECT_FALSE(std::filesystem::exists(dir_.path() / "term" / "points" / "iterations=400.json"));
}

}  // namespace
}  // namespace sltune::client::sweep
