// Issue 29: a tuning session through the real GigE Vision stack against the
// same session on the virtual rig directly (tests/devices/genicam/
// virtual_genicam_rig.h: the virtual rig as the optics, an in-process Aravis
// fake camera streaming its images over GVSP on loopback, the GenICam camera
// software-triggered in the projector-camera rig), and the same through a
// lossy link. Prints JSON: held-out exact, captures, capture rate, the
// capture rate through the stack as a ratio of the direct one (both measured
// in this run), and per loss ratio the frames the camera dropped and grabbed
// again. With --table FILE also writes that as a page (docs/genicam.md).
//
//   sltune_genicam_bench [--preset balanced] [--scene board] [--iterations N]
//                        [--lost 0.0005,0.002,0.01] [--lost-iterations 30] [--table docs/genicam.md]
//
// The lost-packet runs are shorter (--lost-iterations): each frame with a
// lost packet costs the stream's frame retention or the frame timeout.
//
// Needs the GenICam backend; binds UDP 127.0.0.1:3956 (no other fake GigE
// Vision camera may run meanwhile).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "../devices/genicam/virtual_genicam_rig.h"
#include "sltune/core/presets.h"
#include "sltune/core/tuning.h"
#include "sltune/devices/hw/projector_camera_rig.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/rig.h"

namespace {

using sltune::devices::Rig;
namespace hw = sltune::devices::hw;
using Clock = std::chrono::steady_clock;

[[noreturn]] void Die(const std::string& message) {
  std::fprintf(stderr, "sltune_genicam_bench: %s\n", message.c_str());
  std::exit(1);
}

struct Run {
  std::string rig;
  int iterations = 0;
  double lost_ratio = 0;
  bool ok = false;
  std::string failure;
  double heldout_exact = 0;
  long long captures = 0;
  double capture_rate_hz = 0;  // the rig's: patterns / seconds inside captures
  double seconds = 0;          // the whole session
  long long dropped = 0, retried = 0;
};

Run RunSession(Rig& rig, const sltune::core::SessionSpec& spec) {
  Run run;
  run.rig = rig.Describe().spec;
  run.iterations = spec.iterations;
  const auto start = Clock::now();
  if (auto acquired = rig.Acquire("bench"); !acquired.ok()) Die(acquired.ToString());
  sltune::devices::RigImagingSystem system(rig, "bench");
  auto job = sltune::core::TuningJob::Create(spec, system);
  if (!job.ok()) Die(job.status().ToString());
  double exact = -1;
  (*job)->SetCallback([&](const sltune::core::IterationReport& r) {
    if (r.has_metrics) exact = r.heldout.exact;
  });
  const sltune::core::Status ran = (*job)->Run();
  run.ok = ran.ok();
  run.failure = ran.ok() ? "" : ran.message();
  run.heldout_exact = exact;
  run.captures = system.captures();
  const sltune::devices::CaptureStats stats = rig.capture_stats();
  run.capture_rate_hz = stats.rate_hz();
  run.dropped = stats.dropped;
  run.retried = stats.retried;
  (void)rig.Release("bench");
  run.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return run;
}

nlohmann::json ToJson(const Run& run) {
  return {{"rig", run.rig},         {"iterations", run.iterations}, {"lost_ratio", run.lost_ratio}, {"ok", run.ok},
          {"failure", run.failure}, {"heldout_exact", run.heldout_exact}, {"captures", run.captures},
          {"capture_rate_hz", run.capture_rate_hz}, {"seconds", run.seconds}, {"dropped", run.dropped},
          {"retried", run.retried}};
}

std::string Fixed(double value, int digits) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, value);
  return text;
}

std::string Table(const std::string& command, const std::string& scene, const Run& direct, const Run& shifted,
                  const Run& genicam, const std::vector<Run>& lossy) {
  std::ostringstream out;
  out << "# GenICam through GigE Vision: a session direct and through the stack\n\n"
      << "Written by `" << command
      << "` (tests/bench/genicam_bench.cc, in build/bin/ after a build with the GenICam backend and the "
         "benchmarks). The same session, same seed, on the virtual rig `sim:"
      << scene
      << "` directly, and on a `genicam:` rig whose camera is an Aravis fake GigE Vision camera in the bench's "
         "process streaming that virtual rig's images (Mono8, the virtual camera's own 8 bits) over GVCP/GVSP on "
         "loopback, software-triggered (docs/hardware.md, \"GenICam cameras\"). The two cannot match bit for bit: "
         "the GenICam rig's set-up (levels and latency flashes) makes captures of its own, which draw from the "
         "virtual rig's noise stream, so the sessions see different camera noise. The second row is the noise "
         "control: the same direct session after as many captures as that set-up makes; its distance from the "
         "first row is what noise alone does to held-out exact. Capture rates are the rigs' own (patterns per second inside captures); the ratio is measured in "
         "the same run. Lost-packet runs drop that share of GVSP packets (no resend); every frame with a lost "
         "packet is dropped by the camera and grabbed again, never handed to the optimiser; they are shorter "
         "sessions (each incomplete frame costs the stream's 100 ms frame retention or the 200 ms frame timeout), "
         "so their held-out exact is not comparable with the full runs'.\n\n"
      << "| rig | lost packets | iterations | held-out exact | captures | capture rate (Hz) | frames dropped and "
         "grabbed again | patterns retried | session (s) | result |\n"
      << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  auto row = [&](const std::string& name, const Run& run) {
    out << "| " << name << " | " << (run.lost_ratio > 0 ? Fixed(100 * run.lost_ratio, 2) + " %" : "0") << " | "
        << run.iterations << " | " << (run.heldout_exact >= 0 ? Fixed(run.heldout_exact, 3) : std::string("-")) << " | " << run.captures << " | " << Fixed(run.capture_rate_hz, 1) << " | "
        << run.dropped << " | " << run.retried << " | " << Fixed(run.seconds, 1) << " | "
        << (run.ok ? "finished" : "failed: " + run.failure) << " |\n";
  };
  row("`sim:" + scene + "` direct", direct);
  row("`sim:" + scene + "` direct, noise stream shifted", shifted);
  row("`genicam:` through GigE Vision", genicam);
  for (const Run& run : lossy) row("`genicam:` through GigE Vision", run);
  out << "\nCapture rate through the stack / direct: "
      << Fixed(direct.capture_rate_hz > 0 ? genicam.capture_rate_hz / direct.capture_rate_hz : 0, 3)
      << " (the triggered round trip per frame: GVCP command, the fake camera's poll, GVSP transfer).\n";
  return out.str();
}

}  // namespace

int main(int argc, char** argv) {
  std::string preset = "balanced", scene = "board", table;
  int iterations = 0, lost_iterations = 30;
  std::vector<double> lost = {0.0005, 0.002, 0.01};
  std::string command = "sltune_genicam_bench";
  for (int i = 1; i < argc; ++i) command += std::string(" ") + argv[i];
  for (int i = 1; i < argc; ++i) {
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) Die(std::string(argv[i]) + " needs a value");
      return argv[++i];
    };
    if (!std::strcmp(argv[i], "--preset")) preset = value();
    else if (!std::strcmp(argv[i], "--scene")) scene = value();
    else if (!std::strcmp(argv[i], "--iterations")) iterations = std::atoi(value().c_str());
    else if (!std::strcmp(argv[i], "--lost-iterations")) lost_iterations = std::atoi(value().c_str());
    else if (!std::strcmp(argv[i], "--table")) table = value();
    else if (!std::strcmp(argv[i], "--lost")) {
      lost.clear();
      std::stringstream list(value());
      for (std::string item; std::getline(list, item, ',');)
        if (!item.empty()) lost.push_back(std::atof(item.c_str()));
    } else {
      Die(std::string("unknown option ") + argv[i]);
    }
  }
  auto found = sltune::core::FindSessionPreset(preset);
  if (!found.ok()) Die(found.status().ToString());
  sltune::core::SessionSpec spec = found->Spec();
  if (iterations > 0) spec.iterations = iterations;

  auto open = [&]() {
    auto rig = sltune::devices::CreateRig("sim:" + scene);
    if (!rig.ok()) Die(rig.status().ToString());
    return std::move(*rig);
  };
  auto direct_rig = open();
  const Run direct = RunSession(*direct_rig, spec);
  auto through = [&](double ratio, const sltune::core::SessionSpec& with, long long* set_up_captures) {
    auto made = hw::testing::MakeVirtualGenicamRig(open(), ratio);
    if (!made.ok()) {  // a link too lossy for the rig's set-up is a result too
      Run failed;
      failed.rig = "genicam (set-up)";
      failed.iterations = with.iterations;
      failed.lost_ratio = ratio;
      failed.failure = "rig set-up: " + made.status().message();
      if (set_up_captures != nullptr) Die(made.status().ToString());
      return failed;
    }
    if (set_up_captures != nullptr) *set_up_captures = (*made)->renderer->capture_stats().frames;
    Run run = RunSession(*(*made)->rig, with);
    run.lost_ratio = ratio;
    return run;
  };
  long long set_up_captures = 0;
  const Run genicam = through(0, spec, &set_up_captures);
  // The noise control: the same session direct, after as many captures as
  // the GenICam rig's set-up made on its virtual rig (levels, latency
  // flashes), so that it meets the noise stream shifted as the GenICam
  // session did. Its distance from the first run is what noise alone does.
  auto shifted_rig = open();
  {
    if (auto acquired = shifted_rig->Acquire("shift"); !acquired.ok()) Die(acquired.ToString());
    const sltune::core::PatternSet flat(1, shifted_rig->Describe().projector_columns, 0.5f);
    for (long long i = 0; i < set_up_captures; ++i)
      if (auto captured = shifted_rig->Capture("shift", flat); !captured.ok()) Die(captured.status().ToString());
    (void)shifted_rig->Release("shift");
  }
  Run shifted = RunSession(*shifted_rig, spec);
  shifted.rig += " (noise shifted by " + std::to_string(set_up_captures) + " captures)";
  sltune::core::SessionSpec short_spec = spec;
  if (lost_iterations > 0) short_spec.iterations = lost_iterations;
  std::vector<Run> lossy;
  for (double ratio : lost) lossy.push_back(through(ratio, short_spec, nullptr));

  nlohmann::json out = {{"preset", preset}, {"scene", scene}, {"iterations", spec.iterations},
                        {"direct", ToJson(direct)}, {"direct_noise_shifted", ToJson(shifted)},
                        {"genicam", ToJson(genicam)}};
  out["capture_rate_ratio"] = direct.capture_rate_hz > 0 ? genicam.capture_rate_hz / direct.capture_rate_hz : 0.0;
  out["heldout_exact_difference"] = genicam.heldout_exact - direct.heldout_exact;
  out["heldout_exact_noise_difference"] = shifted.heldout_exact - direct.heldout_exact;
  for (const Run& run : lossy) out["lost"].push_back(ToJson(run));
  std::printf("%s\n", out.dump(2).c_str());
  if (!table.empty()) {
    std::ofstream file(table);
    file << Table(command, scene, direct, shifted, genicam, lossy);
    if (!file) Die("cannot write " + table);
  }
  return direct.ok && genicam.ok ? 0 : 1;
}
