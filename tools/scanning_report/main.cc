// sltune-scanning-report: regenerates docs/scanning.md and its pictures
// (issue 16, section 4): what the tuned patterns buy, in millimetres.
// Its parts: calibration.cc (step 1), runs.cc (steps 2 and 3, and one rig's
// run), figures.cc (step 4), page.cc (step 5), this file (options, the run
// over the rigs, results.json); report.h declares what they share.
//
// For each rig (default: sim:calib, sim:board, sim:objects; real: their
// _real presets), in-process like sltune-fig9 (no daemon):
//  1. calibrates through the rig by the daemon's own loop
//     (devices::CalibrateThroughRig, as `sltune calibrate`): every scripted pose
//     of the calibration scene captured by devices::CaptureCalibrationPose
//     (lit image, Gray + phase shift along columns and rows, projector corners
//     by local homographies) and kept only if scan::AssessPose finds that it
//     adds something, then scan::Calibrate over the kept ones. Never the
//     simulator's geometry; that is only read afterwards to report the
//     calibration's error.
//  2. builds K = 4 codes: auto-tuned by optical SGD on the board (tol:0, with
//     its jointly trained ZNCC-NN_5), MPS16, Hamiltonian and a la carte, and
//     for each fixed code a ZNCC-NN_5 tuned on the board with the patterns
//     frozen, from the board's through-the-rig ground truth (as sltune-fig9);
//  3. scans the objects scene with every (code, decoder in {ZNCC_5,
//     ZNCC-NN_5}) by the daemon's own pipeline (devices::ScanThroughRig: K
//     captures, core::Decode, core::RefineColumns, scan::Triangulate through
//     the calibration of step 1), then scan::EncodePly and
//     cloud.ply written to a scratch directory, timed from the start of the
//     capture to the written file; scored by scan::ScoreDepth against the
//     simulator's depth over the pixels it marks valid;
//  4. draws the depth-error maps and the cloud previews (sltune::report);
//  5. writes the page (prose below, figures formatted from the results) and
//     OUT/results.json with every number.
//
// Usage: sltune-scanning-report [--out DIR] [--page FILE] [--iterations N]
//                               [--quick] [--rig default|real|both]
//                               [--poses N] [--scratch DIR]
// --poses N: calibrate on the first N scripted poses only (default: all of
// them; --quick: 4). --scratch DIR: where the clouds are written (default: a
// temporary directory, removed at the end).

#include <stdlib.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "report.h"
#include "sltune/core/float_environment.h"
#include "sltune/report/files.h"
#include "sltune/report/machine.h"
#include "sltune/report/numbers.h"

namespace {

using namespace sltune::scanning_report;
namespace report = sltune::report;
namespace scan = sltune::scan;

void Usage() {
  std::cerr << "usage: sltune-scanning-report [--out DIR] [--page FILE] [--iterations N "
               "(1..100000)] [--quick] [--rig default|real|both] [--poses N] [--scratch DIR] "
               "[--codes-from DIR]\n";
}

struct Options {
  Settings settings;
  std::string out_dir = "scanning-report-out", page, rig = "both", scratch;
  std::string invocation = "sltune-scanning-report";
};

// The options, or the exit code (2) after saying what is wrong.
std::optional<Options> ParseOptions(int argc, char** argv) {
  Options o;
  Settings& settings = o.settings;
  bool iterations_given = false;
  int poses_arg = 0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--iterations") && i + 1 < argc) {
      settings.iterations = std::atoi(argv[++i]);
      iterations_given = true;
    } else if (!std::strcmp(argv[i], "--out") && i + 1 < argc) {
      o.out_dir = argv[++i];
    } else if (!std::strcmp(argv[i], "--page") && i + 1 < argc) {
      o.page = argv[++i];
    } else if (!std::strcmp(argv[i], "--rig") && i + 1 < argc) {
      o.rig = argv[++i];
    } else if (!std::strcmp(argv[i], "--scratch") && i + 1 < argc) {
      o.scratch = argv[++i];
    } else if (!std::strcmp(argv[i], "--codes-from") && i + 1 < argc) {
      settings.codes_from = argv[++i];
    } else if (!std::strcmp(argv[i], "--poses") && i + 1 < argc) {
      poses_arg = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--quick")) {
      settings.quick = true;
    } else {
      Usage();
      return std::nullopt;
    }
  }
  if (o.rig != "default" && o.rig != "real" && o.rig != "both") {
    std::cerr << "--rig must be default, real or both, got " << o.rig << "\n";
    return std::nullopt;
  }
  if (settings.quick) {
    if (!iterations_given) settings.iterations = 50;
    settings.decoder_iterations = 50;
    settings.alacarte_iterations = 50;
    settings.max_poses = 4;
  }
  if (poses_arg != 0) {
    if (poses_arg < 3 || poses_arg > 1000) {
      std::cerr << "--poses must be in [3, 1000], got " << poses_arg << "\n";
      return std::nullopt;
    }
    settings.max_poses = poses_arg;
  }
  if (settings.iterations < 1 || settings.iterations > 100000) {
    std::cerr << "--iterations must be in [1, 100000], got " << settings.iterations << "\n";
    return std::nullopt;
  }
  if (o.page.empty()) o.page = (std::filesystem::path(o.out_dir) / "scanning.md").string();
  for (int i = 1; i < argc; ++i) o.invocation += std::string(" ") + argv[i];
  return o;
}

// Where the clouds go: the --scratch folder, or a new temporary one (empty = none could be made).
std::filesystem::path ScratchDirectory(const std::string& given) {
  if (!given.empty()) {
    Require(report::MakeDirectories(given), "scratch directory");
    return given;
  }
  std::string name =
      (std::filesystem::temp_directory_path() / "sltune-scanning-report-XXXXXX").string();
  if (!mkdtemp(name.data())) {
    std::perror("mkdtemp");
    return {};
  }
  return name;
}

json ResultsJson(const std::vector<RigRun>& runs, const Settings& settings, const RunFacts& facts) {
  json results;
  for (const RigRun& run : runs) results["rigs"][run.names.key] = run.j;
  results["settings"] = {{"K", kPatterns},
                         {"penalty", "tol:0"},
                         {"iterations", settings.iterations},
                         {"decoder_iterations", settings.decoder_iterations},
                         {"alacarte_iterations", settings.alacarte_iterations},
                         {"max_calibration_poses", settings.max_poses},
                         {"quick", settings.quick},
                         {"error_map_scale_mm", kErrorScaleMm},
                         {"subcolumn", "parabola (core::SubcolumnOptions default)"},
                         {"triangulation",
                          {{"min_cos_incidence", scan::TriangulationOptions{}.min_cos_incidence},
                           {"newton_steps", scan::TriangulationOptions{}.newton_steps},
                           {"min_depth_m", scan::TriangulationOptions{}.min_depth_m},
                           {"max_depth_m", scan::TriangulationOptions{}.max_depth_m}}}};
  results["machine"] = {{"cpu", facts.cpu}, {"nproc", facts.cores}};
  results["date"] = facts.date;
  results["command"] = facts.invocation;
  results["total_seconds"] = facts.total_seconds;
  return results;
}

std::vector<RigNames> RigsOf(const std::string& rig) {
  std::vector<RigNames> rigs;
  if (rig != "real") rigs.push_back({"default", "default rig", "calib", "board", "objects"});
  if (rig != "default")
    rigs.push_back({"real", "real-like rig", "calib_real", "board_real", "objects_real"});
  return rigs;
}

}  // namespace

int main(int argc, char** argv) {
  // First, so that every thread this program starts inherits it (float_environment.h).
  sltune::core::FlushDenormals();
  const std::optional<Options> options = ParseOptions(argc, argv);
  if (!options) return 2;
  const Settings& settings = options->settings;
  const std::filesystem::path out_dir = options->out_dir, page = options->page;
  Require(report::MakeDirectories(out_dir), "output directory");
  if (page.has_parent_path())
    Require(report::MakeDirectories(page.parent_path()), "page directory");
  const std::filesystem::path scratch = ScratchDirectory(options->scratch);
  if (scratch.empty()) return 1;

  const auto t_all = Clock::now();
  RunFacts facts{options->invocation,
                 report::UtcDate(std::chrono::duration_cast<std::chrono::milliseconds>(
                                     std::chrono::system_clock::now().time_since_epoch())
                                     .count()),
                 report::CpuModel(), report::UsableCores(), 0};
  std::vector<RigRun> runs;
  for (const RigNames& names : RigsOf(options->rig))
    runs.push_back(RunRig(names, settings, out_dir, scratch));
  facts.total_seconds = SecondsBetween(t_all, Clock::now());
  WriteOrExit(out_dir / "results.json", ResultsJson(runs, settings, facts).dump(2) + "\n");
  WriteOrExit(page, PageText(page, out_dir, runs, settings, facts));
  if (options->scratch.empty()) std::filesystem::remove_all(scratch);
  std::printf("\nwrote %s, %s/results.json and pictures (total %.0f s)\n", page.c_str(),
              out_dir.c_str(), facts.total_seconds);
  return 0;
}
