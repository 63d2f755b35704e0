// Plug-and-play penalties rho(x) on a correspondence error x (projector
// columns), paper Table 1 and Eq. 16.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/status.h"

namespace sltune::core {

enum class PenaltyKind { kTolerance, kL1, kL2, kHuber, kCauchy, kTukey, kTable };

// Ranges ParsePenalty and Penalty::Table enforce. The factories that cannot
// fail (Tolerance, Huber, Cauchy, Tukey) clamp into them (a NaN scale becomes
// the kind's default), so every Penalty evaluates to a defined value and
// S^2 stays finite even in float.
inline constexpr int kMaxPenaltyTolerance = 1000000;
inline constexpr double kMinPenaltyScale = 1e-6;
inline constexpr double kMaxPenaltyScale = 1e6;
// |offset| of a table entry: no column offset can exceed the column count.
inline constexpr int kMaxPenaltyTableOffset = 8192;
// |value| of a table entry and its default, so sums of them stay finite in float.
inline constexpr double kMaxPenaltyTableValue = 1e12;
inline constexpr double kDefaultHuberScale = 1.0;
inline constexpr double kDefaultCauchyScale = 1.0;
inline constexpr double kDefaultTukeyScale = 4.685;

// Domain: any finite x. Discrete penalties (tolerance, table) are functions of
// the nearest integer offset [x] = ceil(x - 0.5) (ties round up), so that "no error"
// in the loss means the same as in the metrics (|d - round(g)| = 0).
// Continuous penalties use x itself:
//   tol:E      rho = 0 if |[x]| <= E else 1               (E integer >= 0)
//   l1         rho = |x|
//   l2         rho = x^2
//   huber:S    rho = x^2/2 if |x| <= S else S(|x| - S/2)  (S > 0, default 1)
//   cauchy:S   rho = (S^2/2) log(1 + (x/S)^2)             (S > 0, default 1)
//   tukey:S    rho = (S^2/6)(1 - (1 - (x/S)^2)^3) if |x| <= S else S^2/6 (S > 0, default 4.685)
//   table:PATH rho = table value at [x], `default` outside the listed offsets
// NaN x gives NaN for every kind; x = +-inf gives the limit (inf, 1, S^2/6 or
// the table default).
class Penalty {
 public:
  static Penalty Tolerance(int eps);
  static Penalty L1();
  static Penalty L2();
  static Penalty Huber(double scale);
  static Penalty Cauchy(double scale);
  static Penalty Tukey(double scale);
  // offsets[i] -> values[i]; offsets must be distinct; every value finite.
  static StatusOr<Penalty> Table(std::vector<int> offsets, std::vector<double> values, double default_value);

  PenaltyKind kind() const { return kind_; }
  double scale() const { return scale_; }
  int tolerance() const { return eps_; }
  double operator()(double x) const;
  // Canonical spec string (table penalties print as "table").
  std::string ToString() const;

  // rho(n - g) for n = first, first+1, ..., first+count-1, into out[0..count).
  // The hot path of the loss: one branch per call, a vectorisable loop inside.
  template <typename T>
  void Fill(T g, int first, int count, T* out) const;

 private:
  Penalty() = default;
  PenaltyKind kind_ = PenaltyKind::kL1;
  double scale_ = 1.0;
  int eps_ = 0;
  int table_min_ = 0;              // offset of table_[0]
  std::vector<double> table_;      // dense over [table_min_, table_min_ + size)
  double table_default_ = 1.0;
};

// A penalty table by value (the Tuner API's PenaltyTable): rho(offsets[i]) =
// values[i], default_value at every other offset. Penalty::Table checks it.
struct PenaltyTableValues {
  std::vector<int> offsets;
  std::vector<double> values;
  double default_value = 1.0;

  bool operator==(const PenaltyTableValues&) const = default;
};

// Reads the text of a file named in a spec (e.g. table:FILE). core does no
// I/O itself: callers pass a reader; an empty reader refuses table specs.
using TextFileReader = std::function<StatusOr<std::string>(const std::string& path)>;

// Parses "tol:0", "tol:2", "l1", "l2", "huber", "huber:2", "cauchy:1.5",
// "tukey:4.685", "table:rho.json". Errors name the spec and the allowed form.
// Table JSON: {"offsets": [-1, 0, 1], "values": [0.5, 0, 0.5], "default": 1}.
// "default" is optional (1 when absent); other keys are refused so typos show.
// Offsets between the listed ones also take the default.
StatusOr<Penalty> ParsePenalty(std::string_view spec, const TextFileReader& reader = {});
// The same table JSON, from text.
StatusOr<Penalty> ParsePenaltyTable(std::string_view json_text, std::string_view source_name);

}  // namespace sltune::core
