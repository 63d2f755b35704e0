// Whole sessions through the daemon's engine (issue 13): is a session as fast
// at its end, with a trained and sharp softmax, as at its start? And where
// does an iteration's time go?
//
// One SessionManager in this process (the daemon's job code: worker thread,
// virtual rig, checkpoints) on a temporary state directory runs, one after
// the other on sim:board:
//   demo     the session `sltune demo` starts (K = 4, ZNCC-NN_5, 300 iterations,
//            learning rate 0.005 decayed every 100, held-out metrics every 50);
//   default  the default tuning spec, 1000 iterations (the paper's schedule);
//   demo_at_60hz  the demo's session on sim:board?rate_hz=60, a virtual rig
//            whose captures take a 60 Hz camera's frame time (issue 31): its
//            wall time against its captures' own time (captures / 60 Hz) is
//            what the compute costs a real rig, today with no overlap. The
//            same ratio at 15 Hz follows from the demo's compute per iteration.
// From each session's own recorded history (IterationEvent.times, measured by
// the job) it reports the seconds per iteration in each phase (capture,
// Jacobian, ground truth, compute), over the whole session and over an early
// and a late window of the same length and phase pattern (both windows hold
// the same number of Jacobian probes and ground-truth measurements), the
// late/early iteration-rate ratio, and the share of a 15 Hz rig's iteration
// time that the compute takes (captures per iteration / 15 Hz, plus compute).
//
//   sltune_session_bench [--demo-iterations I] [--default-iterations J] [--window W] [--rate-hz R]
//
// Exits 1 when a session's late/early rate falls below kLateFloor (0.75: the
// issue's 25%), or its compute rate alone below kComputeFloor, or the 60 Hz
// session's wall time exceeds kWallOverCapturesCeiling x its captures' time
// (a collapse; issue 31's goal, 1.10, is reported beside it); prints JSON.
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "event_queue.h"
#include "sltune/client/spec.h"
#include "sltune/core/float_environment.h"
#include "sltune/report/machine.h"
#include "sltune/server/session_manager.h"
#include "sltune/v1/tuner.grpc.pb.h"

namespace {

using sltune::server::SessionManager;
namespace v1 = sltune::v1;
using json = nlohmann::json;

constexpr double kLateFloor = 0.75;     // late / early iterations per second
constexpr double kComputeFloor = 0.75;  // late / early compute rate
constexpr double kRigRateHz = 15.0;     // a real projector-camera rig
// The rate-limited session: wall / captures' time. Issue 31's goal is 1.10
// (compute hidden behind the camera); without overlap it measures about
// 1.6-1.9, so the ceiling catches a collapse, not the goal.
constexpr double kWallOverCapturesGoal = 1.10;
constexpr double kWallOverCapturesCeiling = 3.0;

struct Iteration {
  int index = 0;
  double capture = 0, jacobian = 0, ground_truth = 0, compute = 0;
  long long captures = 0;  // this iteration's
  double total() const { return capture + jacobian + ground_truth + compute; }
};

[[noreturn]] void Die(const std::string& what) {
  std::cerr << "sltune_session_bench: " << what << "\n";
  std::exit(2);
}

// Runs one session to FINISHED and returns its iterations from the history.
std::vector<Iteration> RunSession(SessionManager& manager, const std::string& name,
                                  const v1::TuningSpec& spec, double* wall_s,
                                  const std::string& rig = "sim:board") {
  v1::CreateSessionRequest create;
  create.set_name(name);
  create.set_rig(rig);
  *create.mutable_spec() = spec;
  create.set_checkpoint_interval(
      50);  // as a daemon would: checkpoints are part of a session's cost
  auto session = manager.Create(create);
  if (!session.ok()) Die("CreateSession: " + session.status().ToString());
  const std::string id = session->id();
  const auto start = std::chrono::steady_clock::now();
  if (auto started = manager.Start(id); !started.ok())
    Die("StartSession: " + started.status().ToString());
  for (;;) {
    auto now = manager.Get(id);
    if (!now.ok()) Die("GetSession: " + now.status().ToString());
    if (now->state() == v1::SESSION_STATE_FINISHED) break;
    if (now->state() == v1::SESSION_STATE_FAILED) Die("session failed: " + now->error());
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  *wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  v1::WatchSessionRequest request;
  request.set_session_id(id);
  request.set_from_iteration(0);
  request.set_max_queue(65536);
  auto queue = manager.Watch(request);
  if (!queue.ok()) Die("Watch: " + queue.status().ToString());
  std::vector<Iteration> out;
  long long last_captures = 0;
  v1::SessionEvent event;
  while ((*queue)->TryPop(&event)) {
    if (!event.has_iteration()) continue;
    const auto& it = event.iteration();
    const auto& t = it.times();
    out.push_back({it.iteration(), t.capture_s(), t.jacobian_s(), t.ground_truth_s(), t.compute_s(),
                   it.captures() - last_captures});
    last_captures = it.captures();
  }
  (void)manager.Delete(id);
  return out;
}

json Summary(const std::vector<Iteration>& its, int first, int count) {
  double c = 0, j = 0, g = 0, k = 0;
  long long captures = 0;
  int n = 0;
  for (const auto& it : its)
    if (it.index >= first && it.index < first + count) {
      c += it.capture;
      j += it.jacobian;
      g += it.ground_truth;
      k += it.compute;
      captures += it.captures;
      ++n;
    }
  if (n == 0)
    Die("no iterations in [" + std::to_string(first) + ", " + std::to_string(first + count) + ")");
  const double total = c + j + g + k;
  const double per_it_rig = static_cast<double>(captures) / n / kRigRateHz;
  const double compute = k / n;
  return {{"iterations", json::array({first, first + count})},
          {"iterations_per_s", n / total},
          {"seconds_per_iteration",
           {{"capture", c / n},
            {"jacobian", j / n},
            {"ground_truth", g / n},
            {"compute", compute},
            {"total", total / n}}},
          {"share",
           {{"capture", c / total},
            {"jacobian", j / total},
            {"ground_truth", g / total},
            {"compute", k / total}}},
          {"captures_per_iteration", static_cast<double>(captures) / n},
          {"compute_share_at_15hz_rig", compute / (compute + per_it_rig)}};
}

// Early and late windows of `window` iterations that start at the same phase
// of both intervals (Jacobian every jacobian_interval, ground truth every
// ground_truth_interval), after the first iterations' set-up.
json Report(const std::string& name, const std::vector<Iteration>& its, int total, int window,
            int period, double wall_s, std::vector<std::string>* failures) {
  const int early =
      period;  // skips iteration 0 (support check, first ground truth) and the warm-up
  const int late = (total - window) / period * period;
  json r = {{"session", name},
            {"wall_s", wall_s},
            {"whole", Summary(its, 0, total)},
            {"early", Summary(its, early, window)},
            {"late", Summary(its, late, window)}};
  const double rate =
      r["late"]["iterations_per_s"].get<double>() / r["early"]["iterations_per_s"].get<double>();
  const double compute = r["early"]["seconds_per_iteration"]["compute"].get<double>() /
                         r["late"]["seconds_per_iteration"]["compute"].get<double>();
  r["late_vs_early_rate"] = rate;
  r["late_vs_early_compute_rate"] = compute;
  if (rate < kLateFloor)
    failures->push_back(name + ": late/early iteration rate " + std::to_string(rate) + " < " +
                        std::to_string(kLateFloor));
  if (compute < kComputeFloor)
    failures->push_back(name + ": late/early compute rate " + std::to_string(compute) + " < " +
                        std::to_string(kComputeFloor));
  return r;
}

int ParseInt(int argc, char** argv, int& i) {
  if (i + 1 >= argc) Die(std::string(argv[i]) + " needs a value");
  return std::atoi(argv[++i]);
}

}  // namespace

int main(int argc, char** argv) {
  // First, so that every thread this program starts inherits it (float_environment.h).
  sltune::core::FlushDenormals();
  int demo_iterations = 300, default_iterations = 1000, window = 50;
  double rate_hz = 60.0;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--demo-iterations")
      demo_iterations = ParseInt(argc, argv, i);
    else if (arg == "--default-iterations")
      default_iterations = ParseInt(argc, argv, i);
    else if (arg == "--window")
      window = ParseInt(argc, argv, i);
    else if (arg == "--rate-hz" && i + 1 < argc)
      rate_hz = std::atof(argv[++i]);
    else
      Die("usage: sltune_session_bench [--demo-iterations I] [--default-iterations J] [--window "
          "W] [--rate-hz R (0: no rate-limited session)]");
  }
  // Windows of whole ground-truth periods (50) hold the same phases early and late.
  window = std::max(50, window / 50 * 50);
  if (demo_iterations < 3 * window || default_iterations < 3 * window)
    Die("each session needs at least 3 windows of iterations");

  spdlog::set_default_logger(spdlog::stderr_logger_mt("bench"));
  spdlog::set_level(spdlog::level::warn);
  std::string dir_template = (std::filesystem::temp_directory_path() / "slts-XXXXXX").string();
  if (::mkdtemp(dir_template.data()) == nullptr) Die("mkdtemp failed");
  const std::filesystem::path dir = dir_template;
  std::vector<std::string> failures;
  json sessions = json::array();
  {
    sltune::server::DaemonOptions options;
    options.state_dir = dir / "state";
    options.max_running_virtual = 1;
    auto manager = SessionManager::Open(options);
    if (!manager.ok()) Die(manager.status().ToString());

    const v1::TuningSpec demo = sltune::client::DemoTuningSpec(demo_iterations, 1);  // `sltune demo`'s
    double wall = 0;
    auto its = RunSession(**manager, "demo", demo, &wall);
    sessions.push_back(Report("demo", its, demo_iterations, window, 50, wall, &failures));

    const json demo_whole = sessions.back()["whole"];  // a copy: sessions grows

    v1::TuningSpec paper;
    paper.set_iterations(default_iterations);
    its = RunSession(**manager, "default", paper, &wall);
    sessions.push_back(Report("default", its, default_iterations, window, 50, wall, &failures));

    if (rate_hz > 0) {
      char rig[64];
      std::snprintf(rig, sizeof(rig), "sim:board?rate_hz=%g", rate_hz);
      its = RunSession(**manager, "demo_at_rate", demo, &wall, rig);
      json r = Report("demo_at_rate", its, demo_iterations, window, 50, wall, &failures);
      long long captures = 0;
      for (const Iteration& it : its) captures += it.captures;
      const double captures_s = static_cast<double>(captures) / rate_hz;
      const double ratio = wall / captures_s;
      // At 15 Hz, without overlap: the captures' time plus the compute the demo session measured.
      const double per_it_15 = demo_whole["captures_per_iteration"].get<double>() / kRigRateHz;
      const double compute_15 = demo_whole["seconds_per_iteration"]["compute"].get<double>();
      r["rig"] = rig;
      r["rate_hz"] = rate_hz;
      r["captures"] = captures;
      r["captures_s"] = captures_s;
      r["wall_over_captures"] = ratio;
      r["wall_over_captures_goal"] = kWallOverCapturesGoal;
      r["goal_met"] = ratio <= kWallOverCapturesGoal;
      r["wall_over_captures_at_15hz_from_demo"] = (per_it_15 + compute_15) / per_it_15;
      if (!(ratio <= kWallOverCapturesCeiling))
        failures.push_back("demo_at_rate: wall / captures' time " + std::to_string(ratio) + " > " +
                           std::to_string(kWallOverCapturesCeiling));
      sessions.push_back(r);
    }
  }
  std::error_code ignored;
  std::filesystem::remove_all(dir, ignored);

  const json report = {
      {"bench", "session"},
      {"rig", "sim:board"},
      {"cpu", sltune::report::CpuModel()},
      {"hardware_threads", std::thread::hardware_concurrency()},
      {"rig_rate_hz_for_share", kRigRateHz},
      {"floors",
       {{"late_vs_early_rate", kLateFloor}, {"late_vs_early_compute_rate", kComputeFloor}}},
      {"sessions", sessions},
      {"failures", failures}};
  std::cout << report.dump(2) << std::endl;
  for (const auto& f : failures) std::cerr << "sltune_session_bench: FAILED: " << f << "\n";
  return failures.empty() ? 0 : 1;
}
