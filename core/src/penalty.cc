#include "sltune/core/penalty.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <system_error>
#include <type_traits>
#include <utility>

#include "numbers.h"
#include "sltune/core/json_input.h"
#include "sltune/core/shown.h"
#include "sltune/core/pattern_set.h"

namespace sltune::core {

static_assert(kMaxPenaltyTableOffset == kMaxColumns,
              "table offsets are column offsets: keep their bound at the column count");

namespace {


// ---- Per-kind formulas, shared by operator() (T = double) and Fill<T>, so
// that Fill<double> reproduces operator() bit for bit. Written so that a NaN
// x takes the formula branch and yields NaN.

template <typename T>
inline T L1Rho(T x) {
  return std::abs(x);
}

template <typename T>
inline T L2Rho(T x) {
  return x * x;
}

// Branch-free forms (min instead of a select) let the Fill loops vectorise;
// std::min(v, c) returns v when v is NaN, so NaN still propagates.
template <typename T>
inline T HuberRho(T x, T scale) {
  // c = min(|x|, S): c (|x| - c/2) is x^2/2 inside [-S, S] and S (|x| - S/2) outside.
  const T abs_x = std::abs(x);
  const T inner = std::min(abs_x, scale);
  return inner * (abs_x - T(0.5) * inner);
}

template <typename T>
struct CauchyParams {
  explicit CauchyParams(double s)
      : scale(static_cast<T>(s)), half_scale_sq(T(0.5) * scale * scale), scale_sq(scale * scale) {}
  T scale, half_scale_sq, scale_sq;
};

// Above this |x / S|, 1 + (x/S)^2 rounds to (x/S)^2 in T and squaring would
// overflow soon after: use (S^2/2) log((x/S)^2) = S^2 log|x/S| instead.
template <typename T>
constexpr T CauchyLargeRatio() {
  return std::is_same_v<T, float> ? T(1e18) : T(1e150);
}

template <typename T>
inline T CauchyRho(T x, const CauchyParams<T>& p) {
  const T ratio = std::abs(x / p.scale);
  return ratio > CauchyLargeRatio<T>() ? p.scale_sq * std::log(ratio)
                                       : p.half_scale_sq * std::log1p(ratio * ratio);
}

template <typename T>
struct TukeyParams {
  explicit TukeyParams(double s)
      : scale_sq(static_cast<T>(s) * static_cast<T>(s)), plateau(scale_sq / T(6)) {}
  T scale_sq, plateau;  // plateau = S^2 / 6
};

template <typename T>
inline T TukeyRho(T x, const TukeyParams<T>& p) {
  // w = min(x^2, S^2) / S^2 is (x/S)^2 capped at exactly 1 (S^2 / S^2 == 1),
  // which gives the plateau for |x| >= S; capping by a constant 1 instead
  // makes GCC split the loop into branches and stop vectorising.
  const T w = std::min(x * x, p.scale_sq) / p.scale_sq;
  // 1 - (1 - w)^3 = w (3 - 3w + w^2): the factored form has no cancellation
  // near x = 0, which matters in float.
  return p.plateau * w * (T(3) - w * (T(3) - w));
}

// The integer offset of a discrete penalty: round half away from zero.
// Round half up: for x = n - g with integer n this is n - round(g) (half away
// from zero for g >= 0), exactly the error the metrics count, ties included.
inline double DiscreteOffset(double x) { return std::ceil(x - 0.5); }

// x = n - g for column n = first + i, formed in double exactly as a caller of
// operator() would form it (first + i is exact in double).
template <typename T>
inline T ColumnOffset(int first, int i, double g) {
  return static_cast<T>(static_cast<double>(first) + static_cast<double>(i) - g);
}

// Smallest column n in [first, end) with DiscreteOffset(n - g) >= bound, or
// end if there is none. The offset is non-decreasing in n, so the answer is
// one boundary; it starts from the analytic estimate and corrects the few
// columns that rounding can move it by. Any g works, including +-inf.
int64_t FirstColumnWithOffsetAtLeast(double g, int64_t first, int64_t end, double bound) {
  const double estimate =
      std::clamp(std::ceil(g + bound - 0.5), static_cast<double>(first), static_cast<double>(end));
  int64_t n = static_cast<int64_t>(estimate);
  while (n > first && DiscreteOffset(static_cast<double>(n - 1) - g) >= bound) --n;
  while (n < end && DiscreteOffset(static_cast<double>(n) - g) < bound) ++n;
  return n;
}

double SanitizeScale(double scale, double default_scale) {
  if (std::isnan(scale)) return default_scale;
  return std::clamp(scale, kMinPenaltyScale, kMaxPenaltyScale);
}

// Empty when the scale is acceptable, else why not.
std::string ScaleProblem(double scale) {
  if (std::isnan(scale) || std::isinf(scale)) {
    return "scale must be a finite number, got " + FormatNumber(scale);
  }
  if (scale <= 0.0) return "scale must be > 0, got " + FormatNumber(scale);
  if (scale < kMinPenaltyScale || scale > kMaxPenaltyScale) {
    return "scale must be in [" + FormatNumber(kMinPenaltyScale) + ", " +
           FormatNumber(kMaxPenaltyScale) + "], got " + FormatNumber(scale);
  }
  return {};
}

// Empty when the table entries are acceptable, else why not (without a prefix,
// so both Penalty::Table and ParsePenaltyTable can name their source).
std::string TableProblem(const std::vector<int>& offsets, const std::vector<double>& values,
                         double default_value) {
  if (offsets.empty()) return "needs at least one offset";
  if (offsets.size() != values.size()) {
    return "has " + std::to_string(offsets.size()) + " offsets but " +
           std::to_string(values.size()) + " values; they must pair up";
  }
  const std::string value_range =
      "a finite number with |value| <= " + FormatNumber(kMaxPenaltyTableValue);
  if (!(std::abs(default_value) <= kMaxPenaltyTableValue)) {
    return "default must be " + value_range + ", got " + FormatNumber(default_value);
  }
  std::set<int> seen;
  for (std::size_t i = 0; i < offsets.size(); ++i) {
    const std::string entry = "offsets[" + std::to_string(i) + "] = " + std::to_string(offsets[i]);
    if (offsets[i] < -kMaxPenaltyTableOffset || offsets[i] > kMaxPenaltyTableOffset) {
      return entry + " is outside [" + std::to_string(-kMaxPenaltyTableOffset) + ", " +
             std::to_string(kMaxPenaltyTableOffset) + "]";
    }
    if (!seen.insert(offsets[i]).second) return entry + " is listed twice";
    if (!(std::abs(values[i]) <= kMaxPenaltyTableValue)) {
      return "values[" + std::to_string(i) + "] must be " + value_range + ", got " +
             FormatNumber(values[i]);
    }
  }
  return {};
}

}  // namespace

Penalty Penalty::Tolerance(int eps) {
  Penalty penalty;
  penalty.kind_ = PenaltyKind::kTolerance;
  penalty.eps_ = std::clamp(eps, 0, kMaxPenaltyTolerance);
  return penalty;
}

Penalty Penalty::L1() {
  Penalty penalty;
  penalty.kind_ = PenaltyKind::kL1;
  return penalty;
}

Penalty Penalty::L2() {
  Penalty penalty;
  penalty.kind_ = PenaltyKind::kL2;
  return penalty;
}

Penalty Penalty::Huber(double scale) {
  Penalty penalty;
  penalty.kind_ = PenaltyKind::kHuber;
  penalty.scale_ = SanitizeScale(scale, kDefaultHuberScale);
  return penalty;
}

Penalty Penalty::Cauchy(double scale) {
  Penalty penalty;
  penalty.kind_ = PenaltyKind::kCauchy;
  penalty.scale_ = SanitizeScale(scale, kDefaultCauchyScale);
  return penalty;
}

Penalty Penalty::Tukey(double scale) {
  Penalty penalty;
  penalty.kind_ = PenaltyKind::kTukey;
  penalty.scale_ = SanitizeScale(scale, kDefaultTukeyScale);
  return penalty;
}

StatusOr<Penalty> Penalty::Table(std::vector<int> offsets, std::vector<double> values,
                                 double default_value) {
  const std::string problem = TableProblem(offsets, values, default_value);
  if (!problem.empty()) return InvalidArgument("penalty table: " + problem);
  const auto [lowest, highest] = std::minmax_element(offsets.begin(), offsets.end());
  Penalty penalty;
  penalty.kind_ = PenaltyKind::kTable;
  penalty.table_min_ = *lowest;
  penalty.table_.assign(static_cast<std::size_t>(*highest - *lowest) + 1, default_value);
  for (std::size_t i = 0; i < offsets.size(); ++i) {
    penalty.table_[static_cast<std::size_t>(offsets[i] - penalty.table_min_)] = values[i];
  }
  penalty.table_default_ = default_value;
  return penalty;
}

double Penalty::operator()(double x) const {
  switch (kind_) {
    case PenaltyKind::kTolerance: {
      if (std::isnan(x)) return kNaN;
      return std::abs(DiscreteOffset(x)) <= static_cast<double>(eps_) ? 0.0 : 1.0;
    }
    case PenaltyKind::kL1:
      return L1Rho(x);
    case PenaltyKind::kL2:
      return L2Rho(x);
    case PenaltyKind::kHuber:
      return HuberRho(x, scale_);
    case PenaltyKind::kCauchy:
      return CauchyRho(x, CauchyParams<double>(scale_));
    case PenaltyKind::kTukey:
      return TukeyRho(x, TukeyParams<double>(scale_));
    case PenaltyKind::kTable: {
      if (std::isnan(x)) return kNaN;
      // Compared in double so that huge x never reaches an integer conversion.
      const double index = DiscreteOffset(x) - static_cast<double>(table_min_);
      if (index >= 0.0 && index < static_cast<double>(table_.size())) {
        return table_[static_cast<std::size_t>(index)];
      }
      return table_default_;
    }
  }
  return kNaN;
}

template <typename T>
void Penalty::Fill(T g, int first, int count, T* out) const {
  if (count <= 0) return;
  const double g_wide = static_cast<double>(g);
  const int64_t begin = first;
  const int64_t end = begin + count;
  // The discrete kinds are piecewise constant in n: locate the few boundaries
  // exactly (same rounding as operator()) and fill the runs in between.
  if (kind_ == PenaltyKind::kTolerance || kind_ == PenaltyKind::kTable) {
    if (std::isnan(g_wide)) {
      std::fill(out, out + count, std::numeric_limits<T>::quiet_NaN());
      return;
    }
    const bool tolerance = kind_ == PenaltyKind::kTolerance;
    const double low = tolerance ? -static_cast<double>(eps_) : static_cast<double>(table_min_);
    const double high =
        tolerance ? static_cast<double>(eps_)
                  : static_cast<double>(table_min_) + static_cast<double>(table_.size()) - 1.0;
    const int64_t inside_begin = FirstColumnWithOffsetAtLeast(g_wide, begin, end, low);
    const int64_t inside_end = FirstColumnWithOffsetAtLeast(g_wide, begin, end, high + 1.0);
    const T outside = static_cast<T>(tolerance ? 1.0 : table_default_);
    std::fill(out, out + (inside_begin - begin), outside);
    if (tolerance) {
      std::fill(out + (inside_begin - begin), out + (inside_end - begin), T(0));
    } else {
      for (int64_t n = inside_begin; n < inside_end; ++n) {
        const double offset = DiscreteOffset(static_cast<double>(n) - g_wide);
        out[n - begin] = static_cast<T>(
            table_[static_cast<std::size_t>(offset - static_cast<double>(table_min_))]);
      }
    }
    std::fill(out + (inside_end - begin), out + count, outside);
    return;
  }

  switch (kind_) {
    case PenaltyKind::kL1:
      for (int i = 0; i < count; ++i) out[i] = L1Rho(ColumnOffset<T>(first, i, g_wide));
      break;
    case PenaltyKind::kL2:
      for (int i = 0; i < count; ++i) out[i] = L2Rho(ColumnOffset<T>(first, i, g_wide));
      break;
    case PenaltyKind::kHuber: {
      const T scale = static_cast<T>(scale_);
      for (int i = 0; i < count; ++i) out[i] = HuberRho(ColumnOffset<T>(first, i, g_wide), scale);
      break;
    }
    case PenaltyKind::kCauchy: {
      const CauchyParams<T> params(scale_);
      for (int i = 0; i < count; ++i) out[i] = CauchyRho(ColumnOffset<T>(first, i, g_wide), params);
      break;
    }
    case PenaltyKind::kTukey: {
      const TukeyParams<T> params(scale_);
      for (int i = 0; i < count; ++i) out[i] = TukeyRho(ColumnOffset<T>(first, i, g_wide), params);
      break;
    }
    case PenaltyKind::kTolerance:
    case PenaltyKind::kTable:
      break;  // handled above
  }
}

template void Penalty::Fill<float>(float g, int first, int count, float* out) const;
template void Penalty::Fill<double>(double g, int first, int count, double* out) const;

std::string Penalty::ToString() const {
  switch (kind_) {
    case PenaltyKind::kTolerance:
      return "tol:" + std::to_string(eps_);
    case PenaltyKind::kL1:
      return "l1";
    case PenaltyKind::kL2:
      return "l2";
    case PenaltyKind::kHuber:
      return "huber:" + FormatNumber(scale_);
    case PenaltyKind::kCauchy:
      return "cauchy:" + FormatNumber(scale_);
    case PenaltyKind::kTukey:
      return "tukey:" + FormatNumber(scale_);
    case PenaltyKind::kTable:
      return "table";
  }
  return "unknown";
}

StatusOr<Penalty> ParsePenaltyTable(std::string_view json_text, std::string_view source_name) {
  const std::string prefix = "penalty table '" + std::string(source_name) + "': ";
  auto refuse = [&](const std::string& why) { return InvalidArgument(prefix + why); };

  auto parsed = ParseJsonInput(json_text);
  if (!parsed.ok()) return refuse(parsed.status().message());
  const nlohmann::json& doc = *parsed;
  const char* expected_form = R"(expected {"offsets": [...], "values": [...], "default": 1})";
  if (!doc.is_object()) return refuse(std::string("not a JSON object; ") + expected_form);
  for (const auto& item : doc.items()) {
    if (item.key() != "offsets" && item.key() != "values" && item.key() != "default") {
      return refuse("unknown key " + Shown(item.key()) + "; " + expected_form);
    }
  }
  if (!doc.contains("offsets") || !doc["offsets"].is_array()) {
    return refuse(std::string("'offsets' must be an array of integers; ") + expected_form);
  }
  if (!doc.contains("values") || !doc["values"].is_array()) {
    return refuse(std::string("'values' must be an array of numbers; ") + expected_form);
  }

  std::vector<int> offsets;
  for (std::size_t i = 0; i < doc["offsets"].size(); ++i) {
    const nlohmann::json& entry = doc["offsets"][i];
    const std::string name = "offsets[" + std::to_string(i) + "]";
    if (!entry.is_number_integer())
      return refuse(name + " must be an integer, got " + ShownJson(entry));
    // Range-check in 64 bits (unsigned first) before narrowing to int.
    const bool in_range =
        entry.is_number_unsigned()
            ? entry.get<uint64_t>() <= static_cast<uint64_t>(kMaxPenaltyTableOffset)
            : entry.get<int64_t>() >= -kMaxPenaltyTableOffset &&
                  entry.get<int64_t>() <= kMaxPenaltyTableOffset;
    if (!in_range) {
      return refuse(name + " = " + ShownJson(entry) + " is outside [" +
                    std::to_string(-kMaxPenaltyTableOffset) + ", " +
                    std::to_string(kMaxPenaltyTableOffset) + "]");
    }
    offsets.push_back(static_cast<int>(entry.get<int64_t>()));
  }
  std::vector<double> values;
  for (std::size_t i = 0; i < doc["values"].size(); ++i) {
    const nlohmann::json& entry = doc["values"][i];
    if (!entry.is_number()) {
      return refuse("values[" + std::to_string(i) + "] must be a number, got " + ShownJson(entry));
    }
    values.push_back(entry.get<double>());
  }
  double default_value = 1.0;
  if (doc.contains("default")) {
    if (!doc["default"].is_number()) {
      return refuse("'default' must be a number, got " + ShownJson(doc["default"]));
    }
    default_value = doc["default"].get<double>();
  }

  const std::string problem = TableProblem(offsets, values, default_value);
  if (!problem.empty()) return refuse(problem);
  return Penalty::Table(std::move(offsets), std::move(values), default_value);
}

StatusOr<Penalty> ParsePenalty(std::string_view spec, const TextFileReader& reader) {
  // Specs come from clients: messages show a short, escaped prefix (Shown).
  const std::string spec_text = Shown(spec);
  auto refuse = [&](const std::string& why) {
    return InvalidArgument("penalty spec " + spec_text + ": " + why);
  };
  const std::size_t colon = spec.find(':');
  const std::string_view name = spec.substr(0, colon);
  const bool has_param = colon != std::string_view::npos;
  const std::string_view param = has_param ? spec.substr(colon + 1) : std::string_view();

  if (name == "tol") {
    const std::string form =
        "expected tol:E with E an integer in 0.." + std::to_string(kMaxPenaltyTolerance);
    if (!has_param || param.empty()) return refuse("tolerance is missing; " + form);
    int64_t tolerance = 0;
    const auto [end, error] = std::from_chars(param.data(), param.data() + param.size(), tolerance);
    if (error == std::errc::result_out_of_range) {
      return refuse("tolerance " + Shown(param) + " is out of range; " + form);
    }
    if (error != std::errc() || end != param.data() + param.size()) {
      return refuse("tolerance " + Shown(param) + " is not an integer; " + form);
    }
    if (tolerance < 0 || tolerance > kMaxPenaltyTolerance) {
      return refuse("tolerance must be in 0.." + std::to_string(kMaxPenaltyTolerance) + ", got " +
                    std::to_string(tolerance));
    }
    return Penalty::Tolerance(static_cast<int>(tolerance));
  }

  if (name == "l1" || name == "l2") {
    if (has_param)
      return refuse(std::string(name) + " takes no parameter; expected '" + std::string(name) +
                    "'");
    return name == "l1" ? Penalty::L1() : Penalty::L2();
  }

  if (name == "huber" || name == "cauchy" || name == "tukey") {
    const std::string form = "expected " + std::string(name) + " or " + std::string(name) +
                             ":S with S a number in [" + FormatNumber(kMinPenaltyScale) + ", " +
                             FormatNumber(kMaxPenaltyScale) + "]";
    double scale = name == "huber"    ? kDefaultHuberScale
                   : name == "cauchy" ? kDefaultCauchyScale
                                      : kDefaultTukeyScale;
    if (has_param) {
      if (param.empty()) return refuse("scale is empty; " + form);
      const auto [end, error] = std::from_chars(param.data(), param.data() + param.size(), scale);
      if (error != std::errc() || end != param.data() + param.size()) {
        return refuse("scale " + Shown(param) + " is not a number; " + form);
      }
      const std::string problem = ScaleProblem(scale);
      if (!problem.empty()) return refuse(problem);
    }
    if (name == "huber") return Penalty::Huber(scale);
    if (name == "cauchy") return Penalty::Cauchy(scale);
    return Penalty::Tukey(scale);
  }

  if (name == "table") {
    if (!has_param || param.empty()) return refuse("table needs a file: expected table:PATH");
    const std::string path(param);
    if (!reader) {
      return FailedPrecondition("penalty spec " + spec_text + ": table penalties need a file reader; none was given");
    }
    StatusOr<std::string> text = reader(path);
    if (!text.ok()) {
      return Status(text.status().code(), "penalty spec " + spec_text + ": cannot read '" + path +
                                              "': " + text.status().message());
    }
    return ParsePenaltyTable(*text, path);
  }

  return refuse("unknown penalty " + Shown(name) +
                "; expected one of tol:E, l1, l2, huber[:S], cauchy[:S], tukey[:S], table:PATH");
}

}  // namespace sltune::core
