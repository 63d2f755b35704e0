// The sweep report: a markdown page of tables and findings and its PNG plots,
// from merged results (MergeResults). Every number comes from the results
// file and every sentence about the plan (its base, its families, what each
// point varies, the schedule the daemon resolved) from the plan in it.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "sltune/core/status.h"

namespace sltune::sweep {

// Where `sweep report` writes by default: a folder of its own.
inline constexpr const char* kDefaultReportDir = "sweep-report";
inline constexpr const char* kReportPageName = "report.md";

struct ReportPlaces {
  std::filesystem::path doc;      // the markdown page
  std::filesystem::path figures;  // its PNGs and results.json
};
// The default: ./sweep-report/report.md with its figures beside it.
ReportPlaces DefaultReportPlaces();

struct Report {
  std::string markdown;
  // File name (inside the figures folder) -> bytes: results.json and the PNGs.
  std::vector<std::pair<std::string, std::string>> figures;
};

// Renders the page and its figures; `places` only decide the links between them.
core::StatusOr<Report> RenderReport(const nlohmann::json& merged, const ReportPlaces& places);
// Renders and writes them. Returns the files written.
core::StatusOr<std::vector<std::filesystem::path>> WriteReport(const nlohmann::json& merged,
                                                               const ReportPlaces& places);

}  // namespace sltune::sweep
