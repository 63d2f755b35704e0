// Where and how the slices of a sweep ran: the batch system a slice ran under
// (read from the environment it gives its jobs) and how many sessions ran at
// once, so that the report can say where and under what load its numbers were
// measured.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace sltune::sweep {

// The batch system this process runs under, from the variables it sets:
// {"name": "slurm", "job_id", "array_job_id", "array_task_id", "cluster",
// "node", "restarts", "version" (SLTUNE_SCHEDULER_VERSION, which sweep.sbatch
// exports)}, {"name": "kubernetes", "completion_index", "pod"}, or null.
// `sweep run` records it in slice.json ("scheduler").
nlohmann::json SchedulerFromEnvironment();
// The report's sentence on where the slices ran ("Slurm 22.05.8 (cluster c):
// slice 0/2 as job 7_0 on node vm and ..."); "" when no slice recorded one.
std::string SchedulersText(const nlohmann::json& slices);
// The most sessions in flight at once over the merged slices: the sum of the
// `parallel` of the slices running at the moment one of them started (slices
// on different machines count as if they shared one: a bound). At least the
// largest slice's own `parallel`.
int MostSessionsAtOnce(const nlohmann::json& slices);

}  // namespace sltune::sweep
