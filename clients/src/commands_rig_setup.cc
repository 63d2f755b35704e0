// rig show, rig preview, rig exposure: seeing a rig while setting it up
// (docs/hardware.md, "Set-up, step by step"; tuner.proto's ShowOnRig,
// PreviewRig, RigExposure). The limits in the help text are core's
// (sltune/core/setup_limits.h).
#include <chrono>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "commands.h"
#include "printed.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "sltune/client/spec.h"
#include "sltune/client/terminal.h"
#include "sltune/core/format_number.h"
#include "sltune/core/setup_limits.h"
#include "termination.h"

namespace sltune::client {
namespace {

const std::string kFrameWords =
    "white | black | gray LEVEL | checker | columns | rows | pattern FILE[:k]";

// A frame from its words: "gray 0.5", "pattern patterns.json:2" (the CLI
// reads the file; the daemon is sent the values, never the path).
v1::SetupFrame FrameOfWords(const std::vector<std::string>& words, int square, int stripes) {
  if (words.empty()) throw CommandError(ExitCode::kUsage, "a frame is required: " + kFrameWords);
  const std::string& kind = words[0];
  const std::size_t wanted = (kind == "gray" || kind == "grey" || kind == "pattern") ? 2 : 1;
  if (words.size() != wanted)
    throw CommandError(ExitCode::kUsage, "frame '" + kind + "' takes " + std::to_string(wanted - 1) +
                                             " argument(s): " + kFrameWords);
  v1::SetupFrame frame;
  frame.set_square(square);
  frame.set_stripes(stripes);
  if (kind == "white") {
    frame.set_kind(v1::SETUP_FRAME_KIND_WHITE);
  } else if (kind == "black") {
    frame.set_kind(v1::SETUP_FRAME_KIND_BLACK);
  } else if (kind == "gray" || kind == "grey") {
    frame.set_kind(v1::SETUP_FRAME_KIND_GRAY);
    try {
      std::size_t used = 0;
      frame.set_level(std::stod(words[1], &used));
      if (used != words[1].size()) throw std::invalid_argument("trailing text");
    } catch (const std::exception&) {
      throw CommandError(ExitCode::kUsage, "gray LEVEL: '" + TerminalSafe(words[1]) + "' is not a number in " +
                                               core::kSetupGrayLevelRange.Text());
    }
  } else if (kind == "checker") {
    frame.set_kind(v1::SETUP_FRAME_KIND_CHECKER);
  } else if (kind == "columns") {
    frame.set_kind(v1::SETUP_FRAME_KIND_COLUMNS);
  } else if (kind == "rows") {
    frame.set_kind(v1::SETUP_FRAME_KIND_ROWS);
  } else if (kind == "pattern") {
    frame.set_kind(v1::SETUP_FRAME_KIND_PATTERN);
    std::string file = words[1];
    int k = 0;
    if (const auto colon = file.rfind(':'); colon != std::string::npos && colon + 1 < file.size() &&
                                            file.size() - colon - 1 <= 4 &&
                                            file.find_first_not_of("0123456789", colon + 1) == std::string::npos) {
      k = std::stoi(file.substr(colon + 1));
      file = file.substr(0, colon);
    }
    const v1::PatternSet patterns = PatternsFromJson(ReadFile(file), file);
    if (k < 0 || k >= patterns.num_patterns())
      throw CommandError(ExitCode::kUsage, "pattern " + TerminalSafe(file) + ":" + std::to_string(k) + ": k must be in [0, " +
                                               std::to_string(patterns.num_patterns() - 1) + "] (the file has " +
                                               std::to_string(patterns.num_patterns()) + " patterns)");
    const auto n = static_cast<std::size_t>(patterns.num_columns());
    frame.mutable_pattern()->Assign(patterns.values().begin() + static_cast<std::ptrdiff_t>(n * k),
                                    patterns.values().begin() + static_cast<std::ptrdiff_t>(n * (k + 1)));
  } else {
    throw CommandError(ExitCode::kUsage, "unknown frame '" + TerminalSafe(kind) + "': " + kFrameWords);
  }
  return frame;
}

std::string Pct(double fraction) { return Printed("%.1f %%", 100.0 * fraction); }

// The preview as text: levels, focus, and the histogram as a braille chart.
std::vector<std::string> PreviewLines(const v1::PreviewRigResponse& r) {
  std::vector<std::string> lines;
  lines.push_back(Printed("%s: %d x %d, %d bit; %s", r.rig().spec().c_str(), r.width(), r.height(), r.bit_depth(),
                          r.shown().c_str()));
  lines.push_back(Printed("levels   black %s, white %s of full scale (1st / 99th percentile), mean %s",
                          Pct(r.black_level()).c_str(), Pct(r.white_level()).c_str(), Pct(r.mean()).c_str()));
  lines.push_back(Printed("pixels   %s lit, %s saturated%s", Pct(r.lit_fraction()).c_str(),
                          Pct(r.saturated_fraction()).c_str(),
                          r.invalid_pixels() > 0 ? Printed(", %lld without a value",
                                                          static_cast<long long>(r.invalid_pixels())).c_str()
                                                 : ""));
  lines.push_back(Printed("focus    %.4g (variance of the Laplacian over the lit area, (full scale)^2: higher is sharper)",
                          r.focus()));
  std::vector<double> histogram(r.histogram().begin(), r.histogram().end());
  const std::vector<std::string> chart = RenderBrailleChart(histogram, static_cast<int>(histogram.size()) / 2, 4);
  for (std::size_t i = 0; i < chart.size(); ++i)
    lines.push_back((i == 0 ? std::string("histogram ┤") : std::string("          │")) + chart[i]);
  lines.push_back("          └ 0 .. 100 % of full scale (" + std::to_string(histogram.size()) + " bins)");
  if (r.saturated_fraction() >= core::kExposureMaxSaturated)
    lines.push_back("warning: " + Pct(r.saturated_fraction()) + " of the pixels are saturated (red in the PNG): "
                    "lower the exposure (`sltune rig exposure RIG --auto`)");
  return lines;
}

void AddShow(CLI::App& rig, const std::shared_ptr<GlobalOptions>& globals) {
  struct Options {
    std::string spec;
    std::vector<std::string> frame;
    int square = 0, stripes = 0;
    double timeout_s = 0;
  };
  auto o = std::make_shared<Options>();
  CLI::App* show = rig.add_subcommand(
      "show", "put a frame on the rig's projector and hold the rig until Ctrl-C or the timeout (while it holds, "
              "sessions wait and `rig preview` grabs what it shows)");
  show->add_option("spec", o->spec, "the rig, e.g. sim:board or v4l2:0?...")->required();
  show->add_option("frame", o->frame, kFrameWords)->required()->expected(1, 2);
  show->add_option("--square", o->square,
                   "checker square, projector pixels, " + core::kCheckerSquareRange.Text() + ", default " +
                       std::to_string(core::kDefaultCheckerSquare));
  show->add_option("--stripes", o->stripes,
                   "columns/rows: stripes this many projector pixels wide instead of a ramp, " +
                       core::kStripeWidthRange.Text() + " (0 = ramp)");
  show->add_option("--timeout", o->timeout_s,
                   "seconds the frame stays up at most, " + core::kShowTimeoutRange.Text() + ", default " +
                       core::FormatNumber(core::kDefaultShowTimeoutS));
  show->callback([globals, o] {
    v1::ShowOnRigRequest request;
    request.set_rig(o->spec);
    *request.mutable_frame() = FrameOfWords(o->frame, o->square, o->stripes);
    request.set_timeout_s(o->timeout_s);
    auto connection = globals->Connect();
    auto context = connection->NewContext(0);  // until Ctrl-C or the daemon's timeout
    grpc::ClientContext* raw = context.get();
    // Ctrl-C: the daemon hears the cancel (and releases the rig) before the process ends.
    TerminationCleanup cancel([raw] { raw->TryCancel(); });
    auto reader = connection->stub().ShowOnRig(context.get(), request);
    v1::ShowOnRigEvent event;
    while (reader->Read(&event)) {
      if (globals->json) {
        std::printf("%s\n", ToJson(event).c_str());
      } else if (event.ended()) {
        std::printf("timeout of %s s: the frame is down and the rig released\n",
                    core::FormatNumber(event.timeout_s()).c_str());
      } else {
        std::printf("showing %s on %s, held as %s, for at most %s s: Ctrl-C to stop\n",
                    TerminalSafe(event.frame()).c_str(), TerminalSafe(o->spec).c_str(),
                    TerminalSafe(event.holder()).c_str(), core::FormatNumber(event.timeout_s()).c_str());
      }
      std::fflush(stdout);
    }
    connection->Check(reader->Finish(), "ShowOnRig " + o->spec);
  });
}

void AddPreview(CLI::App& rig, const std::shared_ptr<GlobalOptions>& globals) {
  struct Options {
    std::string spec, output;
    bool watch = false;
    double interval_s = 0.5;
  };
  auto o = std::make_shared<Options>();
  CLI::App* preview = rig.add_subcommand(
      "preview", "one camera frame of the rig: levels, saturated pixels, a focus measure and the histogram (under "
                 "a `rig show` of the rig: of what it shows; otherwise of a white frame)");
  preview->add_option("spec", o->spec, "the rig")->required();
  preview->add_option("-o,--output", o->output, "write the frame as a PNG (saturated pixels red, no value blue)");
  preview->add_flag("--watch", o->watch, "refresh in the terminal until Ctrl-C");
  preview->add_option("--interval", o->interval_s, "seconds between refreshes with --watch")
      ->check(CLI::Range(0.05, 60.0));
  preview->callback([globals, o] {
    v1::PreviewRigRequest request;
    request.set_rig(o->spec);
    request.set_without_png(o->output.empty());
    auto connection = globals->Connect();
    auto once = [&] {
      auto context = connection->NewContext(0);
      v1::PreviewRigResponse response;
      connection->Check(connection->stub().PreviewRig(context.get(), request, &response), "PreviewRig " + o->spec);
      if (!o->output.empty()) WriteFile(o->output, response.png());
      response.clear_png();
      return response;
    };
    if (!o->watch) {
      const v1::PreviewRigResponse response = once();
      if (globals->json) {
        std::printf("%s\n", ToJson(response, true).c_str());
      } else {
        for (const std::string& line : PreviewLines(response)) std::printf("%s\n", TerminalSafe(line).c_str());
        if (!o->output.empty()) std::printf("wrote %s\n", TerminalSafe(o->output).c_str());
      }
      return;
    }
    int drawn = 0;  // redrawn in place, as `sltune watch` does
    while (!TerminationUnderway()) {
      const std::vector<std::string> lines = PreviewLines(once());
      if (drawn > 0) std::printf("\x1b[%dF", drawn);
      for (const std::string& line : lines) std::printf("\x1b[2K%s\n", FitToColumns(line, 160).c_str());
      drawn = static_cast<int>(lines.size());
      std::fflush(stdout);
      std::this_thread::sleep_for(std::chrono::duration<double>(o->interval_s));
    }
  });
}

void AddExposure(CLI::App& rig, const std::shared_ptr<GlobalOptions>& globals) {
  struct Options {
    std::string spec;
    bool find = false;
    double set_us = 0;
    int max_steps = 0;
  };
  auto o = std::make_shared<Options>();
  CLI::App* exposure = rig.add_subcommand(
      "exposure", "the camera's exposure: read it, --set it, or --auto: find the exposure at which the projector's "
                  "white reads " + Pct(core::kExposureTargetLow) + " to " + Pct(core::kExposureTargetHigh) +
                  " of full scale with under " + Pct(core::kExposureMaxSaturated) + " saturated, and print the line "
                  "that keeps it");
  exposure->add_option("spec", o->spec, "the rig")->required();
  exposure->add_flag("--auto", o->find, "search the exposure (shows white)");
  exposure->add_option("--set", o->set_us, "set this exposure, microseconds, " + core::kExposureUsRange.Text() +
                                               " and within the camera's range");
  exposure->add_option("--max-steps", o->max_steps,
                       "--auto: frames grabbed at most, " + core::kExposureStepsRange.Text() + ", default " +
                           std::to_string(core::kDefaultExposureSteps));
  exposure->callback([globals, o, exposure] {
    v1::RigExposureRequest request;
    request.set_rig(o->spec);
    request.set_find(o->find);
    if (exposure->count("--set") > 0) request.set_exposure_us(o->set_us);
    if (exposure->count("--max-steps") > 0) request.set_max_steps(o->max_steps);
    auto connection = globals->Connect();
    auto context = connection->NewContext(0);
    v1::RigExposureResponse response;
    connection->Check(connection->stub().RigExposure(context.get(), request, &response), "RigExposure " + o->spec);
    if (globals->json) {
      std::printf("%s\n", ToJson(response, true).c_str());
      return;
    }
    for (int i = 0; i < response.steps_size(); ++i) {
      const v1::ExposureStep& step = response.steps(i);
      std::printf("step %2d  %10s us  white %s, %s saturated\n", i + 1, core::FormatNumber(step.exposure_us()).c_str(),
                  Pct(step.white_level()).c_str(), Pct(step.saturated_fraction()).c_str());
    }
    std::printf("exposure %s us (the camera allows [%s, %s] us)\n", core::FormatNumber(response.exposure_us()).c_str(),
                core::FormatNumber(response.min_us()).c_str(), core::FormatNumber(response.max_us()).c_str());
    if (o->find)
      std::printf("white reads %s of full scale, %s saturated\n", Pct(response.white_level()).c_str(),
                  Pct(response.saturated_fraction()).c_str());
    std::printf("keep it: %s\n", TerminalSafe(response.keep()).c_str());
  });
}

}  // namespace

void AddRigSetupCommands(CLI::App& rig, const std::shared_ptr<GlobalOptions>& globals) {
  AddShow(rig, globals);
  AddPreview(rig, globals);
  AddExposure(rig, globals);
}

}  // namespace sltune::client
