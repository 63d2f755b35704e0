// The sweep report's pictures (report.h), drawn with sltune::report's axes
// and palette; each returns PNG bytes. Internal to sltune_sweep.
#pragma once

#include <string>
#include <vector>

#include "report_rows.h"

namespace sltune::sweep::report_plots {

using report_rows::Row;

// Exact fraction (%) against a cost (log scale), one colour per factor, the
// base ringed, the Pareto front as a grey line with its points labelled; the
// reference codes (`references`, not part of the front) as labelled black
// squares at their own cost (one scan's K captures).
std::string ScatterPng(const std::vector<Row>& rows, const std::vector<Row>& references,
                       const std::vector<std::string>& factors, double (*cost)(const Row&),
                       const std::string& x_label, const std::string& title);
// Each family's Pareto front on captures, on one plot.
std::string FrontsPng(const std::vector<Row>& rows, const std::vector<std::string>& families);
// Accuracy (no error, within 1) against iterations, one curve pair per factor of `curves`.
std::string IterationsPng(const std::vector<Row>& rows, const std::vector<std::string>& curves);
// Small multiples: exact (%) per value of each factor (except `left_out`), the base ringed.
std::string FactorsPng(const std::vector<Row>& rows, const std::vector<std::string>& factors,
                       const std::vector<std::string>& left_out);

// The factors whose points are iteration counts: "iterations" and "*_iterations".
std::vector<std::string> IterationFactors(const std::vector<std::string>& factors);

}  // namespace sltune::sweep::report_plots
