// Calibration files (docs/calibration.md) as `sltune scan --calibration` and the
// daemon's Scan and Decode read them: the daemon parses what a client sends
// (ScanRequest.calibration_json). Properties: no crash; a refusal has a bounded
// message; an accepted calibration passes Check(), writes back to the same
// text, and triangulates (when its camera is small enough to do so per input)
// a column ramp into counts that add up, with every point finite, in front and
// within the depth range.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz/fuzz_checks.h"
#include "sltune/scan/calibration_json.h"
#include "sltune/scan/triangulation.h"

namespace {

// Pixels triangulated per input at most: a real camera (640 x 480) is parsed
// and checked, but triangulating it on every input would stall the search.
constexpr long long kMaxFuzzPixels = 64 * 64;

void CheckTriangulation(const sltune::scan::Calibration& calibration) {
  const int width = calibration.camera.width, height = calibration.camera.height;
  if (static_cast<long long>(width) * height > kMaxFuzzPixels) return;
  // Every projector column from one end to the other, and undecided pixels.
  const double columns = calibration.projector.width;
  std::vector<float> column_map(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  for (std::size_t i = 0; i < column_map.size(); ++i)
    column_map[i] =
        i % 7 == 3 ? NAN : static_cast<float>(columns * static_cast<double>(i) / column_map.size());
  const sltune::scan::TriangulationOptions options;
  auto depth = sltune::scan::Triangulate(calibration, column_map, width, height, options);
  if (!depth.ok())
    sltune::fuzz::Fail("an accepted calibration does not triangulate", depth.status().message());
  const auto& c = depth->counts;
  if (c.undecided + c.points + c.grazing + c.behind + c.out_of_range + c.outside_projector +
          c.unconverged !=
      static_cast<long long>(column_map.size()))
    sltune::fuzz::Fail("triangulation counts do not add up to the pixels", "");
  if (static_cast<long long>(depth->points.size()) != c.points)
    sltune::fuzz::Fail("points != counts.points", "");
  for (const auto& p : depth->points)
    if (!std::isfinite(p.x) || !std::isfinite(p.y) ||
        !(p.z >= options.min_depth_m && p.z <= options.max_depth_m))
      sltune::fuzz::Fail("a triangulated point is not finite or outside the depth range", "");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto calibration = sltune::scan::CalibrationFromJson(text);
  if (!calibration.ok()) {
    sltune::fuzz::CheckMessage(calibration.status().message());
    return 0;
  }
  if (auto status = calibration->Check(); !status.ok())
    sltune::fuzz::Fail("an accepted calibration fails Check()", status.message());
  const std::string written = sltune::scan::CalibrationToJson(*calibration);
  auto again = sltune::scan::CalibrationFromJson(written);
  if (!again.ok()) sltune::fuzz::Fail("a written calibration is refused", again.status().message());
  if (sltune::scan::CalibrationToJson(*again) != written)
    sltune::fuzz::Fail("a written calibration reads back differently", written.substr(0, 200));
  CheckTriangulation(*calibration);
  return 0;
}
