#include "report_text.h"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <set>

#include "sltune/core/format_number.h"
#include "sltune/report/numbers.h"

namespace sltune::sweep::report_text {
namespace {

using json = nlohmann::json;
using core::FormatNumber;
using report::JoinedWithAnd;
using report::Printed;

std::string NumberText(const json& value) {
  if (value.is_number_integer()) return std::to_string(value.get<long long>());
  if (value.is_number()) return FormatNumber(value.get<double>());
  if (value.is_string()) return value.get<std::string>();
  return value.dump();
}

std::string OptimizerName(const std::string& kind) {
  if (kind == "OPTIMIZER_KIND_RMSPROP") return "RMSprop";
  if (kind == "OPTIMIZER_KIND_ADAM") return "Adam";
  if (kind == "OPTIMIZER_KIND_SGD") return "SGD";
  const std::string prefix = "OPTIMIZER_KIND_";
  return kind.rfind(prefix, 0) == 0 ? kind.substr(prefix.size()) : kind;
}

std::string LearningRateText(const json& s) {
  std::string text = "learning rate " + NumberText(s.at("learning_rate"));
  const long long every = s.value("lr_decay_every", 0LL);
  const double factor = s.value("lr_decay_factor", 1.0);
  if (every <= 0 || factor == 1) return text + " constant";
  if (factor == 0.5) return text + " halved every " + std::to_string(every) + " iterations";
  return text + " times " + FormatNumber(factor) + " every " + std::to_string(every) +
         " iterations";
}

std::string JacobianText(const json& s) {
  std::string text = "Jacobian every " + NumberText(s.at("jacobian_interval")) + " iterations";
  std::vector<std::string> details;
  if (s.contains("jacobian_stride"))
    details.push_back("stride " + NumberText(s["jacobian_stride"]));
  if (s.contains("jacobian_samples")) {
    const long long samples = s["jacobian_samples"].get<long long>();
    details.push_back(std::to_string(samples) + (samples == 1 ? " capture" : " captures") +
                      " per probe");
  }
  if (s.value("jacobian_change", 0.0) > 0)
    details.push_back("also at RMS change " + NumberText(s["jacobian_change"]));
  std::string joined;
  for (const std::string& detail : details) joined += (joined.empty() ? "" : ", ") + detail;
  if (!joined.empty()) text += " (" + joined + ")";
  return text;
}

// The rows evaluated at the end of their session over the full window: one per session.
std::vector<const Row*> SessionEnds(const std::vector<Row>& rows, const std::string* family) {
  std::vector<const Row*> out;
  std::set<int> seen;
  for (const Row& r : rows)
    if ((!family || r.family == *family) && r.checkpoint < 0 && !r.windowed &&
        seen.insert(r.group).second)
      out.push_back(&r);
  return out;
}

// The resolved fields whose values differ between the rows' sessions.
std::vector<std::string> DifferingFields(const std::vector<const Row*>& rows) {
  std::map<std::string, std::set<std::string>> values;
  for (const Row* r : rows)
    for (const auto& [key, value] : r->resolved_spec.items()) values[key].insert(value.dump());
  std::vector<std::string> out;
  for (const auto& [key, seen] : values)
    if (seen.size() > 1) out.push_back("`" + key + "`");
  return out;
}

std::vector<const Point*> PointsOfFactor(const Plan& plan, const std::string& factor) {
  std::vector<const Point*> out;
  for (const Point& p : plan.points)
    if (p.factor == factor) out.push_back(&p);
  return out;
}

bool OneSession(const std::vector<const Point*>& points) {
  return !points.empty() && std::all_of(points.begin(), points.end(), [&](const Point* p) {
    return p->group == points.front()->group;
  });
}

bool IsBaseSession(const Plan& plan, int group) {
  return plan.groups[static_cast<std::size_t>(group)].spec == plan.base &&
         std::any_of(plan.points.begin(), plan.points.end(),
                     [&](const Point& p) { return p.group == group && p.use_base; });
}

std::string PointsText(int count) {
  return std::to_string(count) + (count == 1 ? " point" : " points");
}

}  // namespace

std::string ScheduleText(const json& s) {
  if (!s.is_object() || s.empty()) return "";
  std::vector<std::string> parts;
  if (s.contains("optimizer") && s.contains("learning_rate"))
    parts.push_back(OptimizerName(s.value("optimizer", "")) + ", " + LearningRateText(s));
  if (s.contains("iterations"))
    parts.push_back(NumberText(s["iterations"]) + " iterations" +
                    (s.value("until_converged", false) ? " or until converged" : ""));
  if (s.contains("num_patterns")) parts.push_back("K = " + NumberText(s["num_patterns"]));
  if (s.contains("decoder")) parts.push_back("decoder " + NumberText(s["decoder"]));
  if (s.contains("penalty")) parts.push_back("penalty " + NumberText(s["penalty"]));
  if (s.contains("jacobian_interval")) parts.push_back(JacobianText(s));
  if (s.contains("ground_truth_interval"))
    parts.push_back("ground truth every " + NumberText(s["ground_truth_interval"]) + " iterations");
  if (s.contains("minibatch_fraction"))
    parts.push_back("minibatch " + NumberText(s["minibatch_fraction"]));
  if (s.contains("seed")) parts.push_back("seed " + NumberText(s["seed"]));
  std::string text;
  for (const std::string& part : parts) text += (text.empty() ? "" : "; ") + part;
  return text;
}

std::string BaseItem(const Plan& plan, const std::vector<Row>& rows) {
  const int users = static_cast<int>(std::count_if(plan.points.begin(), plan.points.end(),
                                                   [](const Point& p) { return p.use_base; }));
  std::string item = "- **Base** `" + plan.base.dump() + "`";
  if (users == 0)
    return item + ": no point of this plan uses it (every point has `use_base: false`).\n";
  item +=
      plan.base.empty()
          ? ", empty: a point that uses it runs the daemon's defaults with its own `spec` over them"
          : ": a point that uses it runs these fields with its own `spec` over them";
  item +=
      " (" + std::to_string(users) + " of " + std::to_string(plan.points.size()) + " points do)";
  if (const Row* base = report_rows::BaseRow(rows)) {
    const std::string schedule = ScheduleText(base->resolved_spec);
    item += ". The base session (`" + base->id + "`, marked (base) in the tables)";
    item += schedule.empty() ? " recorded no resolved spec"
                             : " ran, as the daemon resolved it: " + schedule;
  }
  return item + ".\n";
}

std::string FamilyItems(const Plan& plan, const std::vector<Row>& rows) {
  std::vector<std::string> families;
  for (const Point& p : plan.points)
    if (std::find(families.begin(), families.end(), p.family) == families.end())
      families.push_back(p.family);
  std::string out;
  for (const std::string& family : families) {
    int count = 0, users = 0;
    std::set<int> sessions;
    std::vector<std::string> factors;
    for (const Point& p : plan.points) {
      if (p.family != family) continue;
      ++count;
      users += p.use_base;
      sessions.insert(p.group);
      if (std::find(factors.begin(), factors.end(), "`" + p.factor + "`") == factors.end())
        factors.push_back("`" + p.factor + "`");
    }
    out += family.empty() ? "- **Points without a family**" : "- **Family `" + family + "`**";
    out += " (" + PointsText(count) + " in " + std::to_string(sessions.size()) +
           (sessions.size() == 1 ? " session" : " sessions") + "; " +
           (factors.size() == 1 ? "factor " : "factors ") + JoinedWithAnd(factors) + "): ";
    if (users == count)
      out += "every point is the base with one change of its own (its `spec`)";
    else if (users == 0)
      out += "every point has a spec of its own (`use_base: false`), the base is not used";
    else
      out += std::to_string(users) + " are the base with a change of their own, " +
             std::to_string(count - users) + " have specs of their own (`use_base: false`)";
    const std::vector<const Row*> ends = SessionEnds(rows, &family);
    if (!ends.empty()) {
      if (const std::string schedule = ScheduleText(ends.front()->resolved_spec); !schedule.empty())
        out += ". Its first session (`" + ends.front()->id +
               "`) ran, as the daemon resolved it: " + schedule;
      if (const std::vector<std::string> differ = DifferingFields(ends); !differ.empty())
        out += "; its sessions differ in " + JoinedWithAnd(differ);
    }
    out += ".\n";
  }
  return out;
}

std::string FactorTitle(const std::string& factor, const Plan& plan) {
  static const std::map<std::string, std::string> kFieldNames = {
      {"num_patterns", "K, the number of patterns"},
      {"jacobian_stride", "Jacobian stride B"},
      {"jacobian_interval", "Jacobian refresh interval (iterations)"},
      {"jacobian_samples", "probe samples (captures averaged per Jacobian probe)"},
      {"ground_truth_interval", "ground-truth refresh interval (iterations)"},
      {"minibatch_fraction", "minibatch fraction (of the training rows)"},
      {"preset", "presets (TuningSpec.preset)"},
      {"column_window", "decode column window"}};
  const auto named = kFieldNames.find(factor);
  std::string title = named == kFieldNames.end() ? factor : named->second;
  const std::vector<const Point*> points = PointsOfFactor(plan, factor);
  const bool windows = std::any_of(points.begin(), points.end(), [](const Point* p) {
    return p->min_column >= 0 || p->max_column >= 0;
  });
  const bool checkpoints =
      std::any_of(points.begin(), points.end(), [](const Point* p) { return p->checkpoint > 0; });
  const int users = static_cast<int>(
      std::count_if(points.begin(), points.end(), [](const Point* p) { return p->use_base; }));
  // The initial patterns (a session of 0 iterations) aside, are the points one session's
  // checkpoints?
  std::vector<const Point*> trained;
  for (const Point* p : points)
    if (!(p->effective_spec.contains("iterations") && p->effective_spec["iterations"] == 0))
      trained.push_back(p);
  std::vector<std::string> notes;
  if (users == static_cast<int>(points.size()) && !OneSession(points))
    notes.push_back("around the base");
  if (users == 0) notes.push_back("specs of their own");
  if (OneSession(points) && windows)
    notes.push_back(IsBaseSession(plan, points.front()->group)
                        ? "the base session's patterns and decoder"
                        : "one session's patterns and decoder");
  else if (OneSession(trained) && checkpoints)
    notes.push_back("checkpoints of one session");
  std::string joined;
  for (const std::string& note : notes) joined += (joined.empty() ? "" : ", ") + note;
  if (!joined.empty()) title += ": " + joined;
  return title;
}

std::string FactorNote(const std::string& factor, const Plan& plan, const std::vector<Row>& rows) {
  const std::vector<const Point*> points = PointsOfFactor(plan, factor);
  std::string note;
  if (std::any_of(points.begin(), points.end(),
                  [](const Point* p) { return p->min_column >= 0 || p->max_column >= 0; })) {
    note +=
        "Points with a column window decode their session's patterns with its decoder, the search "
        "restricted to "
        "projector columns [lo, hi] (`DecodeOptions.min_column`/`max_column`) instead of all N: "
        "pixels whose "
        "true column lies outside the window cannot be right. Their training costs are their "
        "session's";
    note += OneSession(points) && IsBaseSession(plan, points.front()->group)
                ? " (the base session's).\n\n"
                : ".\n\n";
  }
  const bool has_zero = std::any_of(rows.begin(), rows.end(), [&](const Row& r) {
    return r.factor == factor && r.iterations == 0;
  });
  std::vector<const Point*> later;
  for (const Point* p : points)
    if (!(p->effective_spec.contains("iterations") && p->effective_spec["iterations"] == 0))
      later.push_back(p);
  const bool later_checkpoints =
      OneSession(later) &&
      std::any_of(later.begin(), later.end(), [](const Point* p) { return p->checkpoint > 0; });
  if (has_zero) note += "0 iterations are the initial patterns (a session of 0 iterations)";
  if (later_checkpoints)
    note += std::string(has_zero ? "; the others" : "The points") +
            " are checkpoints of one session, so their costs are cumulative";
  if (has_zero || later_checkpoints) note += ".\n\n";
  return note;
}

std::string ReproduceBlock(const Plan& plan, const json& slices, const std::string& doc,
                           const std::string& figures) {
  int count = 1, parallel = 0;
  for (const json& s : slices) {
    const std::string label = s.value("slice", "0/1");
    if (const auto slash = label.find('/'); slash != std::string::npos)
      count = std::max(count, std::atoi(label.c_str() + slash + 1));
    parallel = std::max(parallel, s.value("parallel", 0));
  }
  std::string md = "The plan is the `plan` of `" + figures +
                   "/results.json`: saved as a file, `--plan FILE` runs "
                   "it again (its iterations scale included). This run had " +
                   std::to_string(count) + (count == 1 ? " slice" : " slices") + ":\n\n```sh\n";
  std::string dirs;
  for (int i = 0; i < count; ++i) {
    md += "sltune sweep run --plan plan.json --slice " + std::to_string(i) + "/" +
          std::to_string(count) + " --out sweep-out/" + std::to_string(i) +
          (parallel > 0 ? " --parallel " + std::to_string(parallel) : "") + "\n";
    dirs += " sweep-out/" + std::to_string(i);
  }
  md += "sltune sweep merge" + dirs + " -o sweep-out/merged.json\n";
  md += "sltune sweep report sweep-out/merged.json --doc " + doc + " --figures " + figures +
        "\n```\n\n";
  md +=
      "Slices can run on different machines (each writes its own `--out`); a run is resumable: "
      "points with a "
      "result file are skipped. `sltune sweep plan --plan plan.json` prints the " +
      std::to_string(plan.points.size()) + " points and their sessions.\n\n";
  return md;
}

std::string TruthText(const json& points) {
  std::set<std::string> kinds;
  for (const json& r : points) kinds.insert(r.value("truth", "unknown"));
  if (kinds.size() == 1 && *kinds.begin() == "simulator") return "the simulator's truth";
  std::vector<std::string> named(kinds.begin(), kinds.end());
  for (std::string& k : named) k = "`" + k + "`";
  return "the rig's truth (" + JoinedWithAnd(named) + ")";
}

}  // namespace sltune::sweep::report_text
