// The built-in plan (plan.h's DefaultPlanJson): two schedule families around
// the defaults, the points docs/tradeoffs.md reports, and two reference codes.
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "sltune/sweep/plan.h"

namespace sltune::sweep {
namespace {

using json = nlohmann::json;

json PointJson(const std::string& id, const std::string& factor, const json& value,
               const json& spec, const std::string& family = "paper") {
  return {{"id", id}, {"factor", factor}, {"family", family}, {"value", value}, {"spec", spec}};
}

// A point of the tuned schedule (issue 18): its own spec, not the paper's base.
json TunedPoint(const std::string& id, const std::string& factor, const json& value,
                const json& spec, int checkpoint = -1) {
  json point = PointJson(id, factor, value, spec, "tuned");
  point["use_base"] = false;
  if (checkpoint > 0) point["checkpoint"] = checkpoint;
  return point;
}

// {key: value}, or {} when value is the daemon's default (TuningSpec in
// tuner.proto): a point at the default is the base session itself, trained once.
json Override(const std::string& key, const json& value, const json& default_value) {
  if (value == default_value) return json::object();
  return {{key, value}};
}

}  // namespace

json DefaultPlanJson(bool with_presets) {
  json plan = {
      {"format", kPlanFormat},
      {"version", 1},
      {"name", "default"},
      {"description",
       "Two schedule families. `paper`: one factor at a time around the paper's defaults "
       "(core::SessionSpec) "
       "shortened to 400 iterations, the iteration curve from checkpoints of one 1000-iteration "
       "session (the paper "
       "preset, which is the defaults), decode windows re-decoding the base session's patterns. "
       "`tuned` (issue 18): "
       "the presets "
       "fast, balanced and accurate, the iteration curve of the balanced settings, K, and a ladder "
       "of the changes "
       "from the paper's schedule to balanced, one at a time and cumulative, each 300 iterations. "
       "Tuned on "
       "sim:board, scored on sim:objects. References (issue 30): the Gray code and Gray + phase "
       "shift at their own K, untuned, on sim:objects."},
      {"train_rig", "sim:board"},
      {"test_rig", "sim:objects"},
      {"capture_rate_hz", 15},
      {"checkpoint_interval", 50},
      {"base", {{"iterations", 400}}},
  };
  json points = json::array();
  for (int k = 3; k <= 8; ++k)
    points.push_back(
        PointJson("K=" + std::to_string(k), "num_patterns", k, Override("num_patterns", k, 4)));
  for (const char* decoder : {"zncc", "zncc3", "zncc5", "zncc7", "zncc-nn3", "zncc-nn5"})
    points.push_back(PointJson(std::string("decoder=") + decoder, "decoder", decoder,
                               Override("decoder", decoder, "zncc-nn5")));
  // The iteration curve: 0 = the initial patterns (a session of 0 iterations,
  // same seed); the others are checkpoints of one 1000-iteration session, the
  // paper's schedule (so its end is also the paper preset).
  points.push_back(PointJson("iterations=0", "iterations", 0, {{"iterations", 0}}));
  for (int c : {100, 200, 300, 400, 700, 1000}) {
    json point =
        PointJson("iterations=" + std::to_string(c), "iterations", c, {{"iterations", 1000}});
    point["checkpoint"] = c;
    points.push_back(point);
  }
  for (int b : {4, 7, 10})
    points.push_back(PointJson("B=" + std::to_string(b), "jacobian_stride", b,
                               Override("jacobian_stride", b, 7)));
  for (int j : {5, 15, 45})
    points.push_back(PointJson("jacobian_interval=" + std::to_string(j), "jacobian_interval", j,
                               Override("jacobian_interval", j, 15)));
  for (int s : {1, 2, 4})
    points.push_back(PointJson("jacobian_samples=" + std::to_string(s), "jacobian_samples", s,
                               Override("jacobian_samples", s, 1)));
  for (int g : {25, 50, 200})
    points.push_back(PointJson("ground_truth_interval=" + std::to_string(g),
                               "ground_truth_interval", g,
                               Override("ground_truth_interval", g, 50)));
  for (const auto& [id, fraction] :
       std::vector<std::pair<std::string, double>>{{"0.05", 0.05}, {"0.15", 0.15}, {"0.3", 0.3}})
    points.push_back(PointJson("minibatch=" + id, "minibatch_fraction", fraction,
                               Override("minibatch_fraction", fraction, 0.15)));
  // Decode windows of the base session's patterns: full search; the columns
  // sim:objects' pixels see (101 .. 1003 of N = 1024, measured by decoding a
  // 20-pattern Gray code: a working-range window that loses no pixel); then
  // the middle half and quarter of the projector, which lose the pixels
  // outside them.
  for (const auto& [lo, hi] :
       std::vector<std::pair<int, int>>{{-1, -1}, {96, 1007}, {256, 767}, {384, 639}}) {
    const bool full = lo < 0;
    const std::string value = full ? "full" : std::to_string(lo) + "-" + std::to_string(hi);
    json point = PointJson("window=" + value, "column_window", value, json::object());
    if (!full) {
      point["min_column"] = lo;
      point["max_column"] = hi;
    }
    points.push_back(point);
  }
  if (with_presets) {
    // The tuned presets differ only in their iterations, so accurate's session
    // (its 600 iterations stated, to allow checkpoints) is also the tuned
    // iteration curve; fast and balanced run as sessions of their own, which
    // must score as the curve's checkpoints at 150 and 300 do.
    const json curve = {{"preset", "accurate"}, {"iterations", 600}};
    for (const char* preset : {"fast", "balanced"})
      points.push_back(
          TunedPoint(std::string("preset=") + preset, "preset", preset, {{"preset", preset}}));
    points.push_back(TunedPoint("preset=accurate", "preset", "accurate", curve));
    // The paper preset is the defaults: the iteration curve's session.
    points.push_back(PointJson("preset=paper", "preset", "paper", {{"iterations", 1000}}));
    for (int c : {50, 100, 150, 200, 250, 300, 400, 500, 600})
      points.push_back(TunedPoint("tuned_iterations=" + std::to_string(c), "tuned_iterations", c,
                                  curve, c < 600 ? c : -1));
    for (int k : {6, 8})
      points.push_back(TunedPoint("tuned_K=" + std::to_string(k), "tuned_num_patterns", k,
                                  {{"preset", "balanced"}, {"num_patterns", k}}));
    // What each change bought: from the paper's schedule at 300 iterations
    // (the iteration curve's checkpoint) to balanced, cumulatively.
    json first = PointJson("ladder=0.paper", "ladder",
                           "0 paper (RMSprop 1e-3, initial mean square 1)", {{"iterations", 1000}});
    first["checkpoint"] = 300;
    points.push_back(first);
    const json adam = "OPTIMIZER_KIND_ADAM";
    const std::vector<std::tuple<std::string, std::string, json>> ladder = {
        {"1.ms0",
         "1 + initial mean square 0",
         {{"iterations", 300}, {"rmsprop_initial_mean_square", 0}}},
        {"2.adam", "2 Adam instead (1e-3)", {{"iterations", 300}, {"optimizer", adam}}},
        {"3.lr3e-3",
         "3 + learning rate 3e-3",
         {{"iterations", 300}, {"optimizer", adam}, {"learning_rate", 0.003}}},
        {"4.lr1e-2",
         "4 + learning rate 1e-2",
         {{"iterations", 300}, {"optimizer", adam}, {"learning_rate", 0.01}}},
        {"5.balanced",
         "5 + Jacobian every 30, ground truth every 100 (= balanced)",
         {{"preset", "balanced"}}},
        {"6.minibatch",
         "6 + minibatch 0.3 (compute only)",
         {{"preset", "balanced"}, {"minibatch_fraction", 0.3}}},
        {"7.J60", "7 (5) + Jacobian every 60", {{"preset", "balanced"}, {"jacobian_interval", 60}}},
        {"8.adaptive",
         "8 (7) + also at RMS change 0.02 (adaptive probing)",
         {{"preset", "balanced"}, {"jacobian_interval", 60}, {"jacobian_change", 0.02}}},
        {"9.converged",
         "9 (5) up to 600 iterations, until converged",
         {{"preset", "balanced"}, {"iterations", 600}, {"until_converged", true}}},
    };
    for (const auto& [id, value, spec] : ladder)
      points.push_back(TunedPoint("ladder=" + id, "ladder", value, spec));
  }
  plan["points"] = points;
  // Classic codes at their own K (N = 1024: gray 12, gray-ps 15, its own
  // decoder): one evaluation each, no session.
  plan["references"] = json::array({
      {{"id", "gray"}, {"code", "gray"}, {"num_patterns", 0}, {"decoder", ""}},
      {{"id", "gray-ps"}, {"code", "gray-ps"}, {"num_patterns", 0}, {"decoder", ""}},
  });
  return plan;
}

}  // namespace sltune::sweep
