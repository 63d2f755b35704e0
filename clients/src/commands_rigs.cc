// rig check: what a rig can do, measured by the daemon (CheckRig). The set-up
// commands (rig show, preview, exposure) are in commands_rig_setup.cc.
#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "printed.h"
#include "sltune/client/spec.h"

namespace sltune::client {
namespace {

// The readable report: one line per measurement, then the warnings.
std::string RenderRigCheck(const v1::RigCheckReport& r) {
  const v1::RigInfo& rig = r.rig();
  std::string out;
  auto line = [&](const char* label, const std::string& text) { out += Printed("%-15s%s\n", label, text.c_str()); };
  line("rig", rig.spec() + " (" + rig.kind() + (rig.is_virtual() ? ", virtual" : "") + ")");
  line("camera", Printed("%d x %d, %d bit", rig.camera_width(), rig.camera_height(), rig.bit_depth()));
  line("projector", Printed("N = %d columns, %d rows", rig.projector_columns(), rig.projector_rows()));
  line("capture rate", Printed("%.2f patterns/s (%lld patterns in %.2f s)", r.capture_rate_hz(),
                               static_cast<long long>(r.captures()), r.seconds()));
  line("latency", r.latency_frames() >= 0 ? Printed("%d frames", r.latency_frames())
                                          : std::string("not measured (not a projector-camera rig)"));
  line("dropped", Printed("%lld frames dropped, %lld patterns captured again", static_cast<long long>(r.dropped_frames()),
                          static_cast<long long>(r.retried_frames())));
  line("levels", Printed("black %.4f, white %.4f, contrast %.4f", r.black_level(), r.white_level(), r.contrast()));
  line("lit pixels", Printed("%.1f %% (white - black > 10 %% of full scale); saturated %.2f %%", 100 * r.lit_fraction(),
                             100 * r.saturated_fraction()));
  line("noise", Printed("%.5f of full scale (%.2f counts) per pixel, median", r.noise(), r.noise_counts()));
  if (r.support_measured()) {
    line("column support",
         Printed("%d columns (measured with B = %d) against stride B = %d: strided Jacobian %s (%lld pixels with "
                 "ground truth)",
                 r.column_support(), r.support_stride(), r.stride(), r.jacobian_exact() ? "exact" : "NOT exact",
                 static_cast<long long>(r.truth_pixels())));
  } else {
    line("column support", "not measured");
  }
  for (const std::string& warning : r.warnings()) out += "warning: " + warning + "\n";
  return out;
}

}  // namespace

void AddRigCommands(CLI::App& app, const std::shared_ptr<GlobalOptions>& globals) {
  CLI::App* rig = app.add_subcommand("rig", "work with one rig (see `sltune rigs` for the list)");
  rig->require_subcommand(1);

  struct CheckOptions {
    std::string spec;
    int noise_frames = 0;
    int stride = 0;
    bool no_support = false;
  };
  auto options = std::make_shared<CheckOptions>();
  CLI::App* check = rig->add_subcommand(
      "check", "measure a rig: resolution, bit depth, capture rate, latency, noise, contrast, and whether the "
               "strided Jacobian is exact for it (docs/hardware.md, \"Checking a rig\")");
  check->add_option("spec", options->spec, "the rig, e.g. sim:board or libcamera:0?...")->required();
  check->add_option("--noise-frames", options->noise_frames, "mid-grey captures for the noise estimate, default 8, [2, 32]");
  check->add_option("--stride", options->stride, "B the blur support is judged against, default 7, [2, 64]");
  check->add_flag("--no-support", options->no_support,
                  "skip the ground truth and the Jacobian (the column support; most of the check's captures)");
  check->callback([globals, options, check] {
    v1::CheckRigRequest request;
    request.set_spec(options->spec);
    if (check->count("--noise-frames") > 0) request.set_noise_frames(options->noise_frames);
    if (check->count("--stride") > 0) request.set_stride(options->stride);
    if (options->no_support) request.set_measure_support(false);
    auto connection = globals->Connect();
    auto context = connection->NewContext(0);  // a check captures for as long as the rig needs
    v1::RigCheckReport report;
    connection->Check(connection->stub().CheckRig(context.get(), request, &report), "CheckRig " + options->spec);
    if (globals->json) {
      std::printf("%s\n", ToJson(report, true).c_str());
      return;
    }
    std::printf("%s", RenderRigCheck(report).c_str());
  });
  AddRigSetupCommands(*rig, globals);
}

}  // namespace sltune::client
