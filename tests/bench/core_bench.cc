// Core benchmark: training step, full-frame decode, and two sgemm yardsticks
// measured in one run; prints JSON with FLOP rates and ratios to the square
// sgemm's rate.
//
//   sltune_core_bench [--quick] [--reps N] [--train-iterations I] [--save-state DIR]
//
// States (issue 13): the step and the ZNCC-NN_5 decode run at the random
// state (random band-limited patterns, the identity decoder: a flat softmax)
// and at a trained state that this program makes itself by a short tuning run
// (optical SGD through a synthetic slanted-plane rig of the same size), each at
// tau 200 and 1000. A trained state's softmax is sharp: most exponents of a row
// lie below -87, where the old kernel's products were subnormal and Intel cores
// ran 100x slower. The bench prints trained/random rate ratios and exits 1 when
// a floor is broken: a training step below kStepFloor of the square sgemm's rate,
// or trained/random below kTrainedFloor (both far below the targets, 0.20 and
// 0.8, so noise cannot trip them; a collapse does). --save-state writes the
// trained state for tests/bench/torch_step.py (the PyTorch yardstick).
//
// FLOP counts: 2 * M * N * pK per matrix product (pK = feature dimension); a
// decode is one product, a training step three (scores, dL/dU, dL/dV).

#include <cblas.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "gemm.h"
#include "sltune/core/decode.h"
#include "sltune/core/decoder.h"
#include "sltune/core/float_environment.h"
#include "sltune/core/loss.h"
#include "sltune/core/pattern_set.h"
#include "sltune/core/penalty.h"
#include "sltune/core/tuning.h"
#include "sltune/report/machine.h"

namespace {

using namespace sltune::core;
using Clock = std::chrono::steady_clock;

// Median wall time of `reps` runs (after one warm-up run).
double MedianSeconds(int reps, const std::function<void()>& fn) {
  fn();
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const auto a = Clock::now();
    fn();
    t.push_back(std::chrono::duration<double>(Clock::now() - a).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

long MaxRssKb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

// Runs `fn` in a child process and returns how far it raised the child's peak
// resident set above what it was after `setup` (kB), i.e. the memory the step
// itself needed at its peak: every allocator (ours, Eigen's, the thread pool's)
// and every touched page count. -1 on failure.
long PeakRssIncreaseKb(const std::function<void()>& setup, const std::function<void()>& fn) {
  int fds[2];
  if (pipe(fds) != 0) return -1;
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    close(fds[0]);
    setup();
    const long before = MaxRssKb();
    fn();
    const long increase = MaxRssKb() - before;
    if (write(fds[1], &increase, sizeof increase) != sizeof increase) _exit(1);
    _exit(0);
  }
  close(fds[1]);
  long increase = -1;
  if (read(fds[0], &increase, sizeof increase) != sizeof increase) increase = -1;
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  return increase;
}

template <typename T>
void Require(const StatusOr<T>& s) {
  if (!s.ok()) {
    std::cerr << s.status().ToString() << "\n";
    std::exit(2);
  }
}
void Require(const Status& s) {
  if (!s.ok()) {
    std::cerr << s.ToString() << "\n";
    std::exit(2);
  }
}

constexpr double kStepFloor = 0.10;     // training step / square sgemm rate
constexpr double kTrainedFloor = 0.50;  // trained / random rate

// The slanted textured plane every state is measured on: pixel (x, y) sees
// sub-column g = 100 + 1.3 x + 0.05 y of `patterns` (nearest column), albedo
// in [0.3, 1], ambient 0.05, uniform noise of width 0.01.
struct Plane {
  int width, height;
  std::vector<float> albedo, truth;
  Plane(int w, int h, std::mt19937_64& rng) : width(w), height(h) {
    std::uniform_real_distribution<float> uni(0.0f, 1.0f);
    albedo.resize(static_cast<std::size_t>(w) * h);
    truth.resize(albedo.size());
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        truth[static_cast<std::size_t>(y) * w + x] = static_cast<float>(100.0 + 1.3 * x + 0.05 * y);
        albedo[static_cast<std::size_t>(y) * w + x] = 0.3f + 0.7f * uni(rng);
      }
  }
  void Render(const PatternSet& pats, std::mt19937_64& rng, std::vector<float>* frame) const {
    std::uniform_real_distribution<float> uni(0.0f, 1.0f);
    const std::size_t plane = albedo.size();
    frame->resize(plane * pats.num_patterns());
    for (std::size_t i = 0; i < plane; ++i) {
      const int col = std::min(pats.num_columns() - 1, static_cast<int>(truth[i] + 0.5f));
      for (int k = 0; k < pats.num_patterns(); ++k)
        (*frame)[k * plane + i] = albedo[i] * pats.at(k, col) + 0.05f + 0.01f * (uni(rng) - 0.5f);
    }
  }
};

// The plane as a rig, for the tuning run that makes the trained state.
class PlaneRig final : public ImagingSystem {
 public:
  PlaneRig(const Plane& plane, int columns) : plane_(plane), columns_(columns) {}
  int num_columns() const override { return columns_; }
  int width() const override { return plane_.width; }
  int height() const override { return plane_.height; }
  Status Capture(const PatternSet& patterns, std::vector<float>* images) override {
    plane_.Render(patterns, rng_, images);
    return Status::Ok();
  }

 private:
  const Plane& plane_;
  int columns_;
  std::mt19937_64 rng_{17};
};

// How sharp the softmax is: the fraction of score entries s with
// tau (s - row max) < -87 (below the old kernel's floor), over every score
// product of one step (a GemmProbe).
std::atomic<long long> probe_entries{0}, probe_below{0};
std::atomic<double> probe_tau{200.0};
int probe_columns = 0;
void SharpnessProbe(const internal::GemmCall& call) {
  if (!call.trans_b || call.n != probe_columns) return;
  const float tau = static_cast<float>(probe_tau.load());
  long long below = 0;
  for (int r = 0; r < call.m; ++r) {
    const float* row = call.c + static_cast<std::size_t>(r) * call.ldc;
    const float best = *std::max_element(row, row + call.n);
    for (int i = 0; i < call.n; ++i) below += (row[i] - best) * tau < -87.0f;
  }
  probe_below += below;
  probe_entries += static_cast<long long>(call.m) * call.n;
}

// Minibatch: every 6th row of the frame (wrapping), as a random minibatch would spread.
void MakeBatch(const Plane& plane, const std::vector<float>& frame, int k, int rows,
               std::vector<float>* imgs, std::vector<float>* gt) {
  const int width = plane.width, height = plane.height;
  imgs->assign(static_cast<std::size_t>(k) * rows * width, 0.0f);
  gt->assign(static_cast<std::size_t>(rows) * width, 0.0f);
  for (int r = 0; r < rows; ++r) {
    const int src = r * 6 % height;
    for (int kk = 0; kk < k; ++kk)
      std::copy_n(frame.begin() + (static_cast<std::size_t>(kk) * height + src) * width, width,
                  imgs->begin() + (static_cast<std::size_t>(kk) * rows + r) * width);
    std::copy_n(plane.truth.begin() + static_cast<std::size_t>(src) * width, width,
                gt->begin() + static_cast<std::size_t>(r) * width);
  }
}

struct State {
  std::string name;
  PatternSet patterns;
  Decoder decoder;
  std::vector<float> frame;
};

void WriteFloats(const std::filesystem::path& path, std::span<const float> v) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(v.data()),
            static_cast<std::streamsize>(v.size() * sizeof(float)));
  if (!out) {
    std::cerr << "cannot write " << path << "\n";
    std::exit(2);
  }
}

// The trained state for the PyTorch yardstick: raw float32 little-endian
// arrays and a JSON description (tests/bench/torch_step.py reads it).
void SaveState(const std::filesystem::path& dir, const State& st, const Plane& plane, int rows,
               const std::vector<float>& imgs, const std::vector<float>& gt) {
  std::filesystem::create_directories(dir);
  WriteFloats(dir / "patterns.f32", st.patterns.values());
  WriteFloats(dir / "params.f32", st.decoder.params());
  WriteFloats(dir / "images.f32", imgs);
  WriteFloats(dir / "truth.f32", gt);
  const auto& l = st.decoder.layout();
  nlohmann::json meta = {{"K", st.patterns.num_patterns()},
                         {"N", st.patterns.num_columns()},
                         {"p", st.decoder.neighborhood()},
                         {"rows", rows},
                         {"width", plane.width},
                         {"penalty", "l1"},
                         {"response_segments", kResponseSegments},
                         {"zncc_epsilon", kZnccEpsilon},
                         {"layout",
                          {{"feature_dim", l.feature_dim},
                           {"response", l.response},
                           {"pixel_w1", l.pixel_w1},
                           {"pixel_b1", l.pixel_b1},
                           {"pixel_w2", l.pixel_w2},
                           {"pixel_b2", l.pixel_b2},
                           {"column_w1", l.column_w1},
                           {"column_b1", l.column_b1},
                           {"column_w2", l.column_w2},
                           {"column_b2", l.column_b2},
                           {"total", l.total}}}};
  std::ofstream(dir / "state.json") << meta.dump(2) << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  // First, so that every thread this program starts inherits it (float_environment.h).
  sltune::core::FlushDenormals();
  int reps = 5, train_iterations = -1;
  bool quick = false;
  std::string save_state;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick"))
      quick = true;
    else if (!std::strcmp(argv[i], "--reps") && i + 1 < argc)
      reps = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--train-iterations") && i + 1 < argc)
      train_iterations = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--save-state") && i + 1 < argc)
      save_state = argv[++i];
    else {
      std::cerr << "usage: sltune_core_bench [--quick] [--reps N] [--train-iterations I] "
                   "[--save-state DIR]\n";
      return 2;
    }
  }
  if (train_iterations < 0) train_iterations = quick ? 40 : 150;
  const int width = 640, height = quick ? 120 : 480, n_cols = 1024, k = 4, p = 5;
  const int dim = p * k;
  const long long pixels = static_cast<long long>(width) * height;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  const Plane plane(width, height, rng);

  // Random state: band-limited random patterns, the identity ZNCC-NN_5 decoder.
  PatternSet pats(k, n_cols);
  for (auto& v : pats.values()) v = uni(rng);
  if (!BandLimit(pats, 0.5).ok()) return 2;
  ClampPatterns(pats);
  std::vector<float> frame;
  plane.Render(pats, rng, &frame);
  const std::vector<float>& truth = plane.truth;

  nlohmann::json out;
  out["machine_note"] = "ratios are to the square sgemm rate measured in this run";
  out["openblas_threads"] = openblas_get_num_threads();
  out["openblas_config"] = openblas_get_config();

  const int rows = static_cast<int>(height * 0.15);
  // The step's own peak memory, measured first (before this process has run
  // and freed any step, or tuned) in a child process: see PeakRssIncreaseKb.
  long peak_kb = -1;
  {
    std::vector<float> imgs, gt;
    MakeBatch(plane, frame, k, rows, &imgs, &gt);
    auto dec = Decoder::Create(DecoderSpec{DecoderKind::kZnccNN, p}, k);
    Require(dec);
    StatusOr<LossGradients> g = Status(StatusCode::kInternal, "not run");
    peak_kb = PeakRssIncreaseKb([&] { g = Status(StatusCode::kInternal, "not run"); }, [&] {
      for (int i = 0; i < 2; ++i)
        g = ComputeLossAndGradients(*dec, pats, Penalty::L1(),
                                    TrainingBatch{k, rows, width, imgs, gt}, LossOptions{});
    });
  }

  // Trained state: optical SGD through the plane for a few iterations (the
  // default session spec but a shorter run, learning rate 0.01, tau 200).
  std::vector<State> states;
  {
    auto dec = Decoder::Create(DecoderSpec{DecoderKind::kZnccNN, p}, k);
    Require(dec);
    states.push_back({"random", pats, *dec, frame});
  }
  {
    PlaneRig rig(plane, n_cols);
    SessionSpec spec;
    spec.num_patterns = k;
    spec.decoder = DecoderSpec{DecoderKind::kZnccNN, p};
    spec.optimizer.learning_rate = 0.01;
    spec.iterations = train_iterations;
    spec.eval_interval = 0;
    const auto t0 = Clock::now();
    auto job = TuningJob::Create(spec, rig);
    Require(job);
    Require((*job)->Run());
    State trained{"trained", (*job)->patterns(), (*job)->decoder(), {}};
    plane.Render(trained.patterns, rng, &trained.frame);
    out["trained_state"] = {
        {"tuning_iterations", train_iterations},
        {"tuning_seconds", std::chrono::duration<double>(Clock::now() - t0).count()},
        {"captures", (*job)->captures()}};
    states.push_back(std::move(trained));
  }

  // Training steps: 15% of the rows, ZNCC-NN_5 + L1, forward + backward, at
  // each state and temperature.
  const long long step_pixels = static_cast<long long>(rows) * width;
  const double step_flops = 3 * 2.0 * step_pixels * n_cols * dim;
  nlohmann::json step_results;
  double step_seconds = 0;
  nlohmann::json step_extra;
  probe_columns = n_cols;
  for (const State& st : states) {
    std::vector<float> imgs, gt;
    MakeBatch(plane, st.frame, k, rows, &imgs, &gt);
    if (!save_state.empty() && st.name == "trained")
      SaveState(save_state, st, plane, rows, imgs, gt);
    const Penalty rho = Penalty::L1();
    for (double tau : {200.0, 1000.0}) {
      LossOptions opt;
      opt.tau = tau;
      StatusOr<LossGradients> g = Status(StatusCode::kInternal, "not run");
      auto step = [&] {
        g = ComputeLossAndGradients(st.decoder, st.patterns, rho,
                                    TrainingBatch{k, rows, width, imgs, gt}, opt);
      };
      probe_tau = tau;
      probe_entries = 0;
      probe_below = 0;
      internal::SetGemmProbe(&SharpnessProbe);
      step();
      internal::SetGemmProbe(nullptr);
      const double t = MedianSeconds(reps, step);
      Require(g);
      const std::string key = st.name + "_tau" + std::to_string(static_cast<int>(tau));
      step_results[key] = {{"seconds", t},
                           {"loss", g->loss},
                           {"exponents_below_minus_87", static_cast<double>(probe_below) /
                                                            std::max(1LL, probe_entries.load())}};
      if (st.name == "random" && tau == 200.0) {
        step_seconds = t;
        step_extra["pixels"] = step_pixels;
        step_extra["loss"] = g->loss;
        step_extra["peak_rss_increase_mb"] = peak_kb / 1024.0;
        step_extra["naive_score_matrix_mb"] =
            static_cast<double>(step_pixels) * n_cols * 4 / (1 << 20);
      }
    }
  }
  // Yardstick 1: square sgemm.
  const int sq = quick ? 1024 : 2048;
  std::vector<float> a(static_cast<std::size_t>(sq) * sq), b(a.size()), c(a.size());
  for (auto& v : a) v = uni(rng);
  for (auto& v : b) v = uni(rng);
  const double t_square = MedianSeconds(reps, [&] {
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, sq, sq, sq, 1.0f, a.data(), sq, b.data(),
                sq, 0.0f, c.data(), sq);
  });
  const double square_rate = 2.0 * sq * sq * sq / t_square;
  out["square_sgemm"] = {
      {"shape", std::to_string(sq) + "^3"}, {"seconds", t_square}, {"gflops", square_rate / 1e9}};
  a = {};
  b = {};
  c = {};

  const auto record = [&](const std::string& name, double seconds, double flops) {
    const double rate = flops / seconds;
    out[name] = {{"seconds", seconds},
                 {"gflops", rate / 1e9},
                 {"ratio_to_square_sgemm", rate / square_rate}};
  };

  // Yardstick 2: the naive decode: one thin sgemm writing all M x N scores.
  {
    std::vector<float> u(static_cast<std::size_t>(pixels) * dim),
        v(static_cast<std::size_t>(n_cols) * dim);
    std::vector<float> s(static_cast<std::size_t>(pixels) * n_cols);
    for (auto& x : u) x = uni(rng);
    for (auto& x : v) x = uni(rng);
    const double t = MedianSeconds(reps, [&] {
      cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, static_cast<int>(pixels), n_cols, dim,
                  1.0f, u.data(), dim, v.data(), dim, 0.0f, s.data(), n_cols);
    });
    record("naive_thin_sgemm", t, 2.0 * pixels * n_cols * dim);
    out["naive_thin_sgemm"]["shape"] =
        std::to_string(pixels) + "x" + std::to_string(n_cols) + "x" + std::to_string(dim);
  }

  // Single-threaded tile products (the shapes core streams), Eigen against
  // OpenBLAS, and the two layouts of the dL/dV product: why core uses Eigen
  // and accumulates dV^T (see docs/performance.md).
  {
    using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    const int t = 64;
    RowMat u = RowMat::Random(t, dim), v = RowMat::Random(n_cols, dim), s(t, n_cols),
           g = RowMat::Random(t, n_cols);
    RowMat dv = RowMat::Zero(n_cols, dim), dvt = RowMat::Zero(dim, n_cols);
    const double flops = 2.0 * t * n_cols * dim;
    const int tile_reps = 200;
    auto rate = [&](const std::function<void()>& fn) {
      const double sec = MedianSeconds(reps, [&] {
        for (int i = 0; i < tile_reps; ++i) fn();
      });
      return flops * tile_reps / sec / 1e9;
    };
    nlohmann::json tiles;
    tiles["shape"] = std::to_string(t) + "x" + std::to_string(n_cols) + "x" + std::to_string(dim);
    tiles["eigen_scores_gflops"] = rate([&] { s.noalias() = u * v.transpose(); });
    const int threads = openblas_get_num_threads();
    openblas_set_num_threads(1);
    tiles["openblas_1thread_scores_gflops"] = rate([&] {
      cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, t, n_cols, dim, 1.0f, u.data(), dim,
                  v.data(), dim, 0.0f, s.data(), n_cols);
    });
    openblas_set_num_threads(threads);
    tiles["eigen_dV_NxP_gflops"] = rate([&] { dv.noalias() += g.transpose() * u; });
    tiles["eigen_dVt_PxN_gflops"] = rate([&] { dvt.noalias() += u.transpose() * g; });
    out["tile_products_single_thread"] = tiles;
  }

  // Full-frame decode, ZNCC_5, full search and a 256-column band.
  {
    auto dec = Decoder::Create(DecoderSpec{DecoderKind::kZncc, p}, k);
    Require(dec);
    const ImageStack stack{k, height, width, frame};
    DecodeOptions opt;
    StatusOr<CorrespondenceMap> map = Status(StatusCode::kInternal, "not run");
    const double t = MedianSeconds(reps, [&] { map = Decode(*dec, pats, stack, opt); });
    Require(map);
    long long exact = 0;
    for (long long i = 0; i < pixels; ++i)
      exact += map->column[i] == static_cast<int>(truth[i] + 0.5f);
    record("decode_full", t, 2.0 * pixels * n_cols * dim);
    out["decode_full"]["exact_fraction"] = static_cast<double>(exact) / pixels;

    DecodeOptions band;
    band.expected_disparity = 100.0 + 0.3 * width / 2;  // the plane's mean disparity (100..292)
    band.band_half_width = 128;                         // 257 columns searched per pixel
    double windowed_flops = 0;
    const double tw = MedianSeconds(reps, [&] { map = Decode(*dec, pats, stack, band); });
    Require(map);
    windowed_flops = 2.0 * pixels * 257 * dim;
    record("decode_window_256", tw, windowed_flops);
    long long exact_band = 0;
    for (long long i = 0; i < pixels; ++i)
      exact_band += map->column[i] == static_cast<int>(truth[i] + 0.5f);
    out["decode_window_256"]["exact_fraction"] = static_cast<double>(exact_band) / pixels;
    out["decode_window_256"]["speedup_vs_full"] = t / tw;
    DecodeOptions range;
    range.min_column = 384;
    range.max_column = 639;
    const double tr = MedianSeconds(reps, [&] { map = Decode(*dec, pats, stack, range); });
    Require(map);
    record("decode_range_256", tr, 2.0 * pixels * 256 * dim);
    out["decode_range_256"]["speedup_vs_full"] = t / tr;
  }

  // ZNCC-NN_5 decode of the full frame at each state.
  nlohmann::json decode_results;
  for (const State& st : states) {
    const ImageStack stack{k, height, width, st.frame};
    StatusOr<CorrespondenceMap> map = Status(StatusCode::kInternal, "not run");
    const double t =
        MedianSeconds(reps, [&] { map = Decode(st.decoder, st.patterns, stack, DecodeOptions{}); });
    Require(map);
    long long exact = 0;
    for (long long i = 0; i < pixels; ++i)
      exact += map->column[i] == static_cast<int>(truth[i] + 0.5f);
    decode_results[st.name] = {{"seconds", t},
                               {"exact_fraction", static_cast<double>(exact) / pixels}};
  }

  record("training_step", step_seconds, step_flops);
  for (auto& [key, value] : step_extra.items()) out["training_step"][key] = value;

  // States: rates, ratios to the square sgemm and trained/random, and the floors.
  std::vector<std::string> failures;
  nlohmann::json by_state, trained_vs_random;
  for (auto& [key, value] : step_results.items()) {
    const double ratio = step_flops / value["seconds"].get<double>() / square_rate;
    value["ratio_to_square_sgemm"] = ratio;
    if (ratio < kStepFloor)
      failures.push_back("training step " + key + " at " + std::to_string(ratio) +
                         " of the square sgemm's rate (floor " + std::to_string(kStepFloor) + ")");
    by_state["training_step_" + key] = value;
  }
  for (const char* tau : {"tau200", "tau1000"}) {
    const double ratio = step_results[std::string("random_") + tau]["seconds"].get<double>() /
                         step_results[std::string("trained_") + tau]["seconds"].get<double>();
    trained_vs_random[std::string("training_step_") + tau] = ratio;
  }
  by_state["decode_zncc_nn5"] = decode_results;
  trained_vs_random["decode_zncc_nn5"] = decode_results["random"]["seconds"].get<double>() /
                                         decode_results["trained"]["seconds"].get<double>();
  for (auto& [key, value] : trained_vs_random.items())
    if (value.get<double>() < kTrainedFloor)
      failures.push_back("trained/random rate of " + key + " is " +
                         std::to_string(value.get<double>()) + " (floor " +
                         std::to_string(kTrainedFloor) + ")");
  out["states"] = by_state;
  out["trained_vs_random_rate"] = trained_vs_random;
  out["floors"] = {{"training_step_to_square_sgemm", kStepFloor},
                   {"trained_vs_random", kTrainedFloor}};
  out["failures"] = failures;
  out["cpu"] = sltune::report::CpuModel();
  out["denormals_flushed_in_main"] = DenormalsFlushed();
  out["config"] = {{"width", width}, {"height", height}, {"N", n_cols},
                   {"K", k},         {"p", p},           {"reps", reps}};
  std::cout << out.dump(2) << std::endl;
  for (const auto& f : failures) std::cerr << "sltune_core_bench: FAILED: " << f << "\n";
  return failures.empty() ? 0 : 1;
}
