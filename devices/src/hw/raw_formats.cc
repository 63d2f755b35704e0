#include "sltune/devices/hw/raw_formats.h"

namespace sltune::devices::hw {

namespace {

// How a format's bytes become luminance.
// kMonoLsb10/12: GenICam's Mono10p/Mono12p, the pixels' bits one after
// another, least significant first (not the CSI-2 layout of R10_CSI2P).
enum class Layout { kMono8, kMono16, kMonoCsi2p10, kMonoCsi2p12, kMonoLsb10, kMonoLsb12, kBayer8, kBayer16,
                    kBayerCsi2p10, kBayerCsi2p12, kYuyv, kUyvy, kYPlane, kRgb24, kRgbx32Last, kRgbx32First };

struct Entry {
  const char* name;
  Layout layout;
  int bits;
};

// In order of preference.
constexpr Entry kEntries[] = {
    {"R12", Layout::kMono16, 12}, {"R10", Layout::kMono16, 10}, {"R10_CSI2P", Layout::kMonoCsi2p10, 10},
    {"R8", Layout::kMono8, 8},
    // GenICam-only layouts, by their PFNC names (the GenICam camera maps the rest to the names above).
    {"Mono16", Layout::kMono16, 16}, {"Mono12p", Layout::kMonoLsb12, 12}, {"Mono10p", Layout::kMonoLsb10, 10},
    {"SRGGB16", Layout::kBayer16, 16}, {"SGRBG16", Layout::kBayer16, 16}, {"SGBRG16", Layout::kBayer16, 16},
    {"SBGGR16", Layout::kBayer16, 16},
    {"SRGGB12", Layout::kBayer16, 12}, {"SGRBG12", Layout::kBayer16, 12}, {"SGBRG12", Layout::kBayer16, 12},
    {"SBGGR12", Layout::kBayer16, 12},
    {"SRGGB12_CSI2P", Layout::kBayerCsi2p12, 12}, {"SGRBG12_CSI2P", Layout::kBayerCsi2p12, 12},
    {"SGBRG12_CSI2P", Layout::kBayerCsi2p12, 12}, {"SBGGR12_CSI2P", Layout::kBayerCsi2p12, 12},
    {"SRGGB10", Layout::kBayer16, 10}, {"SGRBG10", Layout::kBayer16, 10}, {"SGBRG10", Layout::kBayer16, 10},
    {"SBGGR10", Layout::kBayer16, 10},
    {"SRGGB10_CSI2P", Layout::kBayerCsi2p10, 10}, {"SGRBG10_CSI2P", Layout::kBayerCsi2p10, 10},
    {"SGBRG10_CSI2P", Layout::kBayerCsi2p10, 10}, {"SBGGR10_CSI2P", Layout::kBayerCsi2p10, 10},
    {"SRGGB8", Layout::kBayer8, 8}, {"SGRBG8", Layout::kBayer8, 8}, {"SGBRG8", Layout::kBayer8, 8},
    {"SBGGR8", Layout::kBayer8, 8},
    {"NV12", Layout::kYPlane, 8}, {"NV21", Layout::kYPlane, 8}, {"NV16", Layout::kYPlane, 8},
    {"NV61", Layout::kYPlane, 8}, {"YUV420", Layout::kYPlane, 8}, {"YVU420", Layout::kYPlane, 8},
    {"YUV422", Layout::kYPlane, 8},
    {"YUYV", Layout::kYuyv, 8}, {"YVYU", Layout::kYuyv, 8}, {"UYVY", Layout::kUyvy, 8}, {"VYUY", Layout::kUyvy, 8},
    // DRM byte orders (little-endian words): RGB888 is B, G, R in memory; XRGB8888 is B, G, R, X.
    {"RGB888", Layout::kRgb24, 8}, {"BGR888", Layout::kRgb24, 8},
    {"XRGB8888", Layout::kRgbx32Last, 8}, {"XBGR8888", Layout::kRgbx32Last, 8},
    {"ARGB8888", Layout::kRgbx32Last, 8}, {"ABGR8888", Layout::kRgbx32Last, 8},
    {"RGBX8888", Layout::kRgbx32First, 8}, {"BGRX8888", Layout::kRgbx32First, 8},
    {"RGBA8888", Layout::kRgbx32First, 8}, {"BGRA8888", Layout::kRgbx32First, 8},
};

bool IsBayer(Layout layout) {
  return layout == Layout::kBayer8 || layout == Layout::kBayer16 || layout == Layout::kBayerCsi2p10 ||
         layout == Layout::kBayerCsi2p12;
}
bool IsRaw(Layout layout) {
  return IsBayer(layout) || layout == Layout::kMono8 || layout == Layout::kMono16 ||
         layout == Layout::kMonoCsi2p10 || layout == Layout::kMonoCsi2p12 || layout == Layout::kMonoLsb10 ||
         layout == Layout::kMonoLsb12;
}

const Entry* FindEntry(std::string_view name) {
  for (const Entry& entry : kEntries)
    if (name == entry.name) return &entry;
  return nullptr;
}

// Bytes a row of `width` pixels needs at least.
std::size_t RowBytes(Layout layout, int width) {
  const std::size_t w = static_cast<std::size_t>(width);
  switch (layout) {
    case Layout::kMono8:
    case Layout::kBayer8:
    case Layout::kYPlane: return w;
    case Layout::kMono16:
    case Layout::kBayer16:
    case Layout::kYuyv:
    case Layout::kUyvy: return 2 * w;
    case Layout::kMonoCsi2p10:
    case Layout::kBayerCsi2p10: return (w + 3) / 4 * 5;
    case Layout::kMonoCsi2p12:
    case Layout::kBayerCsi2p12: return (w + 1) / 2 * 3;
    case Layout::kMonoLsb10: return (10 * w + 7) / 8;
    case Layout::kMonoLsb12: return (12 * w + 7) / 8;
    case Layout::kRgb24: return 3 * w;
    case Layout::kRgbx32Last:
    case Layout::kRgbx32First: return 4 * w;
  }
  return w;
}

// The raw value of pixel x of a row, for the mono and Bayer layouts.
unsigned RawValue(const std::uint8_t* row, int x, Layout layout) {
  switch (layout) {
    case Layout::kMono8:
    case Layout::kBayer8: return row[x];
    case Layout::kMono16:
    case Layout::kBayer16: return row[2 * x] | (static_cast<unsigned>(row[2 * x + 1]) << 8);
    case Layout::kMonoCsi2p10:
    case Layout::kBayerCsi2p10: {  // 4 pixels in 5 bytes: 4 high bytes, then the 2-bit remainders
      const std::uint8_t* group = row + (x / 4) * 5;
      return (static_cast<unsigned>(group[x % 4]) << 2) | ((group[4] >> (2 * (x % 4))) & 3u);
    }
    case Layout::kMonoCsi2p12:
    case Layout::kBayerCsi2p12: {  // 2 pixels in 3 bytes
      const std::uint8_t* group = row + (x / 2) * 3;
      return (static_cast<unsigned>(group[x % 2]) << 4) | ((group[2] >> (4 * (x % 2))) & 15u);
    }
    case Layout::kMonoLsb10:
    case Layout::kMonoLsb12: {  // a value of more than 8 bits always spans the two bytes read
      const unsigned bits = layout == Layout::kMonoLsb10 ? 10u : 12u;
      const std::size_t first_bit = static_cast<std::size_t>(x) * bits;
      const std::uint8_t* at = row + first_bit / 8;
      const unsigned word = at[0] | (static_cast<unsigned>(at[1]) << 8);
      return (word >> (first_bit % 8)) & ((1u << bits) - 1u);
    }
    case Layout::kYuyv: return row[2 * x];
    case Layout::kUyvy: return row[2 * x + 1];
    case Layout::kYPlane: return row[x];
    case Layout::kRgb24: return (0u + row[3 * x] + row[3 * x + 1] + row[3 * x + 2] + 1u) / 3u;
    case Layout::kRgbx32Last: return (0u + row[4 * x] + row[4 * x + 1] + row[4 * x + 2] + 1u) / 3u;
    case Layout::kRgbx32First: return (0u + row[4 * x + 1] + row[4 * x + 2] + row[4 * x + 3] + 1u) / 3u;
  }
  return 0;
}

}  // namespace

const std::vector<RawFormatInfo>& RawFormats() {
  static const std::vector<RawFormatInfo> formats = [] {
    std::vector<RawFormatInfo> out;
    for (const Entry& entry : kEntries)
      out.push_back(RawFormatInfo{entry.name, entry.bits, IsBayer(entry.layout), IsRaw(entry.layout)});
    return out;
  }();
  return formats;
}

core::StatusOr<RawFormatInfo> FindRawFormat(std::string_view name) {
  const Entry* entry = FindEntry(name);
  if (entry == nullptr)
    return core::NotFound("camera format '" + std::string(name) + "' is not one sltune can turn into luminance");
  return RawFormatInfo{entry->name, entry->bits, IsBayer(entry->layout), IsRaw(entry->layout)};
}

core::StatusOr<CameraImage> RawToLuminance(std::span<const std::uint8_t> data, std::string_view format, int width,
                                           int height, int stride) {
  const Entry* entry = FindEntry(format);
  if (entry == nullptr)
    return core::NotFound("camera format '" + std::string(format) + "' is not one sltune can turn into luminance");
  const Layout layout = entry->layout;
  if (width <= 0 || height <= 0 || (IsBayer(layout) && (width < 2 || height < 2)))
    return core::InvalidArgument("raw frame: size " + std::to_string(width) + "x" + std::to_string(height) +
                                 " is empty");
  if (stride < 0 || static_cast<std::size_t>(stride) < RowBytes(layout, width))
    return core::InvalidArgument("raw frame: stride " + std::to_string(stride) + " is below the " +
                                 std::to_string(RowBytes(layout, width)) + " bytes a " + std::string(format) +
                                 " row of " + std::to_string(width) + " pixels needs");
  const std::size_t needed = static_cast<std::size_t>(stride) * static_cast<std::size_t>(height - 1) +
                             RowBytes(layout, width);
  if (data.size() < needed)
    return core::InvalidArgument("raw frame: " + std::to_string(data.size()) + " bytes; " + std::string(format) + " " +
                                 std::to_string(width) + "x" + std::to_string(height) + " with stride " +
                                 std::to_string(stride) + " needs " + std::to_string(needed));
  CameraImage image;
  const bool bayer = IsBayer(layout);
  image.width = bayer ? width / 2 : width;
  image.height = bayer ? height / 2 : height;
  image.bit_depth = entry->bits;
  image.pixels.resize(static_cast<std::size_t>(image.width) * image.height);
  const float levels = static_cast<float>((1u << entry->bits) - 1u);  // raw / (2^bits - 1), by division
  for (int y = 0; y < image.height; ++y) {
    float* out = image.pixels.data() + static_cast<std::size_t>(y) * image.width;
    if (bayer) {
      const std::uint8_t* row0 = data.data() + static_cast<std::size_t>(2 * y) * stride;
      const std::uint8_t* row1 = row0 + stride;
      for (int x = 0; x < image.width; ++x) {
        const unsigned sum = RawValue(row0, 2 * x, layout) + RawValue(row0, 2 * x + 1, layout) +
                             RawValue(row1, 2 * x, layout) + RawValue(row1, 2 * x + 1, layout);
        out[x] = static_cast<float>(sum) * 0.25f / levels;
      }
    } else {
      const std::uint8_t* row = data.data() + static_cast<std::size_t>(y) * stride;
      for (int x = 0; x < image.width; ++x) out[x] = static_cast<float>(RawValue(row, x, layout)) / levels;
    }
  }
  return image;
}

}  // namespace sltune::devices::hw
