// Where and how the slices of a sweep ran: the batch system a slice ran under
// (read from the environment it gives its jobs) and how many sessions ran at
// once, so that the report can say where and under what load its numbers were
// measured.
#include "sltune/sweep/run_facts.h"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "sltune/report/numbers.h"

namespace sltune::sweep {
namespace {

using nlohmann::json;
using report::JoinedWithAnd;

std::string Environment(const char* name) {
  const char* value = std::getenv(name);
  return value ? std::string(value).substr(0, 256) : std::string();
}

// "job 7_0 on node vm (started 2 times: requeued or resubmitted)"
std::string SlurmTaskText(const json& scheduler) {
  const std::string array = scheduler.value("array_job_id", ""),
                    task = scheduler.value("array_task_id", "");
  std::string text = "job " + (array.empty() ? scheduler.value("job_id", "?") : array + "_" + task);
  if (const std::string node = scheduler.value("node", ""); !node.empty())
    text += " on node " + node;
  const int starts = 1 + std::atoi(scheduler.value("restarts", "0").c_str());
  if (starts > 1)
    text += " (started " + std::to_string(starts) + " times: requeued or resubmitted)";
  return text;
}

}  // namespace

json SchedulerFromEnvironment() {
  if (const std::string job = Environment("SLURM_JOB_ID"); !job.empty()) {
    json scheduler = {{"name", "slurm"}, {"job_id", job}};
    const std::vector<std::pair<const char*, const char*>> fields = {
        {"array_job_id", "SLURM_ARRAY_JOB_ID"},
        {"array_task_id", "SLURM_ARRAY_TASK_ID"},
        {"cluster", "SLURM_CLUSTER_NAME"},
        {"node", "SLURMD_NODENAME"},
        {"restarts", "SLURM_RESTART_COUNT"},
        {"version", "SLTUNE_SCHEDULER_VERSION"}};  // the latter: sweep.sbatch
    for (const auto& [key, variable] : fields)
      if (std::string value = Environment(variable); !value.empty()) scheduler[key] = value;
    return scheduler;
  }
  if (const std::string index = Environment("JOB_COMPLETION_INDEX"); !index.empty())
    return {{"name", "kubernetes"}, {"completion_index", index}, {"pod", Environment("HOSTNAME")}};
  return nullptr;
}

std::string SchedulersText(const json& slices) {
  std::map<std::string, std::vector<std::string>>
      tasks_by_system;  // "Slurm 22.05.8, cluster c" -> tasks
  for (const json& slice : slices) {
    const json scheduler = slice.value("scheduler", json());
    if (!scheduler.is_object()) continue;
    const std::string name = scheduler.value("name", "");
    const std::string label = slice.value("slice", "?");
    if (name == "slurm") {
      std::string system = "Slurm";
      if (scheduler.contains("version")) system += " " + scheduler.value("version", "");
      if (scheduler.contains("cluster"))
        system += " (cluster " + scheduler.value("cluster", "") + ")";
      // Only deploy/slurm/sweep.sbatch exports the version.
      if (scheduler.contains("version")) system += " through `deploy/slurm/sweep.sbatch`";
      tasks_by_system[system].push_back("slice " + label + " as " + SlurmTaskText(scheduler));
    } else if (name == "kubernetes") {
      tasks_by_system["Kubernetes"].push_back("slice " + label + " as completion index " +
                                              scheduler.value("completion_index", "?"));
    }
  }
  std::vector<std::string> parts;
  for (const auto& [system, tasks] : tasks_by_system)
    parts.push_back(system + ": " + JoinedWithAnd(tasks));
  return JoinedWithAnd(parts);
}

int MostSessionsAtOnce(const json& slices) {
  int most = 0;
  for (const json& at : slices) {  // the load peaks when some slice starts
    const long long t = at.value("started_unix_ms", 0LL);
    int sessions = 0;
    for (const json& s : slices) {
      const long long start = s.value("started_unix_ms", 0LL);
      const long long end =
          std::max(start, s.value("finished_unix_ms", start));  // a slice counts at its own start
      if (start <= t && t <= end) sessions += s.value("parallel", 0);
    }
    most = std::max(most, sessions);
  }
  return most;
}

}  // namespace sltune::sweep
