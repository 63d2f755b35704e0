// Camera frames as the RigAgent protocol and the Tuner API's Decode carry
// them. The input is a 6-byte header (format, width and height as 16-bit
// little-endian, bit depth) and the pixel bytes. Properties: no crash; a
// refusal says why; an accepted frame encodes and decodes back to the same
// pixels, bit for bit.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string_view>

#include "fuzz/fuzz_checks.h"
#include "sltune/devices/frame_codec.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sltune::devices;
  constexpr std::size_t kHeader = 6;
  if (size < kHeader) return 0;
  const auto format = static_cast<FrameFormat>(data[0] % 5);  // 4: a number no format has
  const int width = data[1] | (data[2] << 8);
  const int height = data[3] | (data[4] << 8);
  const int bit_depth = static_cast<std::int8_t>(data[5]);
  const std::string_view pixels(reinterpret_cast<const char*>(data) + kHeader, size - kHeader);
  auto image = DecodeFrame(format, width, height, bit_depth, pixels);
  if (!image.ok()) {
    sltune::fuzz::CheckMessage(image.status().message());
    return 0;
  }
  const EncodedFrame encoded = EncodeFrame(*image);
  auto again = DecodeFrame(encoded.format, encoded.width, encoded.height, encoded.bit_depth, encoded.data);
  if (!again.ok()) sltune::fuzz::Fail("an encoded frame is refused", again.status().message());
  if (again->width != image->width || again->height != image->height || again->bit_depth != image->bit_depth ||
      again->pixels.size() != image->pixels.size() ||
      std::memcmp(again->pixels.data(), image->pixels.data(), image->pixels.size() * sizeof(float)) != 0)
    sltune::fuzz::Fail("a frame encoded and decoded again differs", FrameFormatName(encoded.format));
  return 0;
}
