// The sweep report's view of the results (report.h): one Row per result,
// with what the plan says of its point, and the selections the tables,
// plots and sentences are made of. Internal to sltune_sweep.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/sweep/plan.h"

namespace sltune::sweep::report_rows {

// One result, flattened for tables and plots.
struct Row {
  std::string id, factor, value, family;
  int iterations = 0;
  double exact = 0, within1 = 0, mean_error = 0;
  long long captures = 0;
  double rig_s = 0, compute_s = 0, decode_s = 0;
  std::string decoder;
  int num_patterns = 0;
  std::string warning, state_reason;
  bool has_contrast = false;
  double pattern_min = 0, pattern_max = 0, pattern_std = 0;  // of the patterns' K x N values
  nlohmann::json
      resolved_spec;  // the session's TuningSpec as the daemon resolved it ({} when not recorded)
  // From the plan's point.
  bool is_reference = false;  // a reference code (merged "references"): value = its code
  bool is_base = false;  // trained with the base spec itself, evaluated at the end, full window
  bool use_base = true;
  bool windowed = false;  // decoded with a column window
  int checkpoint = -1;
  int group = -1;
  double time_s() const {
    return rig_s + compute_s;
  }  // tuning time on a real rig at the stated rate
};

// The results of `merged` in plan order, each joined with its point.
core::StatusOr<std::vector<Row>> RowsOf(const nlohmann::json& merged, const Plan& plan);
// The reference codes' results of `merged` ("references"; none in a merge made
// before they existed), in plan order. Nothing was tuned: iterations and
// compute are 0, captures are the K patterns of one scan and the rig time
// theirs at the plan's capture rate.
core::StatusOr<std::vector<Row>> ReferenceRowsOf(const nlohmann::json& merged);

double CapturesCost(const Row& r);
double TimeCost(const Row& r);
// Indices of the rows on the Pareto front of (cost lower, exact higher), ordered by cost.
std::vector<int> ParetoFront(const std::vector<Row>& rows, double (*cost)(const Row&));
// The schedule families of the points, in plan order ("" left out).
std::vector<std::string> Families(const std::vector<Row>& rows);
std::vector<Row> OfFamily(const std::vector<Row>& rows, const std::string& family);
// The plan's factors in the order they first appear.
std::vector<std::string> Factors(const Plan& plan);
// The best exact fraction of `rows` with at most `captures` captures; null when none fits.
const Row* BestWithin(const std::vector<Row>& rows, long long captures);
// The row of the base session; null when no point is the base itself.
const Row* BaseRow(const std::vector<Row>& rows);

}  // namespace sltune::sweep::report_rows
