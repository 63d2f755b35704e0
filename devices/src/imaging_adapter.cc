#include "sltune/devices/imaging_adapter.h"

namespace sltune::devices {

RigImagingSystem::RigImagingSystem(Rig& rig, std::string_view owner, const CaptureOptions& options)
    : rig_(rig),
      owner_(owner),
      description_(rig.Describe()),
      options_(options),
      pattern_length_(options.axis == PatternAxis::kRows ? description_.projector_rows
                                                          : description_.projector_columns) {}

core::Status RigImagingSystem::Capture(const core::PatternSet& patterns, std::vector<float>* images) {
  auto captured = rig_.Capture(owner_, patterns, options_);
  if (!captured.ok()) return captured.status();
  const std::size_t plane = static_cast<std::size_t>(width()) * height();
  images->clear();
  images->reserve(plane * captured->size());
  for (const CameraImage& img : *captured) {
    if (img.width != width() || img.height != height() || img.pixels.size() != plane)
      return core::Internal("rig '" + description_.spec + "' returned a " + std::to_string(img.width) + "x" +
                            std::to_string(img.height) + " image; it describes itself as " +
                            std::to_string(width()) + "x" + std::to_string(height()));
    images->insert(images->end(), img.pixels.begin(), img.pixels.end());
  }
  captures_ += static_cast<long long>(captured->size());
  return core::Status::Ok();
}

}  // namespace sltune::devices
