// sltune demo: the main job. On the virtual rig: tune K = 4 patterns and a
// ZNCC-NN_5 decoder on sim:board through sltuned, then score them and two
// classic codes on sim:objects (a scene the optimiser never saw) and write the
// pictures. Starts a private daemon when none answers at --server.
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <thread>

#include "commands.h"
#include "printed.h"
#include "private_daemon.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/client/process.h"
#include "sltune/client/spec.h"
#include "sltune/client/terminal.h"
#include "sltune/client/watch.h"
#include "sltune/report/markdown.h"

namespace sltune::client {

v1::TuningSpec DemoTuningSpec(int iterations, std::uint64_t seed) {
  v1::TuningSpec spec;
  // The recommended preset (docs/presets.md): Adam at 0.01, the Jacobian
  // every 30 and the ground truth every 100 iterations.
  spec.set_preset("balanced");
  spec.set_num_patterns(4);
  spec.set_iterations(iterations);
  spec.set_eval_interval(std::max(1, iterations / 6));
  spec.set_seed(seed);
  return spec;
}

namespace {

struct DemoOptions {
  bool quick = false;
  int iterations = 0;           // 0 = 300, or 100 with --quick
  int decoder_iterations = -1;  // -1 = as iterations; 0 = no tuned decoders for the classic codes
  std::string out = "sltune-demo-out";
  std::uint64_t seed = 1;
  std::string train_rig = "sim:board", test_rig = "sim:objects";
};

struct Row {
  std::string patterns, decoder, maps_prefix;
  v1::EvaluateResponse result;
};

v1::EvaluateResponse Evaluate(Connection& connection, const std::string& rig,
                              const v1::PatternSource& patterns, const v1::DecoderSource& decoder,
                              bool maps) {
  v1::EvaluateRequest request;
  request.set_rig(rig);
  *request.mutable_patterns() = patterns;
  *request.mutable_decoder() = decoder;
  request.mutable_options()->set_min_column(-1);
  request.mutable_options()->set_max_column(-1);
  request.mutable_options()->set_min_feature_std(1e-6);
  request.mutable_options()->set_min_score(-1);
  request.set_return_maps(maps);
  auto context = connection.NewContext(0);
  v1::EvaluateResponse response;
  connection.Check(connection.stub().Evaluate(context.get(), request, &response),
                   "Evaluate on " + rig);
  return response;
}

void RunDemo(const GlobalOptions& globals, const DemoOptions& given) {
  const auto t0 = std::chrono::steady_clock::now();
  // Scene files by absolute path: the daemon opens no relative path a client names.
  DemoOptions options = given;
  options.train_rig = PrivateDaemon::AbsoluteRigSpec(options.train_rig);
  options.test_rig = PrivateDaemon::AbsoluteRigSpec(options.test_rig);
  auto seconds_since = [](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };
  const int iterations = options.iterations > 0 ? options.iterations : options.quick ? 100 : 300;
  const int decoder_iterations = options.decoder_iterations >= 0 ? options.decoder_iterations
                                 : options.quick                 ? 0
                                                                 : iterations;

  ConnectionOptions connection_options = globals.ToConnectionOptions();
  auto connection = Connection::Open(connection_options);
  std::unique_ptr<PrivateDaemon> daemon;
  if (!connection->Ping(2.0)) {
    std::printf("No sltuned answers at %s: starting a private one.\n",
                connection_options.server.c_str());
    daemon = PrivateDaemon::Start(
        "demo", PrivateDaemon::SceneDirFlags({options.train_rig, options.test_rig}), 60.0);
    connection_options.server = daemon->address();
    connection = Connection::Open(connection_options);
  } else {
    std::printf("Using sltuned at %s.\n", connection_options.server.c_str());
  }

  v1::CreateSessionRequest create;
  create.set_name("demo");
  create.set_rig(options.train_rig);
  create.set_start(true);
  create.set_wait_for_rig(true);
  *create.mutable_spec() = DemoTuningSpec(iterations, options.seed);
  v1::Session session;
  {
    auto context = connection->NewContext(kUnaryTimeoutS);
    connection->Check(connection->stub().CreateSession(context.get(), create, &session),
                      "CreateSession");
  }
  const v1::TuningSpec& resolved = session.resolved_spec();
  std::printf(
      "Tuning K = %d patterns and a %s decoder on %s by optical SGD: %d iterations, penalty %s "
      "(session %s).\n\n",
      resolved.num_patterns(), resolved.decoder().c_str(), options.train_rig.c_str(), iterations,
      resolved.penalty().c_str(), session.id().c_str());
  std::fflush(stdout);
  WatchOptions watch;
  watch.style = StdoutIsTerminal() ? WatchStyle::kLive : WatchStyle::kLines;
  watch.from_iteration = 0;
  watch.line_every = std::max(1, iterations / 20);
  watch.max_iteration_rate_hz = 0;  // every iteration: the loss figure is drawn from them
  const auto tuning_start = std::chrono::steady_clock::now();
  const WatchResult tuned = WatchSession(*connection, session.id(), watch, stdout);
  const double tuning_s = seconds_since(tuning_start);
  if (tuned.session.state() != v1::SESSION_STATE_FINISHED)
    throw CommandError(ExitCodeForSessionState(tuned.session.state()),
                       "the demo session ended " + StateName(tuned.session.state()) + ": " +
                           tuned.session.error());

  // Scoring on the test scene. The classic codes' ZNCC-NN_5 weights are tuned
  // on the training scene (fair: the tuned patterns' decoder never saw the
  // test scene either), then applied on the test scene.
  std::printf("\nTuned in %s (%lld captures). Scoring on %s, never seen by the optimiser...\n",
              FormatDuration(tuning_s).c_str(), static_cast<long long>(tuned.session.captures()),
              options.test_rig.c_str());
  std::fflush(stdout);
  v1::PatternSource tuned_patterns;
  tuned_patterns.mutable_session()->set_session_id(session.id());
  v1::DecoderSource zncc5, tuned_decoder;
  zncc5.set_spec("zncc5");
  tuned_decoder.mutable_session()->set_session_id(session.id());
  std::vector<Row> rows;
  for (const char* code : {"mps16", "hamiltonian"}) {
    v1::PatternSource source;
    source.set_code(code);
    source.set_num_patterns(4);
    const std::string name = std::string(code) == "mps16" ? "MPS16" : "Hamiltonian";
    rows.push_back({name, "zncc5", std::string(code) + "_zncc5_",
                    Evaluate(*connection, options.test_rig, source, zncc5, true)});
    if (decoder_iterations > 0) {
      v1::DecoderSource tune;
      tune.set_spec("zncc-nn5");
      tune.set_tune_iterations(decoder_iterations);
      const v1::EvaluateResponse on_train =
          Evaluate(*connection, options.train_rig, source, tune, false);
      v1::DecoderSource weights;
      *weights.mutable_weights() = on_train.decoder();
      rows.push_back({name, "zncc-nn5 (tuned)", std::string(code) + "_zncc-nn5_",
                      Evaluate(*connection, options.test_rig, source, weights, true)});
    }
  }
  rows.push_back({"auto-tuned (0-tol)", "zncc5", "tuned_zncc5_",
                  Evaluate(*connection, options.test_rig, tuned_patterns, zncc5, true)});
  rows.push_back({"auto-tuned (0-tol)", resolved.decoder() + " (tuned)",
                  "tuned_" + resolved.decoder() + "_",
                  Evaluate(*connection, options.test_rig, tuned_patterns, tuned_decoder, true)});

  std::vector<std::vector<std::string>> table = {
      {"patterns (K = 4)", "decoder", "no error", "error <= 1", "mean error (columns)"}};
  for (const Row& row : rows) {
    const v1::Metrics& m = row.result.metrics();
    table.push_back({row.patterns, row.decoder, Printed("%.1f%%", 100 * m.exact()),
                     Printed("%.1f%%", 100 * m.within1()), Printed("%.2f", m.mean_abs_error())});
  }
  std::printf("\n%s\n", report::MarkdownTable(table).c_str());

  // Pictures.
  const std::filesystem::path out = options.out;
  const v1::PatternSet patterns = FetchPatterns(*connection, session.id(), "");
  std::vector<std::filesystem::path> written = WriteSessionFigures(
      out, "auto-tuned, " + options.train_rig, patterns, tuned.loss, tuned.heldout_exact);
  WriteFile(out / "patterns.json", PatternsToJson(patterns));
  WriteFile(out / "decoder.json", ToJson(FetchDecoder(*connection, session.id(), ""), true) + "\n");
  written.push_back(out / "patterns.json");
  written.push_back(out / "decoder.json");
  for (const Row& row : rows) {
    for (auto& path : WriteEvaluationMaps(out / "maps", row.maps_prefix, row.result))
      if (path.extension() == ".png") written.push_back(path);
  }
  for (const Row& row : rows) {
    if (row.decoder != "zncc5" || row.patterns.rfind("auto", 0) == 0) continue;
    const auto path =
        out / ("patterns_" + row.maps_prefix.substr(0, row.maps_prefix.find('_')) + ".png");
    WriteFile(path, PatternsPlotPng(row.result.patterns(), row.patterns + " (K = 4)"));
    written.push_back(path);
  }
  std::printf(
      "Pictures in %s/: patterns.png, spectra.png, loss.png, maps/ (error and disparity per row), "
      "and "
      "patterns.json + decoder.json (docs/pattern-format.md).\n",
      std::filesystem::absolute(out).lexically_normal().string().c_str());
  std::printf("Demo done in %s.\n", FormatDuration(seconds_since(t0)).c_str());
  if (globals.json) {
    nlohmann::json summary = {
        {"session_id", session.id()}, {"tuning_s", tuning_s}, {"out", out.string()}};
    for (const Row& row : rows)
      summary["rows"].push_back({{"patterns", row.patterns},
                                 {"decoder", row.decoder},
                                 {"exact", row.result.metrics().exact()},
                                 {"within1", row.result.metrics().within1()},
                                 {"mean_abs_error", row.result.metrics().mean_abs_error()}});
    std::printf("%s\n", summary.dump(2).c_str());
  }
}

}  // namespace

void AddDemoCommand(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  auto options = std::make_shared<DemoOptions>();
  CLI::App* demo = app.add_subcommand("demo",
                                      "the main job: tune K = 4 patterns on the virtual rig, "
                                      "compare with classic codes, write pictures "
                                      "(starts a private sltuned when none answers)");
  demo->add_flag("--quick", options->quick,
                 "10-20 seconds on 2 cores: 100 iterations, no tuned decoders for the classic codes");
  demo->add_option("--iterations", options->iterations,
                   "tuning iterations (default 300; 100 with --quick)")
      ->check(CLI::Range(1, 100000));
  demo->add_option(
          "--decoder-iterations", options->decoder_iterations,
          "ZNCC-NN_5 tuning iterations for the classic codes (default: as --iterations; 0 = skip; "
          "0 with --quick)")
      ->check(CLI::Range(0, 100000));
  demo->add_option("-o,--out", options->out,
                   "directory for the pictures (default ./sltune-demo-out)");
  demo->add_option("--seed", options->seed, "the session's seed (default 1)");
  demo->add_option("--train-rig", options->train_rig, "rig to tune on (default sim:board)");
  demo->add_option("--test-rig", options->test_rig, "rig to score on (default sim:objects)");
  demo->callback([globals, options] { RunDemo(*globals, *options); });
}

}  // namespace sltune::client
