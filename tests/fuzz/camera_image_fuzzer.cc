// The camera images `sltune decode IMAGE...` reads (PNG, or any format
// OpenCV's imdecode takes). OpenCV's decoders are Debian's, not instrumented:
// this harness finds what our conversion does with what they return, and
// ASan still sees their heap. Properties: no crash, no exception but
// CommandError; an accepted image is a whole grey frame.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz/fuzz_checks.h"
#include "sltune/client/exit_codes.h"
#include "sltune/client/formats.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  sltune::v1::Frame frame;
  try {
    frame = sltune::client::FrameFromImage(bytes, "fuzz.png", 0);
  } catch (const sltune::client::CommandError& error) {
    sltune::fuzz::CheckMessage(error.what());
    return 0;
  }
  const std::size_t bytes_per_pixel = frame.format() == sltune::v1::PIXEL_FORMAT_GRAY8 ? 1 : 2;
  if (frame.width() <= 0 || frame.height() <= 0 ||
      frame.data().size() != bytes_per_pixel * static_cast<std::size_t>(frame.width()) * frame.height())
    sltune::fuzz::Fail("an accepted image is not a whole frame", frame.ShortDebugString().substr(0, 200));
  return 0;
}
