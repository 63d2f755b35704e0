// Steps 2 to 4 of sltune-scanning-report on one rig: the codes and their
// decoders tuned on the board, the objects scene scanned by the daemon's own
// pipeline and scored against the simulator's depth, and the pictures.
#include <algorithm>
#include <cmath>
#include <limits>

#include "report.h"
#include "sltune/core/alacarte.h"
#include "sltune/core/codes.h"
#include "sltune/core/own_code.h"
#include "sltune/core/decode.h"
#include "sltune/core/evaluation.h"
#include "sltune/core/ground_truth.h"
#include "sltune/core/tuning.h"
#include "sltune/devices/scan_pipeline.h"
#include "sltune/devices/sim/evaluation_truth.h"
#include "sltune/report/files.h"
#include "sltune/report/numbers.h"
#include "sltune/scan/normals.h"
#include "sltune/scan/scan_outputs.h"

namespace sltune::scanning_report {
namespace {

// A rig acquired for the whole run, with its adapter.
struct RigHandle {
  std::unique_ptr<devices::Rig> rig;
  std::unique_ptr<devices::RigImagingSystem> system;
};

RigHandle OpenPreset(const std::string& name) {
  RigHandle h;
  h.rig = Require(devices::CreateRig("sim:" + name), name);
  Require(h.rig->Acquire(kOwner), "acquire " + name);
  h.system = std::make_unique<devices::RigImagingSystem>(*h.rig, kOwner);
  return h;
}

Code TuneSession(RigHandle& board, const Settings& settings, const std::string& rig_key) {
  core::SessionSpec spec;  // the paper's settings (SessionSpec defaults), as sltune-fig9
  spec.penalty = "tol:0";
  spec.iterations = settings.iterations;
  spec.eval_interval = std::max(1, settings.iterations / 20);
  auto job = Require(core::TuningJob::Create(spec, *board.system), "tuning job");
  Code code;
  code.name = "auto-tuned";
  code.file = "autotuned";
  json curve = json::array();
  const int report_every = std::max(1, settings.iterations / 10);
  const auto t0 = Clock::now();
  job->SetCallback([&](const core::IterationReport& r) {
    if (r.has_metrics)
      curve.push_back({{"iteration", r.iteration},
                       {"heldout_exact", r.heldout.exact},
                       {"heldout_mean_abs_error", r.heldout.mean_abs_error}});
    if ((r.iteration + 1) % report_every == 0) {
      std::printf("[%s] tuning: iteration %d / %d, loss %.4f (%.0f s)\n", rig_key.c_str(),
                  r.iteration + 1, settings.iterations, r.loss, SecondsBetween(t0, Clock::now()));
      std::fflush(stdout);
    }
  });
  Require(job->Run(), "tuning session");
  code.tuning_seconds = SecondsBetween(t0, Clock::now());
  code.patterns = job->patterns();
  code.nn = job->decoder();
  code.info = {{"penalty", spec.penalty},
               {"iterations", spec.iterations},
               {"seconds", code.tuning_seconds},
               {"captures", job->captures()},
               {"heldout_curve", curve}};
  return code;
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// The points more than 10 mm off in a w-wide scan with `error_mm` (NaN: no
// point or no truth): their number, how many lie in patches, their depth
// against the truth's, and the column most of them were decoded to.
ScanResult::Outliers OutlierFacts(const std::vector<float>& error_mm, const std::vector<float>& depth_m,
                                  const std::vector<float>& truth_depth, const std::vector<float>& columns,
                                  int width) {
  ScanResult::Outliers o;
  auto off = [&](std::size_t i) { return std::isfinite(error_mm[i]) && error_mm[i] > 10.0f; };
  std::vector<double> point_depth, true_depth;
  std::map<int, long long> by_column;
  const std::size_t n = error_mm.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (!off(i)) continue;
    ++o.count;
    const std::size_t x = i % static_cast<std::size_t>(width);
    const bool patch = (x > 0 && off(i - 1)) || (x + 1 < static_cast<std::size_t>(width) && off(i + 1)) ||
                       (i >= static_cast<std::size_t>(width) && off(i - width)) ||
                       (i + width < n && off(i + width));
    o.in_patches += patch;
    point_depth.push_back(depth_m[i]);
    true_depth.push_back(truth_depth[i]);
    if (std::isfinite(columns[i])) ++by_column[static_cast<int>(std::lround(columns[i]))];
  }
  o.point_depth_m = Median(std::move(point_depth));
  o.true_depth_m = Median(std::move(true_depth));
  for (const auto& [column, count] : by_column)
    if (count > o.at_commonest) o.commonest_column = column, o.at_commonest = count;
  return o;
}

ScanResult Scan(RigHandle& objects, const scan::Calibration& calibration, const Code& code,
                const std::string& dec_name, const core::ColumnDecoder& decoder,
                const std::vector<float>& truth_depth, const std::vector<float>& truth_column,
                const std::filesystem::path& scratch, bool preview) {
  ScanResult r;
  r.code = code.name;
  r.decoder = dec_name;
  const std::filesystem::path dir = scratch / (code.file + "_" + dec_name);
  Require(report::MakeDirectories(dir), "scratch directory");

  const auto t0 = Clock::now();
  // The daemon's Scan pipeline with its default options (the lit check on,
  // with the camera's quantisation floor, as the daemon's Scan sets it).
  devices::ScanOptions options;
  options.camera_bits = objects.rig->Describe().bit_depth;
  const devices::RigScan scanned =
      Require(devices::ScanThroughRig(*objects.system, code.patterns, decoder, calibration, options),
              "scan " + code.name);
  const auto t4 = Clock::now();
  const scan::DepthMap& depth = scanned.depth;
  const std::vector<float>& columns = scanned.column;
  // As the daemon and `sltune scan` write it: with the normals.
  const std::vector<cv::Point3f> normals = Require(scan::EstimateNormals(depth), "normals");
  const std::string ply = Require(scan::EncodePly(depth, scanned.intensity, normals), "encode PLY");
  WriteOrExit(dir / "cloud.ply", ply);
  const auto t5 = Clock::now();
  r.capture_s = scanned.timings.capture_s;
  r.decode_s = scanned.timings.decode_s;
  r.triangulate_s = scanned.timings.triangulate_s;
  r.ply_s = SecondsBetween(t4, t5);
  r.seconds = SecondsBetween(t0, t5);
  r.ply_bytes = static_cast<long long>(ply.size());
  r.counts = depth.counts;

  r.score = scan::ScoreDepth(depth.depth_m, truth_depth);
  r.error_mm.assign(truth_depth.size(), std::numeric_limits<float>::quiet_NaN());
  r.scored.assign(truth_depth.size(), 0);
  for (std::size_t i = 0; i < truth_depth.size(); ++i) {
    const double t = truth_depth[i];
    if (!std::isfinite(t)) continue;
    r.scored[i] = 1;
    const double z = depth.depth_m[i];
    if (!std::isfinite(z)) continue;
    const double e = std::abs(z - t);
    r.error_mm[i] = static_cast<float>(1000.0 * e);
    r.within_1mm += e <= 1e-3;
    r.within_half_percent += e <= 0.005 * t;
  }
  r.outliers = OutlierFacts(r.error_mm, depth.depth_m, truth_depth, columns, objects.system->width());
  {
    std::vector<double> column_errors;
    long long within = 0, scored = 0;
    for (std::size_t i = 0; i < truth_depth.size(); ++i) {
      if (!std::isfinite(truth_depth[i]) || !std::isfinite(truth_column[i])) continue;
      ++scored;
      if (!std::isfinite(columns[i])) continue;
      const double e = std::abs(static_cast<double>(columns[i]) - truth_column[i]);
      column_errors.push_back(e);
      within += e <= 1.0;
    }
    r.median_column_error = Median(std::move(column_errors));
    r.within_1_column = scored ? static_cast<double>(within) / scored : 0.0;
  }
  if (preview) r.preview_png = Require(scan::RenderCloudPreview(depth, {480, 360}), "preview");
  std::printf(
      "  %-12s %-9s median |error| %7.3f mm, within 1 mm %5.1f%%, within 0.5%% %5.1f%% (of valid), "
      "%lld points, %.2f s; median |column error| %.2f, within 1 column %.1f%%\n",
      code.name.c_str(), dec_name.c_str(), r.score.median_abs_error_mm,
      100 * r.within_1mm_of_valid(), 100 * r.within_half_percent_of_valid(), r.counts.points,
      r.seconds, r.median_column_error, 100 * r.within_1_column);
  std::fflush(stdout);
  return r;
}

json ScanJson(const ScanResult& r) {
  const auto& c = r.counts;
  return {{"median_abs_error_mm", r.score.median_abs_error_mm},
          {"valid_pixels", r.score.valid_pixels},
          {"scanned_valid_pixels", r.score.scanned},
          {"within_1mm_of_valid", r.within_1mm_of_valid()},
          {"within_half_percent_of_valid", r.within_half_percent_of_valid()},
          {"within_1mm_of_scanned", r.score.within_1mm},
          {"within_half_percent_of_scanned", r.score.within_half_percent},
          {"points", c.points},
          {"points_on_never_lit_pixels", r.score.points_off_truth},
          {"points_beyond_10mm", r.score.beyond_10mm},
          {"points_beyond_10mm_facts",
           {{"in_patches", r.outliers.in_patches},
            {"median_point_depth_m", std::isfinite(r.outliers.point_depth_m) ? json(r.outliers.point_depth_m) : json()},
            {"median_true_depth_m", std::isfinite(r.outliers.true_depth_m) ? json(r.outliers.true_depth_m) : json()},
            {"commonest_column", r.outliers.commonest_column},
            {"at_commonest_column", r.outliers.at_commonest}}},
          {"median_abs_column_error",
           std::isfinite(r.median_column_error) ? json(r.median_column_error) : json()},
          {"within_1_column_of_valid", r.within_1_column},
          {"counts",
           {{"decoded", c.decoded},
            {"points", c.points},
            {"unlit", c.unlit},
            {"inconsistent", c.inconsistent},
            {"undecided", c.undecided},
            {"grazing", c.grazing},
            {"behind", c.behind},
            {"out_of_range", c.out_of_range},
            {"outside_projector", c.outside_projector},
            {"unconverged", c.unconverged}}},
          {"seconds_capture_to_ply", r.seconds},
          {"phase_seconds",
           {{"capture", r.capture_s},
            {"decode", r.decode_s},
            {"triangulate", r.triangulate_s},
            {"encode_and_write_ply", r.ply_s}}},
          {"ply_bytes", r.ply_bytes}};
}

// MPS16, Hamiltonian and a la carte, each with a ZNCC-NN_5 tuned on the board
// with its patterns frozen, from the board's columns through the rig.
std::vector<Code> FixedCodes(RigHandle& board, const std::vector<float>& board_columns,
                             const Settings& settings, const std::string& rig_key) {
  const int n_cols = board.system->num_columns();
  std::vector<Code> codes;
  auto t = Clock::now();
  Code mps{"MPS16",
           "mps16",
           Require(core::MakeMicroPhaseShift(core::MicroPhaseShiftSpec::Mps16(n_cols)), "MPS16"),
           core::Decoder{},
           0,
           0,
           {}};
  mps.tuning_seconds = SecondsBetween(t, Clock::now());
  t = Clock::now();
  Code ham{"Hamiltonian",
           "hamiltonian",
           Require(core::MakeHamiltonian({n_cols, kPatterns}), "Hamiltonian"),
           core::Decoder{},
           0,
           0,
           {}};
  ham.tuning_seconds = SecondsBetween(t, Clock::now());
  core::AlaCarteSpec alc;
  alc.num_patterns = kPatterns;
  alc.num_columns = n_cols;
  alc.iterations = settings.alacarte_iterations;
  t = Clock::now();
  Code alacarte{"a la carte",
                "alacarte",
                Require(core::MakeAlaCarte(alc), "a la carte"),
                core::Decoder{},
                0,
                0,
                {}};
  alacarte.tuning_seconds = SecondsBetween(t, Clock::now());
  alacarte.info = {{"iterations", alc.iterations}};
  for (Code* c : {&mps, &ham, &alacarte}) {
    if (c->patterns.num_patterns() != kPatterns) {
      std::cerr << c->name << " has K = " << c->patterns.num_patterns() << ", not " << kPatterns
                << "\n";
      std::exit(1);
    }
    core::DecoderTuningSpec dts;  // ZNCC-NN_5, tol:0, the paper's RMSprop (as sltune-fig9)
    dts.iterations = settings.decoder_iterations;
    t = Clock::now();
    c->nn = Require(core::TuneDecoder(*board.system, c->patterns, board_columns, dts),
                    "tune decoder " + c->name);
    c->decoder_seconds = SecondsBetween(t, Clock::now());
    c->info["decoder_iterations"] = dts.iterations;
    c->info["decoder_seconds"] = c->decoder_seconds;
    std::printf("[%s] %s: ZNCC-NN_5 tuned in %.1f s\n", rig_key.c_str(), c->name.c_str(),
                c->decoder_seconds);
    std::fflush(stdout);
    codes.push_back(std::move(*c));
  }
  return codes;
}

// The floor the calibration sets: the simulator's own columns (no decoding
// error) triangulated through the fitted calibration, and through the true
// geometry (the triangulation's own error).
json TrueColumnsTriangulated(const RigHandle& objects, const devices::sim::Scene& objects_scene,
                             const scan::Calibration& fitted,
                             const std::vector<float>& truth_column,
                             const std::vector<float>& truth_depth, const std::string& rig_key) {
  json floor;
  const int w = objects.system->width(), h = objects.system->height();
  const scan::Calibration truth_cal = devices::sim::TrueCalibration(objects_scene, fitted.board);
  for (const auto& [key, cal] :
       {std::pair<std::string, const scan::Calibration*>{"fitted", &fitted},
        std::pair<std::string, const scan::Calibration*>{"truth", &truth_cal}}) {
    const scan::DepthMap m =
        Require(scan::Triangulate(*cal, truth_column, w, h), "triangulate the true columns");
    const scan::DepthScore sc = scan::ScoreDepth(m.depth_m, truth_depth);
    long long within = 0;
    for (std::size_t i = 0; i < truth_depth.size(); ++i)
      within += std::isfinite(truth_depth[i]) && std::isfinite(m.depth_m[i]) &&
                std::abs(m.depth_m[i] - truth_depth[i]) <= 1e-3;
    floor[key] = {{"median_abs_error_mm", sc.median_abs_error_mm},
                  {"scanned_valid_pixels", sc.scanned},
                  {"valid_pixels", sc.valid_pixels},
                  {"within_1mm_of_valid",
                   sc.valid_pixels ? static_cast<double>(within) / sc.valid_pixels : 0.0}};
    std::printf(
        "[%s] the simulator's columns through the %s calibration: median |error| %.3f mm, within 1 "
        "mm %.1f%%\n",
        rig_key.c_str(), key.c_str(), sc.median_abs_error_mm,
        100.0 * floor[key]["within_1mm_of_valid"].get<double>());
  }
  return floor;
}

// The auto-tuned code and the fixed codes' decoders, tuned on the board, and
// kept in the scratch folder for a later run.
void TuneCodes(const RigNames& names, const Settings& settings, const std::filesystem::path& scratch,
               RigRun* run) {
  RigHandle board = OpenPreset(names.board);
  const auto board_gt =
      Require(core::AcquireGroundTruth(*board.system,
                                       core::GroundTruthSpec::Default(board.system->num_columns())),
              "board ground truth");
  run->codes.push_back(TuneSession(board, settings, names.key));
  for (Code& c : FixedCodes(board, board_gt.column, settings, names.key))
    run->codes.push_back(std::move(c));
  Require(board.rig->Release(kOwner), "release " + names.board);
  for (const Code& c : run->codes) SaveCode(scratch / names.key, c);
  run->j["board_ground_truth_valid_pixels"] = board_gt.valid_pixels;
}

// The classic codes at their own K (issue 30): Gray without and with
// inverses matched by ZNCC_1 (its sharp bits: a wider neighbourhood smears
// them; ZNCC_5, the daemon's default, also shown), and Gray + phase shift
// decoded by its own phase, with and without inverses.
std::vector<ClassicScan> ScanClassicCodes(RigHandle& objects, const scan::Calibration& calibration,
                                          const std::vector<float>& truth_depth,
                                          const std::vector<float>& truth_column,
                                          const std::filesystem::path& scratch) {
  const int n = objects.system->num_columns();
  struct Entry {
    const char* name;
    const char* title;
    bool with_inverses;
    const char* decoder;
  };
  const Entry entries[] = {{"gray", "Gray", false, "zncc"},
                           {"gray", "Gray", false, "zncc5"},
                           {"gray", "Gray", true, "zncc"},
                           {"gray-ps", "Gray + phase shift", false, "own"},
                           {"gray-ps", "Gray + phase shift", true, "own"}};
  std::vector<ClassicScan> out;
  for (const Entry& e : entries) {
    core::OwnCode code = Require(core::OwnCodeOfName(e.name, n, 0), e.name);  // without inverses
    if (e.with_inverses) code.gray.inverse = code.gray_phase_shift.inverse = true;  // MakeOwnCode checks it
    Code c;
    c.name = e.title;
    c.file = std::string(e.name) + "_k" + std::to_string(code.num_patterns());
    c.patterns = Require(core::MakeOwnCode(code), e.name);
    const std::string decoder = e.decoder;
    const core::ColumnDecoder column_decoder =
        decoder == "own" ? core::ColumnDecoder(code)
                         : core::ColumnDecoder(Require(
                               core::Decoder::Create(Require(core::DecoderSpec::Parse(decoder), decoder),
                                                     code.num_patterns()),
                               decoder));
    ClassicScan scan{e.title, code.num_patterns(), decoder, {}};
    scan.result = Scan(objects, calibration, c, decoder, column_decoder, truth_depth, truth_column, scratch, false);
    out.push_back(std::move(scan));
  }
  return out;
}

}  // namespace

RigRun RunRig(const RigNames& names, const Settings& settings, const std::filesystem::path& out_dir,
              const std::filesystem::path& scratch) {
  RigRun run;
  run.names = names;
  const auto t0 = Clock::now();
  RigHandle objects = OpenPreset(names.objects);
  const auto objects_scene =
      Require(devices::sim::SceneOf(*objects.rig), "scene of " + names.objects);

  // 1. Calibration through the rig.
  run.calibration = CalibrateRig(names, settings.max_poses, objects_scene);

  // 2. The codes and their decoders, tuned on the board (or an earlier run's).
  if (!settings.codes_from.empty()) {
    for (const char* file : {"autotuned", "mps16", "hamiltonian", "alacarte"})
      run.codes.push_back(LoadCode(settings.codes_from / names.key, file));
    run.codes_source = "tuned by an earlier run of this program (" +
                       run.codes.front().info.value("tuned_at", std::string("at an unrecorded time")) +
                       ") and read back from its scratch folder (`--codes-from`)";
  } else {
    run.codes_source = "tuned in this run";
    TuneCodes(names, settings, scratch, &run);
  }

  // 3. Scans of the objects scene.
  const auto truth = Require(devices::sim::ValidTruthOf(*objects.rig), "truth of " + names.objects);
  const std::vector<float>& truth_depth = truth.depth;
  const core::Decoder zncc5 =
      Require(core::Decoder::Create(Require(core::DecoderSpec::Parse("zncc5"), "zncc5"), kPatterns),
              "zncc5");
  const std::vector<float>& truth_column = truth.column;
  run.floor = TrueColumnsTriangulated(objects, objects_scene, run.calibration.calibration,
                                      truth_column, truth_depth, names.key);
  run.calibration.report["true_columns_triangulated"] = run.floor;
  std::printf("[%s] scanning %s\n", names.key.c_str(), names.objects.c_str());
  for (const Code& c : run.codes) {
    run.scans[c.name]["zncc5"] = Scan(objects, run.calibration.calibration, c, "zncc5", zncc5,
                                      truth_depth, truth_column, scratch / names.key, false);
    run.scans[c.name]["zncc-nn5"] = Scan(objects, run.calibration.calibration, c, "zncc-nn5", c.nn,
                                         truth_depth, truth_column, scratch / names.key, true);
  }
  run.classic = ScanClassicCodes(objects, run.calibration.calibration, truth_depth, truth_column,
                                 scratch / names.key);
  Require(objects.rig->Release(kOwner), "release " + names.objects);

  // 4. Pictures.
  const int w = objects.system->width(), h = objects.system->height();
  run.errors_png = "errors_" + names.key + ".png";
  run.clouds_png = "clouds_" + names.key + ".png";
  WriteErrorGrid(out_dir / run.errors_png,
                 "|depth error| on " + names.objects + " (calibrated through the rig; K = 4)",
                 run.codes, run.scans, {"zncc5", "zncc-nn5"}, w, h);
  WritePreviewGrid(out_dir / run.clouds_png, "point clouds of " + names.objects + ", ZNCC-NN_5",
                   run.codes, run.scans);
  run.seconds = SecondsBetween(t0, Clock::now());

  json& j = run.j;
  j["scenes"] = {{"calibration", names.calib}, {"tuning", names.board}, {"scanned", names.objects}};
  j["calibration"] = run.calibration.report;
  j["scored_pixels"] = run.scans.begin()->second.begin()->second.score.valid_pixels;
  j["codes_source"] = run.codes_source;
  for (const ClassicScan& c : run.classic)
    j["classic_scans"].push_back({{"code", c.code}, {"num_patterns", c.num_patterns}, {"decoder", c.decoder},
                                  {"scan", ScanJson(c.result)}});
  for (const Code& c : run.codes) {
    j["codes"][c.name] = c.info;
    j["codes"][c.name]["pattern_seconds"] = c.tuning_seconds;
    for (const auto& [d, s] : run.scans[c.name]) j["scans"][c.name][d] = ScanJson(s);
  }
  j["pictures"] = {{"depth_errors", run.errors_png}, {"clouds", run.clouds_png}};
  j["seconds"] = run.seconds;
  return run;
}

}  // namespace sltune::scanning_report
