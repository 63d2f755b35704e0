#include "report_rows.h"

#include <algorithm>

#include "sltune/report/numbers.h"

namespace sltune::sweep::report_rows {
namespace {

using json = nlohmann::json;

std::string ValueText(const json& value) {
  if (value.is_string()) return value.get<std::string>();
  if (value.is_number_integer()) return std::to_string(value.get<long long>());
  if (value.is_number()) return report::Printed("%g", value.get<double>());
  return value.dump();
}

// The result's patterns_contrast, when it was recorded.
void ReadContrast(const json& r, Row* row) {
  if (!r.contains("patterns_contrast") || !r["patterns_contrast"].contains("std")) return;
  const json& contrast = r.at("patterns_contrast");
  row->has_contrast = true;
  row->pattern_min = contrast.value("min", 0.0);
  row->pattern_max = contrast.value("max", 0.0);
  row->pattern_std = contrast.value("std", 0.0);
}

// What a point's and a reference's result files share: the id, the
// metrics, the decode time, the decoder and K, and the patterns' contrast.
void ReadEvaluated(const json& r, Row* row) {
  row->id = r.at("id").get<std::string>();
  const json& m = r.at("metrics");
  row->exact = m.value("exact", 0.0);
  row->within1 = m.value("within1", 0.0);
  row->mean_error = m.value("mean_abs_error", 0.0);
  row->decode_s = r.at("cost").value("decode_s_per_frame", 0.0);
  row->decoder = r.value("decoder", "");
  row->num_patterns = r.value("num_patterns", 0);
  ReadContrast(r, row);
}

Row ToRow(const json& r) {
  Row row;
  ReadEvaluated(r, &row);
  row.factor = r.at("factor").get<std::string>();
  row.value = ValueText(r.at("value"));
  row.iterations = r.value("iterations", 0);
  const json& c = r.at("cost");
  row.captures = c.value("captures", 0LL);
  row.rig_s = c.value("rig_time_s", 0.0);
  row.compute_s = c.value("compute_s", 0.0);
  row.warning = r.value("warning", "");
  row.family = r.value("family", "");
  row.state_reason = r.value("state_reason", "");
  row.resolved_spec = r.value("resolved_spec", json::object());
  return row;
}

void JoinPoint(const Plan& plan, Row* row) {
  const int p = plan.FindPoint(row->id);
  if (p < 0) return;
  const Point& point = plan.points[static_cast<std::size_t>(p)];
  row->use_base = point.use_base;
  row->windowed = point.min_column >= 0 || point.max_column >= 0;
  row->checkpoint = point.checkpoint;
  row->group = point.group;
  row->is_base =
      point.use_base && point.effective_spec == plan.base && point.checkpoint < 0 && !row->windowed;
}

}  // namespace

core::StatusOr<std::vector<Row>> RowsOf(const json& merged, const Plan& plan) {
  std::vector<Row> rows;
  for (const json& r : merged.at("points")) {
    try {
      rows.push_back(ToRow(r));
    } catch (const json::exception& e) {
      return core::InvalidArgument("sweep report: a result of the merged file is malformed (" +
                                   r.value("id", "?") + "): " + e.what());
    }
    JoinPoint(plan, &rows.back());
  }
  return rows;
}

core::StatusOr<std::vector<Row>> ReferenceRowsOf(const json& merged) {
  std::vector<Row> rows;
  if (!merged.contains("references")) return rows;
  for (const json& r : merged.at("references")) {
    try {
      Row row;
      ReadEvaluated(r, &row);
      row.is_reference = true;
      row.factor = "reference";
      row.value = r.at("code").get<std::string>();
      const json& c = r.at("cost");
      row.captures = c.value("captures_per_scan", 0LL);
      row.rig_s = c.value("scan_rig_time_s", 0.0);
      rows.push_back(std::move(row));
    } catch (const json::exception& e) {
      return core::InvalidArgument(
          "sweep report: a reference result of the merged file is malformed (" +
          (r.is_object() ? r.value("id", "?") : std::string("?")) + "): " + e.what());
    }
  }
  return rows;
}

double CapturesCost(const Row& r) { return static_cast<double>(r.captures); }
double TimeCost(const Row& r) { return r.time_s(); }

std::vector<int> ParetoFront(const std::vector<Row>& rows, double (*cost)(const Row&)) {
  std::vector<int> order(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const double ca = cost(rows[static_cast<std::size_t>(a)]),
                 cb = cost(rows[static_cast<std::size_t>(b)]);
    if (ca != cb) return ca < cb;
    return rows[static_cast<std::size_t>(a)].exact > rows[static_cast<std::size_t>(b)].exact;
  });
  std::vector<int> front;
  double best = -1;
  for (int i : order)
    if (rows[static_cast<std::size_t>(i)].exact > best) {
      front.push_back(i);
      best = rows[static_cast<std::size_t>(i)].exact;
    }
  return front;
}

std::vector<std::string> Families(const std::vector<Row>& rows) {
  std::vector<std::string> families;
  for (const Row& r : rows)
    if (!r.family.empty() &&
        std::find(families.begin(), families.end(), r.family) == families.end())
      families.push_back(r.family);
  return families;
}

std::vector<Row> OfFamily(const std::vector<Row>& rows, const std::string& family) {
  std::vector<Row> out;
  for (const Row& r : rows)
    if (r.family == family) out.push_back(r);
  return out;
}

std::vector<std::string> Factors(const Plan& plan) {
  std::vector<std::string> factors;
  for (const Point& p : plan.points)
    if (std::find(factors.begin(), factors.end(), p.factor) == factors.end())
      factors.push_back(p.factor);
  return factors;
}

const Row* BestWithin(const std::vector<Row>& rows, long long captures) {
  const Row* best = nullptr;
  for (const Row& r : rows)
    if (r.captures <= captures && (!best || r.exact > best->exact)) best = &r;
  return best;
}

const Row* BaseRow(const std::vector<Row>& rows) {
  for (const Row& r : rows)
    if (r.is_base) return &r;
  return nullptr;
}

}  // namespace sltune::sweep::report_rows
