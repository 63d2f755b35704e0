#include "sltune/devices/frame_codec.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <vector>

namespace sltune::devices {
namespace {

constexpr int kMaxIntegerBits = 16;

std::vector<float> LevelTable(int bit_depth) {
  std::vector<float> table(std::size_t{1} << bit_depth);
  for (std::size_t r = 0; r < table.size(); ++r) table[r] = NormalisedLevel(static_cast<int>(r), bit_depth);
  return table;
}

// The raw levels of `image` at its bit depth when they reproduce every pixel
// exactly (bit patterns compared, so -0.0 or a 1-ulp difference falls back to floats).
bool ExactLevels(const CameraImage& image, std::vector<std::uint16_t>* levels) {
  const int bits = image.bit_depth;
  if (bits < 1 || bits > kMaxIntegerBits) return false;
  const std::vector<float> table = LevelTable(bits);
  const float max_level = static_cast<float>(table.size() - 1);
  levels->resize(image.pixels.size());
  for (std::size_t i = 0; i < image.pixels.size(); ++i) {
    const float v = image.pixels[i];
    if (!(v >= 0.0f && v <= 1.0f)) return false;
    const auto r = static_cast<std::uint16_t>(std::lround(v * max_level));
    if (std::bit_cast<std::uint32_t>(table[r]) != std::bit_cast<std::uint32_t>(v)) return false;
    (*levels)[i] = r;
  }
  return true;
}

}  // namespace

const char* FrameFormatName(FrameFormat format) {
  switch (format) {
    case FrameFormat::kGray8:
      return "GRAY8";
    case FrameFormat::kGray16Le:
      return "GRAY16_LE";
    case FrameFormat::kFloat32Le:
      return "FLOAT32_LE";
    case FrameFormat::kUnspecified:
      break;
  }
  return "UNSPECIFIED";
}

int BytesPerPixel(FrameFormat format) {
  switch (format) {
    case FrameFormat::kGray8:
      return 1;
    case FrameFormat::kGray16Le:
      return 2;
    case FrameFormat::kFloat32Le:
      return 4;
    case FrameFormat::kUnspecified:
      break;
  }
  return 0;
}

float NormalisedLevel(int level, int bit_depth) {
  const float max_level = static_cast<float>((1 << bit_depth) - 1);
  return static_cast<float>(level) * (1.0f / max_level);
}

EncodedFrame EncodeFrame(const CameraImage& image) {
  EncodedFrame frame;
  frame.width = image.width;
  frame.height = image.height;
  frame.bit_depth = image.bit_depth;
  std::vector<std::uint16_t> levels;
  if (ExactLevels(image, &levels)) {
    if (image.bit_depth <= 8) {
      frame.format = FrameFormat::kGray8;
      frame.data.resize(levels.size());
      for (std::size_t i = 0; i < levels.size(); ++i) frame.data[i] = static_cast<char>(levels[i]);
    } else {
      frame.format = FrameFormat::kGray16Le;
      frame.data.resize(2 * levels.size());
      for (std::size_t i = 0; i < levels.size(); ++i) {
        frame.data[2 * i] = static_cast<char>(levels[i] & 0xff);
        frame.data[2 * i + 1] = static_cast<char>(levels[i] >> 8);
      }
    }
    return frame;
  }
  frame.format = FrameFormat::kFloat32Le;
  frame.data.resize(4 * image.pixels.size());
  for (std::size_t i = 0; i < image.pixels.size(); ++i) {
    const std::uint32_t bits = std::bit_cast<std::uint32_t>(image.pixels[i]);
    for (int b = 0; b < 4; ++b) frame.data[4 * i + b] = static_cast<char>((bits >> (8 * b)) & 0xff);
  }
  return frame;
}

core::StatusOr<CameraImage> DecodeFrame(FrameFormat format, int width, int height, int bit_depth,
                                        std::string_view data) {
  const int bytes_per_pixel = BytesPerPixel(format);
  if (bytes_per_pixel == 0)
    return core::InvalidArgument("frame format " + std::to_string(static_cast<int>(format)) +
                                 " is not GRAY8 (1), GRAY16_LE (2) or FLOAT32_LE (3)");
  if (width < 1 || height < 1 || width > 65536 || height > 65536)
    return core::InvalidArgument("frame size " + std::to_string(width) + "x" + std::to_string(height) +
                                 " is outside 1..65536 per side");
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  if (data.size() != pixels * bytes_per_pixel)
    return core::InvalidArgument("a " + std::to_string(width) + "x" + std::to_string(height) + " " +
                                 FrameFormatName(format) + " frame has " + std::to_string(pixels * bytes_per_pixel) +
                                 " bytes, got " + std::to_string(data.size()));
  const int max_bits = format == FrameFormat::kGray8 ? 8 : format == FrameFormat::kGray16Le ? 16 : 32;
  if (bit_depth < 1 || bit_depth > max_bits)
    return core::InvalidArgument(std::string(FrameFormatName(format)) + " frame bit_depth must be in [1, " +
                                 std::to_string(max_bits) + "], got " + std::to_string(bit_depth));
  CameraImage image;
  image.width = width;
  image.height = height;
  image.bit_depth = bit_depth;
  image.pixels.resize(pixels);
  const auto* bytes = reinterpret_cast<const unsigned char*>(data.data());
  if (format == FrameFormat::kFloat32Le) {
    for (std::size_t i = 0; i < pixels; ++i) {
      std::uint32_t bits = 0;
      for (int b = 0; b < 4; ++b) bits |= static_cast<std::uint32_t>(bytes[4 * i + b]) << (8 * b);
      const float v = std::bit_cast<float>(bits);
      if (!(v >= 0.0f && v <= 1.0f))
        return core::InvalidArgument("FLOAT32_LE pixel " + std::to_string(i) + " is " + core::FormatNumber(v) +
                                     "; values must be in [0, 1]");
      image.pixels[i] = v;
    }
    return image;
  }
  const std::vector<float> table = LevelTable(bit_depth);
  for (std::size_t i = 0; i < pixels; ++i) {
    const std::size_t level = bytes_per_pixel == 1 ? bytes[i]
                                                   : static_cast<std::size_t>(bytes[2 * i]) |
                                                         (static_cast<std::size_t>(bytes[2 * i + 1]) << 8);
    if (level >= table.size())
      return core::InvalidArgument(std::string(FrameFormatName(format)) + " pixel " + std::to_string(i) +
                                   " has level " + std::to_string(level) + ", above 2^" + std::to_string(bit_depth) +
                                   " - 1");
    image.pixels[i] = table[level];
  }
  return image;
}

}  // namespace sltune::devices
