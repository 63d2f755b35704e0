// The sweep report's sentences about the plan and the run (report.h), each
// derived from the plan in the merged results, the results' resolved specs
// and the slices' records. Internal to sltune_sweep.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "report_rows.h"
#include "sltune/sweep/plan.h"

namespace sltune::sweep::report_text {

using report_rows::Row;

// A resolved TuningSpec as a schedule: "RMSprop, learning rate 0.001 halved
// every 350 iterations; 400 iterations; K = 4; ..." (fields it lacks are left out).
std::string ScheduleText(const nlohmann::json& resolved_spec);
// "- **Base**: ..." : the base, whether points use it, and its session's resolved schedule.
std::string BaseItem(const Plan& plan, const std::vector<Row>& rows);
// One "- **Family `f`** ..." item per schedule family (one for the whole plan
// when it names none): its points and sessions, how many use the base, its
// factors, the schedule its sessions resolved to and the fields they differ in.
std::string FamilyItems(const Plan& plan, const std::vector<Row>& rows);
// The heading of a factor's table: the field's name in words and what the
// factor's points are (checkpoints of one session, column windows, own specs).
std::string FactorTitle(const std::string& factor, const Plan& plan);
// The paragraph under a factor's heading saying how its points were made; "" when nothing needs
// saying.
std::string FactorNote(const std::string& factor, const Plan& plan, const std::vector<Row>& rows);
// The commands that run this plan again, with the slices and report paths of this run.
std::string ReproduceBlock(const Plan& plan, const nlohmann::json& slices, const std::string& doc,
                           const std::string& figures);
// "the simulator's truth" or "the rig's truth (kinds)", from the results' `truth`.
std::string TruthText(const nlohmann::json& points);

}  // namespace sltune::sweep::report_text
