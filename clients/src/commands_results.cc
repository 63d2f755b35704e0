// patterns get, decoder get, plot, eval, decode.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "commands.h"
#include "printed.h"
#include "result_options.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/client/scan_files.h"
#include "sltune/client/spec.h"
#include "sltune/client/terminal.h"
#include "sltune/client/watch.h"
#include "sltune/report/files.h"
#include "sltune/report/value_map.h"

namespace sltune::client {
namespace {

void WritePng(const std::filesystem::path& path, const Image16& image) {
  WriteFile(path, EncodePng(image));
}

void PrintMetrics(const v1::Metrics& m) {
  std::printf("%s", RenderTable({{"valid pixels", std::to_string(m.valid_pixels())},
                                 {"decided pixels", std::to_string(m.decided_pixels())},
                                 {"no error", Printed("%.1f%%", 100 * m.exact())},
                                 {"error <= 1", Printed("%.1f%%", 100 * m.within1())},
                                 {"error <= 2", Printed("%.1f%%", 100 * m.within2())},
                                 {"mean error", Printed("%.2f columns", m.mean_abs_error())},
                                 {"rms error", Printed("%.2f columns", m.rms_error())},
                                 {"undecided", Printed("%.1f%%", 100 * m.undecided())}})
                        .c_str());
}

std::vector<float> Values(const v1::FloatImage& image) {
  return {image.values().begin(), image.values().end()};
}

// One camera image from a PNG (or any format OpenCV reads): grey 8 or 16 bit.
v1::Frame FrameFromFile(const std::string& path, int bit_depth) {
  return FrameFromImage(ReadFile(path), path, bit_depth);
}

void PrintWritten(const std::vector<std::filesystem::path>& paths) {
  for (const auto& path : paths) std::printf("wrote %s\n", path.string().c_str());
}

}  // namespace

void MakeDirectory(const std::filesystem::path& dir) {
  if (const core::Status made = report::MakeDirectories(dir); !made.ok())
    throw CommandError(ExitCode::kLocalIo, made.message());
}

namespace {

// One result of a session (GetPatterns, GetDecoder) at a checkpoint ("" = the newest).
template <typename Response, typename Method>
Response FetchResult(Connection& connection, Method method, const char* rpc,
                     const std::string& session_id, const std::string& checkpoint_id) {
  auto context = connection.NewContext(kUnaryTimeoutS);
  v1::GetResultRequest request;
  request.set_session_id(session_id);
  request.set_checkpoint_id(checkpoint_id);
  Response response;
  connection.Check((connection.stub().*method)(context.get(), request, &response),
                   std::string(rpc) + " " + session_id);
  return response;
}

// A map the daemon sent, as a picture (report::ValueMapPng); one it cannot
// draw (a size that does not match its values) is the daemon's fault.
std::string MapPicture(const std::vector<float>& values, int width, int height, const report::ColourScale& scale,
                       const std::string& title, const std::string& no_value) {
  auto png = report::ValueMapPng(values, width, height, scale, title, no_value);
  if (!png.ok()) throw CommandError(ExitCode::kServerError, title + ": " + png.status().message());
  return std::move(*png);
}

}  // namespace

v1::PatternSet FetchPatterns(Connection& connection, const std::string& session_id,
                             const std::string& checkpoint_id) {
  return FetchResult<v1::PatternSet>(connection, &v1::Tuner::Stub::GetPatterns, "GetPatterns",
                                     session_id, checkpoint_id);
}

v1::DecoderWeights FetchDecoder(Connection& connection, const std::string& session_id,
                                const std::string& checkpoint_id) {
  return FetchResult<v1::DecoderWeights>(connection, &v1::Tuner::Stub::GetDecoder, "GetDecoder",
                                         session_id, checkpoint_id);
}

std::vector<std::filesystem::path> WriteSessionFigures(const std::filesystem::path& dir,
                                                       const std::string& title,
                                                       const v1::PatternSet& patterns,
                                                       const Curve& loss,
                                                       const Curve& heldout_exact) {
  MakeDirectory(dir);
  std::vector<std::filesystem::path> written = {dir / "loss.png", dir / "patterns.png",
                                                dir / "patterns_bands.png", dir / "spectra.png"};
  WriteFile(written[0], LossCurvePng(loss, heldout_exact, title + ": training loss"));
  WriteFile(written[1], PatternsPlotPng(patterns, title + ": patterns"));
  WriteFile(written[2], PatternsToPng(patterns, 64));
  WriteFile(written[3], SpectraPng(patterns, title + ": magnitude spectra"));
  return written;
}

std::vector<std::filesystem::path> WriteEvaluationMaps(const std::filesystem::path& dir,
                                                       const std::string& prefix,
                                                       const v1::EvaluateResponse& response) {
  MakeDirectory(dir);
  std::vector<std::filesystem::path> written;
  // The PNGs are for the eye (ValueMapPng: colour bar, no value in grey); the
  // .npy files hold the values. Errors over 0 .. kErrorScale columns (larger
  // ones in the top colour), so that small errors stay visible; disparity
  // over its 1st-99th percentiles, so that a few outliers do not flatten it.
  constexpr float kErrorScale = 10.0f;
  std::string what = prefix;  // "tuned_zncc-nn5_" -> "tuned zncc-nn5: "
  std::replace(what.begin(), what.end(), '_', ' ');
  if (!what.empty()) what = what.substr(0, what.size() - 1) + ": ";
  auto write_map = [&](const std::string& name, const v1::FloatImage& image, bool is_error) {
    if (image.width() <= 0 || image.height() <= 0) return;
    const std::vector<float> values = Values(image);
    report::ColourScale scale{0, kErrorScale, "columns", /*open_top=*/true};
    std::string title = what + "|decoded - true column|";
    std::string no_value = "no value (undecided, or no truth)";
    if (!is_error) {
      const auto [lo, hi] = report::QuantileRange(values, 0.01, 0.99);
      scale = report::ColourScale{lo, hi, "columns"};
      title = what + "disparity, decoded column - x (1st-99th percentile, beyond clamped)";
      no_value = "no value (undecided)";
    }
    const auto png = dir / (prefix + name + ".png"), npy = dir / (prefix + name + ".npy");
    WriteFile(png, MapPicture(values, image.width(), image.height(), scale, title, no_value));
    WriteFile(npy, EncodeNpyFloat32(values, {static_cast<std::size_t>(image.height()),
                                             static_cast<std::size_t>(image.width())}));
    written.push_back(png);
    written.push_back(npy);
  };
  write_map("error", response.error(), true);
  write_map("disparity", response.disparity(), false);
  return written;
}

namespace {

// The projector rows of the session's rig (GetSession, then GetRig), for
// frames at the projector's resolution.
int SessionProjectorRows(Connection& connection, const std::string& session_id) {
  const v1::Session session = CallSession(connection, "GetSession", session_id);
  auto rig_context = connection.NewContext(kUnaryTimeoutS);
  v1::GetRigRequest rig_request;
  rig_request.set_spec(session.rig());
  v1::RigInfo rig;
  const grpc::Status status = connection.stub().GetRig(rig_context.get(), rig_request, &rig);
  if (!status.ok() || rig.projector_rows() < 1)
    throw CommandError(ExitCode::kInvalid, "--format frames: the projector rows of the session's rig " +
                                               TerminalSafe(session.rig()) + " are unknown (" +
                                               TerminalSafe(status.error_message()) + "); give --rows R");
  return rig.projector_rows();
}

void WritePatternFrames(const v1::PatternSet& set, int rows, const std::filesystem::path& dir) {
  MakeDirectory(dir);
  for (int k = 0; k < set.num_patterns(); ++k) WriteFile(dir / PatternFrameName(k), PatternFramePng(set, k, rows));
  WriteFile(dir / "frames.json", PatternFramesManifest(set, rows));
  std::fprintf(stderr, "wrote %d frames of %d x %d (8-bit) and frames.json to %s (iteration %d)\n", set.num_patterns(),
               set.num_columns(), rows, dir.string().c_str(), set.iteration());
}

}  // namespace

void AddResultCommands(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  // ---- patterns get ----
  struct PatternsOptions {
    std::string id, checkpoint, format, output;
    int band_height = 64;
    int rows = 0;  // frames: 0 = the session's rig's projector rows
  };
  auto patterns_options = std::make_shared<PatternsOptions>();
  CLI::App* patterns = app.add_subcommand("patterns", "a session's patterns");
  patterns->require_subcommand(1);
  CLI::App* patterns_get =
      patterns->add_subcommand("get", "fetch the current or a checkpoint's patterns");
  patterns_get->add_option("id", patterns_options->id, "session id")->required();
  patterns_get->add_option("--checkpoint", patterns_options->checkpoint,
                           "a checkpoint id (see `sltune checkpoints`)");
  patterns_get
      ->add_option(
          "--format", patterns_options->format,
          "json (docs/pattern-format.md), csv, png (K bands, 16-bit), npy (float32 K x N), frames (a folder "
          "of K projector frames, N x rows 8-bit PNGs, and frames.json); default from -o's extension, else json")
      ->check(CLI::IsMember({"json", "csv", "png", "npy", "frames"}));
  patterns_get->add_option("-o,--output", patterns_options->output,
                           "file to write (default stdout for json/csv)");
  patterns_get
      ->add_option("--band-height", patterns_options->band_height, "png: rows per pattern band")
      ->check(CLI::Range(1, 4096));
  patterns_get
      ->add_option("--rows", patterns_options->rows,
                   "frames: the frames' height (default: the projector rows of the session's rig)")
      ->check(CLI::Range(1, 16384));
  patterns_get->callback([globals, patterns_options] {
    std::string format = patterns_options->format;
    const std::string extension =
        std::filesystem::path(patterns_options->output).extension().string();
    if (format.empty()) format = extension.size() > 1 ? extension.substr(1) : "json";
    if (format != "json" && format != "csv" && format != "png" && format != "npy" && format != "frames")
      throw CommandError(ExitCode::kUsage,
                         "give --format json|csv|png|npy|frames (cannot tell from " + extension + ")");
    if ((format == "png" || format == "npy") && patterns_options->output.empty())
      throw CommandError(ExitCode::kUsage, "--format " + format + " needs -o FILE");
    if (format == "frames" && (patterns_options->output.empty() || patterns_options->output == "-"))
      throw CommandError(ExitCode::kUsage, "--format frames needs -o DIR (a folder for the frames)");
    auto connection = globals->Connect();
    const v1::PatternSet set =
        FetchPatterns(*connection, patterns_options->id, patterns_options->checkpoint);
    if (format == "frames") {
      const int rows = patterns_options->rows > 0 ? patterns_options->rows
                                                  : SessionProjectorRows(*connection, patterns_options->id);
      WritePatternFrames(set, rows, patterns_options->output);
      return;
    }
    std::string bytes;
    if (format == "json")
      bytes = PatternsToJson(set);
    else if (format == "csv")
      bytes = PatternsToCsv(set);
    else if (format == "png")
      bytes = PatternsToPng(set, patterns_options->band_height);
    else
      bytes = PatternsToNpy(set);
    if (patterns_options->output.empty() || patterns_options->output == "-") {
      std::fwrite(bytes.data(), 1, bytes.size(), stdout);
    } else {
      WriteFile(patterns_options->output, bytes);
      std::fprintf(stderr, "wrote %s (K = %d, N = %d, iteration %d)\n",
                   patterns_options->output.c_str(), set.num_patterns(), set.num_columns(),
                   set.iteration());
    }
  });

  // ---- decoder get ----
  struct DecoderOptions {
    std::string id, checkpoint, output;
  };
  auto decoder_options = std::make_shared<DecoderOptions>();
  CLI::App* decoder = app.add_subcommand("decoder", "a session's decoder");
  decoder->require_subcommand(1);
  CLI::App* decoder_get =
      decoder->add_subcommand("get", "fetch the decoder kind and weights as JSON (DecoderWeights)");
  decoder_get->add_option("id", decoder_options->id, "session id")->required();
  decoder_get->add_option("--checkpoint", decoder_options->checkpoint, "a checkpoint id");
  decoder_get->add_option("-o,--output", decoder_options->output, "file to write (default stdout)");
  decoder_get->callback([globals, decoder_options] {
    auto connection = globals->Connect();
    const std::string json =
        ToJson(FetchDecoder(*connection, decoder_options->id, decoder_options->checkpoint), true) +
        "\n";
    if (decoder_options->output.empty() || decoder_options->output == "-") {
      std::fwrite(json.data(), 1, json.size(), stdout);
    } else {
      WriteFile(decoder_options->output, json);
      std::fprintf(stderr, "wrote %s\n", decoder_options->output.c_str());
    }
  });

  // ---- plot ----
  struct PlotOptions {
    std::string id, checkpoint, out = ".";
  };
  auto plot_options = std::make_shared<PlotOptions>();
  CLI::App* plot =
      app.add_subcommand("plot", "PNG pictures of a session: loss curve, patterns, their spectra");
  plot->add_option("id", plot_options->id, "session id")->required();
  plot->add_option("--checkpoint", plot_options->checkpoint, "plot this checkpoint's patterns");
  plot->add_option("-o,--out", plot_options->out, "directory to write into (default .)");
  plot->callback([globals, plot_options] {
    auto connection = globals->Connect();
    WatchOptions history;
    history.from_iteration = 0;
    history.style = WatchStyle::kQuiet;
    history.stop_at_live = true;
    const WatchResult result = WatchSession(*connection, plot_options->id, history, stdout);
    const v1::PatternSet set =
        FetchPatterns(*connection, plot_options->id, plot_options->checkpoint);
    const auto written = WriteSessionFigures(plot_options->out, plot_options->id, set, result.loss,
                                             result.heldout_exact);
    if (globals->json) {
      std::string list;
      for (const auto& path : written)
        list += (list.empty() ? "\"" : ", \"") + path.string() + "\"";
      std::printf("{\"written\": [%s]}\n", list.c_str());
    } else {
      PrintWritten(written);
    }
  });

  // ---- eval ----
  struct EvalOptions {
    std::string rig = "sim:objects", decoder, maps, save_decoder;
    int tune = 0;
    PatternChoice patterns;
    DecodeFlags decode;
  };
  auto eval_options = std::make_shared<EvalOptions>();
  CLI::App* eval = app.add_subcommand("eval",
                                      "project patterns on a rig, decode, and score against its "
                                      "ground truth (the simulator's on sim:)");
  eval->add_option("--rig", eval_options->rig, "the rig (default sim:objects)");
  eval_options->patterns.AddOptions(eval);
  eval->add_option("--decoder", eval_options->decoder, DecoderHelp(true));
  eval->add_option("--tune-decoder", eval_options->tune,
                   std::string("first tune ZNCC-NN weights for the patterns on the rig, N iterations (without "
                               "--decoder: ") +
                       core::kDefaultTunedDecoderSpec + "'s)")
      ->check(CLI::Range(0, 100000));
  eval->add_option("--maps", eval_options->maps,
                   "write error and disparity maps (PNG 16-bit and .npy) into this directory");
  eval->add_option("--save-decoder", eval_options->save_decoder,
                   "write the decoder used (after tuning) as JSON");
  eval_options->decode.AddOptions(eval);
  eval->callback([globals, eval_options] {
    v1::EvaluateRequest request;
    request.set_rig(eval_options->rig);
    *request.mutable_patterns() = eval_options->patterns.ToProto();
    *request.mutable_decoder() = DecoderFrom(eval_options->decoder, eval_options->patterns,
                                             eval_options->tune);
    *request.mutable_options() = eval_options->decode.ToProto();
    request.set_return_maps(!eval_options->maps.empty());
    auto connection = globals->Connect();
    auto context = connection->NewContext(0);  // capturing and tuning take as long as they take
    v1::EvaluateResponse response;
    connection->Check(connection->stub().Evaluate(context.get(), request, &response),
                      "Evaluate on " + eval_options->rig);
    std::vector<std::filesystem::path> written;
    if (!eval_options->maps.empty())
      written = WriteEvaluationMaps(eval_options->maps, "", response);
    if (!eval_options->save_decoder.empty()) {
      WriteFile(eval_options->save_decoder, ToJson(response.decoder(), true) + "\n");
      written.push_back(eval_options->save_decoder);
    }
    if (globals->json) {
      // The metrics and what produced them; the arrays are in the files.
      response.clear_error();
      response.clear_disparity();
      response.mutable_patterns()->clear_values();
      response.mutable_decoder()->clear_params();
      response.mutable_decoder()->clear_layout();
      std::printf("%s\n", ToJson(response, true).c_str());
      return;
    }
    std::printf("rig %s (truth: %s), K = %d, decoder %s\n", eval_options->rig.c_str(),
                response.truth().c_str(), response.patterns().num_patterns(),
                response.decoder().kind().c_str());
    PrintMetrics(response.metrics());
    PrintWritten(written);
  });

  // ---- decode ----
  struct DecodeCommandOptions {
    std::string decoder, out = ".";
    std::vector<std::string> images;
    int bit_depth = 0, num_columns = 0;
    std::string calibration, black, white;
    PatternChoice patterns;
    DecodeFlags decode;
    TriangulationFlags triangulation;
    LitFlags lit;
    ConsistencyFlags consistency;
  };
  auto decode_options = std::make_shared<DecodeCommandOptions>();
  CLI::App* decode = app.add_subcommand("decode",
                                        "decode K camera images (PNG, 8/16-bit grey, in pattern "
                                        "order) into correspondence and disparity maps");
  decode->add_option("images", decode_options->images, "the K images")
      ->required()
      ->check(CLI::ExistingFile);
  decode_options->patterns.AddOptions(decode);
  decode->add_option("--decoder", decode_options->decoder, DecoderHelp(false));
  decode
      ->add_option("--bit-depth", decode_options->bit_depth,
                   "significant bits of 16-bit images (default 16)")
      ->check(CLI::Range(8, 16));
  decode->add_option(
      "-o,--out", decode_options->out,
      "directory for correspondence.{png,npy}, disparity.{png,npy}, score.npy (default .)");
  decode_options->decode.AddOptions(decode);
  decode
      ->add_option("--num-columns", decode_options->num_columns,
                   "N of the projector, needed with --code")
      ->check(CLI::Range(8, 8192));
  decode
      ->add_option("--calibration", decode_options->calibration,
                   "a calibration file (sltune calibrate): also triangulate, and write what "
                   "`sltune scan` writes")
      ->check(CLI::ExistingFile);
  decode_options->triangulation.AddOptions(decode);
  decode->add_option("--black", decode_options->black,
                     "a black frame of the scene (`sltune scan --save-images` writes black.png): with --white, only "
                     "the pixels the projector lit are decided")
      ->check(CLI::ExistingFile);
  decode->add_option("--white", decode_options->white, "the white frame that goes with --black (white.png)")
      ->check(CLI::ExistingFile);
  decode_options->lit.AddOptions(decode);
  decode_options->consistency.AddOptions(decode);
  decode->callback([globals, decode_options] {
    v1::DecodeRequest request;
    *request.mutable_patterns() = decode_options->patterns.ToProto();
    *request.mutable_decoder() = DecoderFrom(decode_options->decoder, decode_options->patterns, 0);
    *request.mutable_options() = decode_options->decode.ToProto();
    for (const std::string& path : decode_options->images)
      *request.add_images() = FrameFromFile(path, decode_options->bit_depth);
    request.set_num_columns(decode_options->num_columns);
    if (decode_options->black.empty() != decode_options->white.empty())
      throw CommandError(ExitCode::kUsage, "--black and --white go together");
    if (!decode_options->black.empty() && !decode_options->lit.off) {
      *request.mutable_black_image() = FrameFromFile(decode_options->black, decode_options->bit_depth);
      *request.mutable_white_image() = FrameFromFile(decode_options->white, decode_options->bit_depth);
      *request.mutable_lit() = decode_options->lit.ToProto();
    }
    if (!decode_options->calibration.empty()) {
      request.set_calibration_json(ReadFile(decode_options->calibration));
      *request.mutable_triangulation() = decode_options->triangulation.ToProto();
      *request.mutable_consistency() = decode_options->consistency.ToProto();
    }
    auto connection = globals->Connect();
    auto context = connection->NewContext(0);
    v1::DecodeResponse response;
    connection->Check(connection->stub().Decode(context.get(), request, &response), "Decode");
    const std::filesystem::path dir = decode_options->out;
    MakeDirectory(dir);
    const int w = response.width(), h = response.height();
    const std::vector<std::size_t> shape = {static_cast<std::size_t>(h),
                                            static_cast<std::size_t>(w)};
    const std::vector<std::int32_t> columns(response.column().begin(), response.column().end());
    std::vector<float> column_values;
    column_values.reserve(columns.size());
    for (std::int32_t c : columns) column_values.push_back(c >= 0 ? static_cast<float>(c) : NAN);
    const std::vector<float> disparity = Values(response.disparity());
    const auto [lo, hi] = report::QuantileRange(disparity, 0.01, 0.99);
    std::vector<std::filesystem::path> written = {
        dir / "correspondence.png", dir / "correspondence.npy", dir / "disparity.png",
        dir / "disparity.npy",      dir / "score.npy",          dir / "subcolumn.npy"};
    WritePng(written[0], ColumnMapToImage16(columns, w, h));
    WriteFile(written[1], EncodeNpyFloat32(column_values, shape));
    WriteFile(written[2], MapPicture(disparity, w, h, report::ColourScale{lo, hi, "columns"},
                                     "disparity, decoded column - x (1st-99th percentile, beyond clamped)",
                                     "no value (undecided)"));
    WriteFile(written[3], EncodeNpyFloat32(disparity, shape));
    WriteFile(written[4], EncodeNpyFloat32(Values(response.score()), shape));
    WriteFile(written[5], EncodeNpyFloat32(Values(response.subcolumn()), shape));
    if (response.has_geometry()) {
      for (const auto& path : WriteScanFiles(dir, response.geometry(), response.intensity()))
        written.push_back(path);
    }
    if (globals->json) {
      std::printf("{\"width\": %d, \"height\": %d, \"decided_pixels\": %lld, \"unlit_pixels\": %lld, "
                  "\"out\": \"%s\"%s}\n",
                  w, h, static_cast<long long>(response.decided_pixels()),
                  static_cast<long long>(response.unlit_pixels()), dir.string().c_str(),
                  response.has_geometry()
                      ? (", \"counts\": " + ToJson(response.geometry().counts())).c_str()
                      : "");
      return;
    }
    std::printf("decoded %lld of %lld pixels (%d x %d)\n",
                static_cast<long long>(response.decided_pixels()), static_cast<long long>(w) * h, w,
                h);
    if (response.lit().enabled()) {
      PrintLitLevels(response.lit());
      std::printf("%lld pixels not lit: not decided\n", static_cast<long long>(response.unlit_pixels()));
    }
    if (response.has_geometry()) {
      PrintConsistency(response.max_column_jump());
      PrintScanCounts(response.geometry().counts());
    }
    PrintWritten(written);
  });
}

}  // namespace sltune::client
