// sltune-fig9: our own version of the paper's Fig. 9 table on the virtual rig.
//
// Codes (K = 4): MPS16, Hamiltonian, a la carte (model-based numerical SGD),
// auto-tuned by optical SGD on `board` for 0-tolerance and for L1. Decoders:
// ZNCC, ZNCC_5, ZNCC-NN_5 (for the fixed codes, the ZNCC-NN_5 weights are
// tuned with the patterns frozen, on `board`, from its through-the-rig ground
// truth). Scored on the `objects` scene, which no optimiser sees, against the
// simulator's truth; and the tuned codes' progress across iterations on
// `board` held-out rows and on `models` (paper Fig. 8).
//
// Usage: sltune-fig9 [--iterations N] [--out DIR] [--no-oracle]
//                    [--rig default|real] [--optimizer paper-mean|paper-sum]
// --rig real runs the same table on the real-like presets (board_real,
// objects_real, models_real: the same scenes on devices with defocus, an
// sRGB-like camera response, lens blur, vignetting, indirect light and more
// noise; docs/virtual-rig.md). --optimizer chooses RMSprop's starting mean
// square for every optimiser the run tunes with the paper's settings (the two
// optical SGD sessions, the oracle and the baselines' ZNCC-NN_5 decoders):
// paper-mean: 1 (TF1's start) on our loss, which is Eq. 16 divided by the V
// pixels of a minibatch; paper-sum: 1 / V^2, the same TF1 optimiser on the
// paper's plain sum (RMSprop is invariant to the gradient's scale except for
// this start and epsilon). a la carte keeps its own optimiser (start 0).
// Writes DIR/results.json, DIR/*.png and prints the markdown tables.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "sltune/core/alacarte.h"
#include "sltune/core/codes.h"
#include "sltune/core/evaluation.h"
#include "sltune/core/ground_truth.h"
#include "sltune/core/jacobian.h"
#include "sltune/core/tuning.h"
#include "sltune/devices/imaging_adapter.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/evaluation_truth.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/core/float_environment.h"
#include "sltune/report/line_plot.h"
#include "sltune/report/markdown.h"
#include "require.h"
#include "sltune/report/numbers.h"
#include "sltune/report/spectrum.h"

namespace {

using namespace sltune;
using Clock = std::chrono::steady_clock;

using tools::Require;

// A rig with its adapter, acquired for the whole run.
struct RigHandle {
  std::unique_ptr<devices::Rig> rig;
  std::unique_ptr<devices::RigImagingSystem> system;
  std::vector<float> truth;  // the simulator's truth (evaluation only), NaN where not valid
};

RigHandle OpenRig(std::unique_ptr<devices::Rig> rig) {
  RigHandle h;
  h.rig = std::move(rig);
  Require(h.rig->Acquire("fig9"), "acquire");
  h.system = std::make_unique<devices::RigImagingSystem>(*h.rig, "fig9");
  h.truth = Require(devices::sim::ValidTruthOf(*h.rig), "truth").column;
  return h;
}

RigHandle OpenPreset(const std::string& name) { return OpenRig(Require(devices::CreateRig("sim:" + name), name)); }

// A noise-free, 16-bit copy of a preset: the oracle's Jacobian is measured on
// it (simulator access, for the "model-free costs little" comparison only).
// A copy of a preset whose projector is linear (gamma 1): for the Hamiltonian
// diagnostic (simulator access, evaluation only).
std::unique_ptr<devices::Rig> LinearProjectorCopy(const std::string& name) {
  auto scene = Require(devices::sim::LoadScene(name), name);
  scene.projector.gamma = 1.0;
  return Require(devices::sim::CreateVirtualRig(scene, "sim:" + name + "-linear-projector"), "linear " + name);
}

std::unique_ptr<devices::Rig> NoiselessCopy(const std::string& name) {
  auto scene = Require(devices::sim::LoadScene(name), name);
  scene.camera.shot_noise = false;
  scene.camera.read_noise = 0.0;
  scene.camera.bits = 16;
  scene.projector.bits = 16;
  return Require(devices::sim::CreateVirtualRig(scene, "sim:" + name + "-noiseless"), "noiseless " + name);
}

// A curve of a plot: x and y values (its name is given where it is plotted).
using Curve = report::Series;

// A line plot of the named curves (sltune::report's axes, palette and legend), written to `path`.
void Plot(const std::string& path, const std::string& title, const std::vector<std::pair<std::string, Curve>>& curves,
          const std::string& x_label, const std::string& y_label) {
  report::LinePlot plot{title, x_label, y_label, false, {}};
  for (const auto& [name, c] : curves) plot.series.push_back({name, c.x, c.y});
  std::ofstream(path, std::ios::binary) << report::LinePlotPng(plot);
}

struct TunedRun {
  core::PatternSet patterns;
  core::Decoder decoder;
  Curve loss, board_exact, models_exact;
  std::vector<std::vector<float>> pattern_history;  // pattern 0, every few iterations
  double seconds = 0;
  core::PhaseTimes times;
  long long captures = 0;
};

// RMSprop's starting mean square equivalent to TF1's 1 on the plain sum of
// Eq. 16 over a minibatch of `rows` rows of `width` pixels (our loss is its
// mean: gradients 1 / V of the sum's).
double SumEquivalentMeanSquare(int rows, int width) {
  const double v = static_cast<double>(std::max(1, rows)) * width;
  return 1.0 / (v * v);
}

bool g_sum_optimizer = false;  // --optimizer paper-sum

TunedRun Tune(const std::string& penalty, int iterations, RigHandle& board, RigHandle& models, bool oracle,
              devices::Rig* noiseless_board) {
  core::SessionSpec spec;
  spec.penalty = penalty;
  spec.iterations = iterations;
  if (g_sum_optimizer) {
    const int h = board.system->height();
    const int train = h - static_cast<int>(std::lround(spec.holdout_fraction * h));
    spec.optimizer.rmsprop_initial_mean_square = SumEquivalentMeanSquare(
        static_cast<int>(std::lround(spec.minibatch_fraction * train)), board.system->width());
  }
  spec.eval_interval = std::max(1, iterations / 20);
  auto job = Require(core::TuningJob::Create(spec, *board.system), "tuning job");
  std::unique_ptr<devices::RigImagingSystem> oracle_system;
  if (oracle) {
    Require(noiseless_board->Acquire("oracle"), "acquire noiseless");
    oracle_system = std::make_unique<devices::RigImagingSystem>(*noiseless_board, "oracle");
    job->SetJacobianSource([&](const core::PatternSet& projected, std::span<const float> corr) {
      return core::AcquireJacobian(*oracle_system, projected, corr, spec.jacobian);
    });
  }
  TunedRun run;
  const int every = std::max(1, iterations / 200);
  job->SetCallback([&](const core::IterationReport& r) {
    run.loss.x.push_back(r.iteration);
    run.loss.y.push_back(r.loss);
    run.times.capture += r.times.capture;
    run.times.jacobian += r.times.jacobian;
    run.times.ground_truth += r.times.ground_truth;
    run.times.compute += r.times.compute;
    if (r.has_metrics) {
      run.board_exact.x.push_back(r.iteration);
      run.board_exact.y.push_back(r.heldout.exact);
      auto m = Require(core::Evaluate(*models.system, job->patterns(), job->decoder(), models.truth), "models");
      run.models_exact.x.push_back(r.iteration);
      run.models_exact.y.push_back(m.metrics.exact);
    }
    if (r.iteration % every == 0) {
      const auto p0 = job->patterns().pattern(0);
      run.pattern_history.emplace_back(p0.begin(), p0.end());
    }
  });
  const auto t0 = Clock::now();
  Require(job->Run(), "tuning " + penalty);
  run.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  run.patterns = job->patterns();
  run.decoder = job->decoder();
  run.captures = job->captures();
  if (oracle) Require(noiseless_board->Release("oracle"), "release noiseless");
  return run;
}

void WritePatternHistory(const std::string& path, const std::vector<std::vector<float>>& history) {
  if (history.empty()) return;
  const int rows = static_cast<int>(history.size()), cols = static_cast<int>(history[0].size());
  cv::Mat img(rows, cols, CV_8U);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) img.at<unsigned char>(r, c) = static_cast<unsigned char>(std::lround(255 * history[r][c]));
  cv::Mat big;
  cv::resize(img, big, cv::Size(cols, std::max(rows, 200)), 0, 0, cv::INTER_NEAREST);
  cv::imwrite(path, big);
}

void WritePatterns(const std::string& path, const core::PatternSet& p) {
  const int k = p.num_patterns(), n = p.num_columns(), band = 40;
  cv::Mat img(k * band, n, CV_8U);
  for (int i = 0; i < k; ++i)
    for (int r = 0; r < band; ++r)
      for (int c = 0; c < n; ++c) img.at<unsigned char>(i * band + r, c) = static_cast<unsigned char>(std::lround(255 * p.at(i, c)));
  cv::imwrite(path, img);
}

// Mean magnitude spectrum of the K patterns (report::MagnitudeSpectrum, the
// one `sltune patterns plot` draws), bins 1..N/2.
Curve Spectrum(const core::PatternSet& p) {
  const int n = p.num_columns();
  std::vector<double> mean(n / 2 + 1, 0.0);
  for (int k = 0; k < p.num_patterns(); ++k) {
    const std::vector<double> magnitude =
        report::MagnitudeSpectrum(p.values().subspan(static_cast<std::size_t>(k) * n, static_cast<std::size_t>(n)));
    for (int b = 1; b <= n / 2; ++b) mean[b] += magnitude[b] / p.num_patterns();
  }
  Curve c;
  for (int b = 1; b <= n / 2; ++b) {
    c.x.push_back(b);
    c.y.push_back(mean[b]);
  }
  return c;
}

// How much of [0, 1] a pattern set uses: min, 5th and 95th percentile, max of
// all K x N values.
nlohmann::json PatternRange(const core::PatternSet& p) {
  std::vector<float> v(p.values().begin(), p.values().end());
  std::sort(v.begin(), v.end());
  auto q = [&](double f) { return v[std::min(v.size() - 1, static_cast<std::size_t>(f * (v.size() - 1) + 0.5))]; };
  return {{"min", v.front()}, {"p05", q(0.05)}, {"p95", q(0.95)}, {"max", v.back()}};
}

}  // namespace

int main(int argc, char** argv) {
  // First, so that every thread this program starts inherits it (float_environment.h).
  sltune::core::FlushDenormals();
  int iterations = 1000;
  std::string out_dir = "fig9-out";
  bool oracle = true;
  std::string rig_kind = "default", optimizer = "paper-mean";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--iterations") && i + 1 < argc) iterations = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--out") && i + 1 < argc) out_dir = argv[++i];
    else if (!std::strcmp(argv[i], "--no-oracle")) oracle = false;
    else if (!std::strcmp(argv[i], "--rig") && i + 1 < argc) rig_kind = argv[++i];
    else if (!std::strcmp(argv[i], "--optimizer") && i + 1 < argc) optimizer = argv[++i];
    else {
      std::cerr << "usage: sltune-fig9 [--iterations N (1..100000)] [--out DIR] [--no-oracle] [--rig default|real] "
                   "[--optimizer paper-mean|paper-sum]\n";
      return 2;
    }
  }
  if (rig_kind != "default" && rig_kind != "real") {
    std::cerr << "--rig must be default or real, got " << rig_kind << "\n";
    return 2;
  }
  if (optimizer != "paper-mean" && optimizer != "paper-sum") {
    std::cerr << "--optimizer must be paper-mean or paper-sum, got " << optimizer << "\n";
    return 2;
  }
  g_sum_optimizer = optimizer == "paper-sum";
  const std::string suffix = rig_kind == "real" ? "_real" : "";
  const std::string board_name = "board" + suffix, objects_name = "objects" + suffix, models_name = "models" + suffix;
  if (iterations < 1 || iterations > 100000) {
    std::cerr << "--iterations must be in [1, 100000], got " << iterations << "\n";
    return 2;
  }
  std::filesystem::create_directories(out_dir);
  const auto t_all = Clock::now();

  RigHandle board = OpenPreset(board_name);
  RigHandle objects = OpenPreset(objects_name);
  RigHandle models = OpenPreset(models_name);
  const int n_cols = board.system->num_columns();
  const int k = 4;

  // Ground truth of the training board, through the rig (what the decoders of
  // the fixed codes are tuned on; never the simulator's truth).
  const auto board_gt = Require(core::AcquireGroundTruth(*board.system, core::GroundTruthSpec::Default(n_cols)), "gt");

  std::map<std::string, core::PatternSet> codes;
  codes.emplace("MPS16", Require(core::MakeMicroPhaseShift(core::MicroPhaseShiftSpec::Mps16(n_cols)), "mps"));
  codes.emplace("Hamiltonian", Require(core::MakeHamiltonian({n_cols, k}), "hamiltonian"));
  core::AlaCarteSpec alc;
  alc.num_patterns = k;
  alc.num_columns = n_cols;
  codes.emplace("a la carte", Require(core::MakeAlaCarte(alc), "a la carte"));

  std::unique_ptr<devices::Rig> noiseless = oracle ? NoiselessCopy(board_name) : nullptr;
  std::map<std::string, TunedRun> tuned;
  tuned.emplace("auto-tuned (0-tol)", Tune("tol:0", iterations, board, models, false, nullptr));
  tuned.emplace("auto-tuned (L1)", Tune("l1", iterations, board, models, false, nullptr));
  if (oracle) tuned.emplace("oracle Jacobian (0-tol)", Tune("tol:0", iterations, board, models, true, noiseless.get()));

  // The table.
  const char* decoders[] = {"zncc", "zncc5", "zncc-nn5"};
  nlohmann::json results;
  std::map<std::string, std::map<std::string, core::CorrespondenceMetrics>> table;
  auto evaluate = [&](const std::string& row, const core::PatternSet& pats, const core::Decoder* trained) {
    for (const char* d : decoders) {
      const auto spec = Require(core::DecoderSpec::Parse(d), d);
      core::Decoder dec = Require(core::Decoder::Create(spec, k), d);
      if (spec.kind == core::DecoderKind::kZnccNN) {
        if (trained) {
          dec = *trained;
        } else {
          core::DecoderTuningSpec dts;
          dts.decoder = spec;
          if (g_sum_optimizer)
            dts.optimizer.rmsprop_initial_mean_square = SumEquivalentMeanSquare(
                static_cast<int>(std::lround(dts.minibatch_fraction * board.system->height())), board.system->width());
          dec = Require(core::TuneDecoder(*board.system, pats, board_gt.column, dts), std::string("tune decoder ") + row);
        }
      }
      auto r = Require(core::Evaluate(*objects.system, pats, dec, objects.truth), "evaluate " + row);
      table[row][d] = r.metrics;
      results["table"][row][d] = {{"exact", r.metrics.exact}, {"within1", r.metrics.within1},
                                  {"mean_abs_error", r.metrics.mean_abs_error}, {"valid_pixels", r.metrics.valid_pixels}};
    }
  };
  for (const auto& [name, pats] : codes) evaluate(name, pats, nullptr);
  for (const auto& [name, run] : tuned) evaluate(name, run.patterns, &run.decoder);

  // Markdown.
  const std::vector<std::string> order = {"MPS16", "Hamiltonian", "a la carte", "auto-tuned (0-tol)", "auto-tuned (L1)",
                                          "oracle Jacobian (0-tol)"};
  // One metric per code and decoder, as a markdown table.
  auto print_table = [&](const char* caption, const char* format, double core::CorrespondenceMetrics::*metric,
                         double scale) {
    std::vector<std::vector<std::string>> rows = {{"code", "ZNCC", "ZNCC_5", "ZNCC-NN_5"}};
    for (const auto& row : order)
      if (table.count(row)) {
        rows.push_back({row});
        for (const char* d : {"zncc", "zncc5", "zncc-nn5"})
          rows.back().push_back(report::Printed(format, scale * (table[row][d].*metric)));
      }
    std::printf("\n%s\n\n%s", caption, report::MarkdownTable(rows).c_str());
  };
  print_table("pixels with no error (objects scene)", "%.1f%%", &core::CorrespondenceMetrics::exact, 100);
  print_table("average correspondence error, columns (objects scene)", "%.2f",
              &core::CorrespondenceMetrics::mean_abs_error, 1);

  // The targets.
  double best_exact = 0, best_mean = 1e300;
  for (const char* base : {"MPS16", "Hamiltonian", "a la carte"})
    for (const char* d : decoders) {
      best_exact = std::max(best_exact, table[base][d].exact);
      best_mean = std::min(best_mean, table[base][d].mean_abs_error);
    }
  const double exact_ratio = table["auto-tuned (0-tol)"]["zncc-nn5"].exact / best_exact;
  const double mean_ratio = table["auto-tuned (L1)"]["zncc-nn5"].mean_abs_error / best_mean;
  bool neighbourhood_helps = true;
  for (const auto& [row, cols] : table)
    neighbourhood_helps = neighbourhood_helps && cols.at("zncc5").exact > cols.at("zncc").exact;
  results["targets"] = {{"exact_ratio_to_best_baseline", exact_ratio}, {"mean_error_ratio_to_best_baseline", mean_ratio},
                        {"neighbourhood_improves_every_code", neighbourhood_helps}};
  std::printf("\ntargets: 0-tol ZNCC-NN_5 exact / best baseline = %.3f (>= 1.15); L1 ZNCC-NN_5 mean error / best "
              "baseline = %.3f (<= 0.8); ZNCC_5 beats ZNCC on every code: %s\n",
              exact_ratio, mean_ratio, neighbourhood_helps ? "yes" : "no");
  if (tuned.count("oracle Jacobian (0-tol)")) {
    const double r = table["auto-tuned (0-tol)"]["zncc-nn5"].exact / table["oracle Jacobian (0-tol)"]["zncc-nn5"].exact;
    results["targets"]["optical_over_oracle_exact"] = r;
    std::printf("optical / oracle exact fraction (ZNCC-NN_5) = %.3f (>= 0.9)\n", r);
  }

  // Diagnostic for the neighbourhood target: the fixed codes under ZNCC and
  // ZNCC_5 on the same test scene with a linear projector (gamma 1). The
  // Hamiltonian code is piecewise linear, so an uncorrected projector gamma
  // gamma bends every ramp: a pixel a fraction f along an edge of the curve
  // shows f^gamma, which ZNCC (invariant to gain and offset only) reads as
  // f^gamma, a systematic error of |f - f^gamma| edges (mean 1/2 - 1/(gamma+1)
  // edges over uniform f) that no averaging over neighbours removes.
  {
    auto linear = OpenRig(LinearProjectorCopy(objects_name));
    const auto scene = Require(devices::sim::LoadScene(objects_name), objects_name);
    const double g = scene.projector.gamma, edge = static_cast<double>(n_cols) / 12.0;  // K = 4: 12 segments
    results["diagnostics"]["hamiltonian"]["projector_gamma"] = g;
    results["diagnostics"]["hamiltonian"]["predicted_gamma_bias_mean_columns"] = (0.5 - 1.0 / (g + 1.0)) * edge;
    for (const auto& [name, pats] : codes)
      for (const char* d : {"zncc", "zncc5"}) {
        const auto spec = Require(core::DecoderSpec::Parse(d), d);
        auto r = Require(core::Evaluate(*linear.system, pats, Require(core::Decoder::Create(spec, k), d), linear.truth),
                         "linear-projector " + name);
        results["diagnostics"]["linear_projector_objects"][name][d] = {
            {"exact", r.metrics.exact}, {"within1", r.metrics.within1}, {"mean_abs_error", r.metrics.mean_abs_error}};
        std::printf("linear projector, %s + %s: exact %.1f%%, mean error %.2f\n", name.c_str(), d, 100 * r.metrics.exact,
                    r.metrics.mean_abs_error);
      }
    Require(linear.rig->Release("fig9"), "release linear");
  }
  results["settings"] = {{"rig", rig_kind}, {"tuning_scene", board_name}, {"test_scene", objects_name},
                         {"curve_scene", models_name}, {"optimizer", optimizer}};
  {
    core::SessionSpec ss;
    core::DecoderTuningSpec ds;
    const int h = board.system->height(), w = board.system->width();
    const int train = h - static_cast<int>(std::lround(ss.holdout_fraction * h));
    results["settings"]["rmsprop_initial_mean_square_sessions"] =
        g_sum_optimizer ? SumEquivalentMeanSquare(static_cast<int>(std::lround(ss.minibatch_fraction * train)), w)
                        : ss.optimizer.rmsprop_initial_mean_square;
    results["settings"]["rmsprop_initial_mean_square_baseline_decoders"] =
        g_sum_optimizer ? SumEquivalentMeanSquare(static_cast<int>(std::lround(ds.minibatch_fraction * h)), w)
                        : ds.optimizer.rmsprop_initial_mean_square;
  }

  for (const auto& [name, pats] : codes) results["codes"][name]["pattern_range"] = PatternRange(pats);

  // Timing and captures of the tuning runs, against the paper's schedule.
  for (const auto& [name, run] : tuned) {
    const int gt_patterns = core::GroundTruthSpec::Default(n_cols).num_patterns();
    const double paper = k + k * (7.0 + 1) / 15 + gt_patterns / 50.0;
    results["runs"][name] = {{"seconds", run.seconds}, {"capture_s", run.times.capture}, {"jacobian_s", run.times.jacobian},
                             {"ground_truth_s", run.times.ground_truth}, {"compute_s", run.times.compute},
                             {"captures", run.captures}, {"captures_per_iteration", static_cast<double>(run.captures) / iterations},
                             {"paper_schedule_captures_per_iteration", paper}};
    results["runs"][name]["pattern_range"] = PatternRange(run.patterns);
    std::printf("%s: %.1f s (capture %.1f, Jacobian %.1f, ground truth %.1f, compute %.1f), %.2f captures/iteration "
                "(paper schedule %.2f)\n",
                name.c_str(), run.seconds, run.times.capture, run.times.jacobian, run.times.ground_truth, run.times.compute,
                static_cast<double>(run.captures) / iterations, paper);
  }

  // Figures.
  std::vector<std::pair<std::string, Curve>> losses, board_curves, model_curves;
  for (const auto& [name, run] : tuned) {
    losses.push_back({name, run.loss});
    board_curves.push_back({name, run.board_exact});
    model_curves.push_back({name, run.models_exact});
    std::string file = name;
    std::replace_if(file.begin(), file.end(), [](char c) { return !std::isalnum(static_cast<unsigned char>(c)); }, '_');
    WritePatternHistory(out_dir + "/evolution_" + file + ".png", run.pattern_history);
    WritePatterns(out_dir + "/patterns_" + file + ".png", run.patterns);
  }
  for (const auto& [name, pats] : codes) {
    std::string file = name;
    std::replace_if(file.begin(), file.end(), [](char c) { return !std::isalnum(static_cast<unsigned char>(c)); }, '_');
    WritePatterns(out_dir + "/patterns_" + file + ".png", pats);
  }
  Plot(out_dir + "/loss.png", "optical SGD training loss (board)", losses, "iteration", "training loss");
  // Baselines' levels as flat lines (ZNCC_5 on each scene), as in Fig. 8.
  for (const auto& [name, pats] : codes) {
    auto b = Require(core::Evaluate(*models.system, pats, Require(core::Decoder::Create({core::DecoderKind::kZncc, 5}, k), "d"),
                                    models.truth), "models baseline");
    Curve flat;
    flat.x = {0.0, static_cast<double>(iterations)};
    flat.y = {b.metrics.exact, b.metrics.exact};
    model_curves.push_back({name + " & ZNCC_5", flat});
  }
  Plot(out_dir + "/exact_board_heldout.png", "pixels with no error: board, held-out rows", board_curves, "iteration",
       "pixels with no error (fraction)");
  Plot(out_dir + "/exact_models.png", "pixels with no error: models (never trained on)", model_curves, "iteration",
       "pixels with no error (fraction)");
  Plot(out_dir + "/spectra.png", "mean magnitude spectrum of the tuned patterns",
       {{"0-tolerance", Spectrum(tuned.at("auto-tuned (0-tol)").patterns)},
        {"L1", Spectrum(tuned.at("auto-tuned (L1)").patterns)}},
       "frequency bin (cycles per N columns)", "mean |DFT|");
  results["iterations"] = iterations;
  results["total_seconds"] = std::chrono::duration<double>(Clock::now() - t_all).count();
  std::ofstream(out_dir + "/results.json") << results.dump(2) << "\n";
  std::printf("\nwrote %s/results.json and figures (total %.0f s)\n", out_dir.c_str(),
              std::chrono::duration<double>(Clock::now() - t_all).count());
  return 0;
}
