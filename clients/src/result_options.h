// Internal to the CLI: the options that choose what a command projects and
// decodes with (eval, decode, scan): --session/--code/--patterns, --decoder
// and the decode window and thresholds.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"
#include "printed.h"
#include "sltune/client/spec.h"
#include "sltune/core/limits.h"
#include "sltune/v1/tuner.pb.h"

namespace sltune::client {

inline bool EndsWith(const std::string& text, const std::string& suffix) {
  return text.size() >= suffix.size() && text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Where a command's patterns come from: exactly one of --session, --code, --patterns.
struct PatternChoice {
  std::string session_id, checkpoint_id, code, file;
  int num_patterns = 0;  // 0: not given, the code's own K (the daemon's PatternSource rule)

  void AddOptions(CLI::App* command) {
    command->add_option("--session", session_id, "a session's patterns (and, by default, its decoder)");
    command->add_option("--checkpoint", checkpoint_id, "with --session: this checkpoint's (see `sltune checkpoints`)");
    command->add_option("--code", code, "a classic code: mps16, hamiltonian, gray, gray-ps (Gray + phase shift), alacarte");
    command->add_option("--patterns", file, "a pattern file (docs/pattern-format.md), as `patterns get --format json`")
        ->check(CLI::ExistingFile);
    command
        ->add_option("-K,--num-patterns", num_patterns,
                     "K for --code (default the code's own: 4; gray: B + 2 without inverses, 2B with them, "
                     "B = bits of N, e.g. 12 or 20 for N = 1024; gray-ps: 8 phase steps + the Gray bits of its "
                     "16-column half periods, without or with inverses, e.g. 15 or 22 for N = 1024)")
        ->check(CLI::Range(2, 32));
  }
  v1::PatternSource ToProto() const {
    const int given = !session_id.empty() + !code.empty() + !file.empty();
    if (given != 1) throw CommandError(ExitCode::kUsage, "give exactly one of --session, --code and --patterns");
    if (!checkpoint_id.empty() && session_id.empty())
      throw CommandError(ExitCode::kUsage, "--checkpoint needs --session");
    v1::PatternSource source;
    if (!session_id.empty()) {
      source.mutable_session()->set_session_id(session_id);
      source.mutable_session()->set_checkpoint_id(checkpoint_id);
    } else if (!code.empty()) {
      source.set_code(code);
      source.set_num_patterns(num_patterns);
    } else {
      *source.mutable_patterns() = PatternsFromJson(ReadFile(file), file);
    }
    return source;
  }
};

// --decoder's help, for eval, decode and scan alike: the daemon's
// DecoderOrDefault rule, in words.
inline std::string DecoderHelp(bool with_tuning) {
  return std::string("session (the session's, default with --session), ") + core::kOwnDecoderSpec +
         " (the code's own decoder, for --code gray or gray-ps; default for gray-ps), a spec (zncc, zncc5, "
         "zncc-nn5; default " +
         core::kDefaultDecoderSpec +
         (with_tuning ? std::string(", or ") + core::kDefaultTunedDecoderSpec + " with --tune-decoder" : "") +
         ", otherwise) or a decoder JSON file (from `decoder get`)";
}

// --decoder: "session" (the session's own), a spec ("zncc5"), or a decoder
// file (as `decoder get` writes). Without one the source stays unset: the
// daemon's default (DecoderOrDefault: the session's with --session, else
// core::kDefaultDecoderSpec, or core::kDefaultTunedDecoderSpec when tuned).
inline v1::DecoderSource DecoderFrom(const std::string& decoder, const PatternChoice& patterns, int tune_iterations) {
  v1::DecoderSource source;
  if (decoder == "session") {
    if (patterns.session_id.empty()) throw CommandError(ExitCode::kUsage, "--decoder session needs --session");
    source.mutable_session()->set_session_id(patterns.session_id);
    source.mutable_session()->set_checkpoint_id(patterns.checkpoint_id);
  } else if (EndsWith(decoder, ".json")) {
    FromJson(ReadFile(decoder), decoder, source.mutable_weights());
  } else if (!decoder.empty()) {
    source.set_spec(decoder);
  }
  source.set_tune_iterations(tune_iterations);
  return source;
}

struct DecodeFlags {
  int min_column = -1, max_column = -1;
  double min_score = -1.0, min_feature_std = 1e-6;

  void AddOptions(CLI::App* command) {
    command->add_option("--min-column", min_column, "search window start (-1: the projector's first column)");
    command->add_option("--max-column", max_column, "search window end (-1: the projector's last column)");
    command->add_option("--min-score", min_score, "best ZNCC below this: undecided, [-1, 1]")->check(CLI::Range(-1.0, 1.0));
    command->add_option("--min-feature-std", min_feature_std, "flatter pixels than this: undecided");
  }
  // Every field is sent (each is optional in the API; these are its defaults).
  v1::DecodeOptions ToProto() const {
    v1::DecodeOptions options;
    options.set_min_column(min_column);
    options.set_max_column(max_column);
    options.set_min_score(min_score);
    options.set_min_feature_std(min_feature_std);
    return options;
  }
};

// Which pixels a scan counts as lit (LitOptions, core/lit_mask.h; unset = the
// daemon's defaults, which the help names from core's one home).
struct LitFlags {
  bool off = false;
  double noise_sigmas = -1, contrast_fraction = -1, noise = -1;  // < 0: not given

  void AddOptions(CLI::App* command) {
    command->add_flag("--no-lit-check", off,
                      "decide every pixel, lit or not (no black and white frames; points may lie in shadows)");
    command
        ->add_option("--lit-sigmas", noise_sigmas,
                     Printed("lit: white - black must exceed this many noise deviations (default %g)",
                             core::kDefaultLitNoiseSigmas))
        ->check(CLI::Range(core::kLitNoiseSigmasRange.lo, core::kLitNoiseSigmasRange.hi));
    command
        ->add_option("--lit-fraction", contrast_fraction,
                     Printed("lit: ... and this fraction of the rig's lit contrast; lower keeps more of dark "
                             "surfaces, higher drops more of the light scattered into shadows (default %g)",
                             core::kDefaultLitContrastFraction))
        ->check(CLI::Range(core::kLitContrastFractionRange.lo, core::kLitContrastFractionRange.hi));
    command
        ->add_option("--lit-noise", noise,
                     "lit: the camera noise at black, [0, 1] units, e.g. `sltune rig check`'s (default: measured "
                     "from the black frame)")
        ->check(CLI::Range(core::kLitNoiseRange.lo, core::kLitNoiseRange.hi));
  }
  v1::LitOptions ToProto() const {
    v1::LitOptions options;
    if (off) options.set_disabled(true);
    if (noise_sigmas >= 0) options.set_noise_sigmas(noise_sigmas);
    if (contrast_fraction >= 0) options.set_min_contrast_fraction(contrast_fraction);
    if (noise >= 0) options.set_noise(noise);
    return options;
  }
};

// --no-consistency-check, --consistency-window, --max-column-jump: the
// neighbourhood check of a scan's columns (ConsistencyOptions; unset = the
// daemon's defaults, core/limits.h).
struct ConsistencyFlags {
  bool off = false;
  int window = 0;         // 0: not given
  double max_jump = -1;   // < 0: not given

  void AddOptions(CLI::App* command) {
    command->add_flag("--no-consistency-check", off,
                      "keep every decided column, even one that disagrees with its neighbours (outliers stay)");
    command
        ->add_option("--consistency-window", window,
                     Printed("consistency: the odd window side in pixels whose median a column is checked "
                             "against (default %d)",
                             core::kDefaultConsistencyWindow))
        ->check(CLI::Range(core::kConsistencyWindowRange.lo, core::kConsistencyWindowRange.hi));
    command
        ->add_option("--max-column-jump", max_jump,
                     Printed("consistency: refuse a column farther than this many projector columns from its "
                             "window's median (default 0 = %g x the calibration's projector fx / camera fx)",
                             core::kDefaultConsistencySteps))
        ->check(CLI::Range(core::kConsistencyJumpRange.lo, core::kConsistencyJumpRange.hi));
  }
  v1::ConsistencyOptions ToProto() const {
    v1::ConsistencyOptions options;
    if (off) options.set_disabled(true);
    if (window > 0) options.set_window(window);
    if (max_jump >= 0) options.set_max_jump(max_jump);
    return options;
  }
};

// How a scan's pixels become points (TriangulationOptions; unset = the daemon's defaults).
struct TriangulationFlags {
  double min_cos_incidence = -1, min_depth_m = -1, max_depth_m = -1;  // < 0: not given

  void AddOptions(CLI::App* command) {
    command->add_option("--min-cos", min_cos_incidence,
                        "leave out rays meeting the projector's column plane at |cos| below this (grazing; default 0.01)");
    command->add_option("--min-depth", min_depth_m, "leave out points nearer than this, metres (default 0.05)");
    command->add_option("--max-depth", max_depth_m, "leave out points farther than this, metres (default 20)");
  }
  v1::TriangulationOptions ToProto() const {
    v1::TriangulationOptions options;
    if (min_cos_incidence >= 0) options.set_min_cos_incidence(min_cos_incidence);
    if (min_depth_m >= 0) options.set_min_depth_m(min_depth_m);
    if (max_depth_m >= 0) options.set_max_depth_m(max_depth_m);
    return options;
  }
};

}  // namespace sltune::client
