// Raw camera buffers to luminance (the libcamera camera's conversions), with
// buffers packed here by hand: the part of a libcamera capture that can be
// tested without a camera.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "sltune/devices/hw/raw_formats.h"

namespace sltune::devices::hw {
namespace {

using core::StatusCode;

TEST(HwRawFormats, MonoEightAndSixteenBitContainersWithPadding) {
  // 3 x 2 pixels, stride 8 (padding bytes hold garbage that must be ignored).
  const std::vector<std::uint8_t> r8 = {0, 128, 255, 9, 9, 9, 9, 9, 1, 2, 3, 9, 9, 9, 9, 9};
  auto image = RawToLuminance(r8, "R8", 3, 2, 8);
  ASSERT_TRUE(image.ok()) << image.status().ToString();
  EXPECT_EQ(image->width, 3);
  EXPECT_EQ(image->bit_depth, 8);
  EXPECT_EQ(image->pixels, (std::vector<float>{0.0f, 128 / 255.0f, 1.0f, 1 / 255.0f, 2 / 255.0f, 3 / 255.0f}));

  // R10: 10-bit values in little-endian 16-bit words.
  const std::vector<std::uint8_t> r10 = {0xff, 0x03, 0x00, 0x02, 0x01, 0x00, 0xee, 0xee};
  auto ten = RawToLuminance(r10, "R10", 3, 1, 8);
  ASSERT_TRUE(ten.ok()) << ten.status().ToString();
  EXPECT_EQ(ten->bit_depth, 10);
  EXPECT_EQ(ten->pixels, (std::vector<float>{1.0f, 512 / 1023.0f, 1 / 1023.0f}));
}

TEST(HwRawFormats, Csi2PackedTenAndTwelveBits) {
  // R10_CSI2P: 4 pixels in 5 bytes; pixel i = high byte i << 2 | bits 2i..2i+1 of byte 4.
  const unsigned values[4] = {1023, 0, 513, 6};
  std::uint8_t low = 0;
  std::vector<std::uint8_t> packed;
  for (int i = 0; i < 4; ++i) {
    packed.push_back(static_cast<std::uint8_t>(values[i] >> 2));
    low |= static_cast<std::uint8_t>((values[i] & 3u) << (2 * i));
  }
  packed.push_back(low);
  auto image = RawToLuminance(packed, "R10_CSI2P", 4, 1, 5);
  ASSERT_TRUE(image.ok()) << image.status().ToString();
  for (int i = 0; i < 4; ++i) EXPECT_EQ(image->pixels[i], static_cast<float>(values[i]) / 1023.0f) << i;

  // SBGGR12_CSI2P: 2 pixels in 3 bytes; a 2 x 2 Bayer cell becomes one pixel (the mean).
  auto pack12 = [](unsigned a, unsigned b) {
    return std::vector<std::uint8_t>{static_cast<std::uint8_t>(a >> 4), static_cast<std::uint8_t>(b >> 4),
                                     static_cast<std::uint8_t>((a & 15u) | ((b & 15u) << 4))};
  };
  std::vector<std::uint8_t> bayer = pack12(4095, 1);
  const std::vector<std::uint8_t> row1 = pack12(100, 2000);
  bayer.insert(bayer.end(), row1.begin(), row1.end());
  auto binned = RawToLuminance(bayer, "SBGGR12_CSI2P", 2, 2, 3);
  ASSERT_TRUE(binned.ok()) << binned.status().ToString();
  EXPECT_EQ(binned->width, 1);
  EXPECT_EQ(binned->height, 1);
  EXPECT_EQ(binned->bit_depth, 12);
  EXPECT_EQ(binned->pixels[0], static_cast<float>(4095 + 1 + 100 + 2000) * 0.25f / 4095.0f);
}

// GenICam's packed formats: the pixels' bits back to back, least significant first.
TEST(HwRawFormats, GenicamPackedTenAndTwelveBits) {
  // Mono10p: 4 pixels in 5 bytes. Values 1, 1023, 512, 0 -> bits (LSB first)
  // 1000000000 1111111111 0000000001 0000000000 (bit 0 first), i.e. bytes 0x01 0xFC 0x0F 0x20 0x00.
  const std::vector<std::uint8_t> ten = {0x01, 0xFC, 0x0F, 0x20, 0x00, /*padding*/ 0xAA};
  auto image = RawToLuminance(ten, "Mono10p", 4, 1, 6);
  ASSERT_TRUE(image.ok()) << image.status().ToString();
  EXPECT_EQ(image->bit_depth, 10);
  EXPECT_EQ(image->pixels[0], 1 / 1023.0f);
  EXPECT_EQ(image->pixels[1], 1023 / 1023.0f);
  EXPECT_EQ(image->pixels[2], 512 / 1023.0f);
  EXPECT_EQ(image->pixels[3], 0 / 1023.0f);
  // Mono12p: 2 pixels in 3 bytes: 0xABC, 0x123 -> 0xBC, 0x3A, 0x12.
  const std::vector<std::uint8_t> twelve = {0xBC, 0x3A, 0x12, 0xFF, 0x0F, 0x00};
  auto packed = RawToLuminance(twelve, "Mono12p", 2, 2, 3);
  ASSERT_TRUE(packed.ok()) << packed.status().ToString();
  EXPECT_EQ(packed->pixels[0], 0xABC / 4095.0f);
  EXPECT_EQ(packed->pixels[1], 0x123 / 4095.0f);
  EXPECT_EQ(packed->pixels[2], 0xFFF / 4095.0f);
  EXPECT_EQ(packed->pixels[3], 0 / 4095.0f);
  // A row of 4 Mono10p pixels needs 5 bytes; Mono16 is 16 bits deep.
  EXPECT_EQ(RawToLuminance(ten, "Mono10p", 4, 1, 4).status().code(), StatusCode::kInvalidArgument);
  const std::vector<std::uint8_t> sixteen = {0xFF, 0xFF, 0x00, 0x80};
  auto deep = RawToLuminance(sixteen, "Mono16", 2, 1, 4);
  ASSERT_TRUE(deep.ok());
  EXPECT_EQ(deep->bit_depth, 16);
  EXPECT_EQ(deep->pixels[0], 1.0f);
  EXPECT_EQ(deep->pixels[1], 0x8000 / 65535.0f);
}

TEST(HwRawFormats, BayerSixteenBitContainersAreBinned) {
  // SRGGB10, 4 x 2: two cells.
  std::vector<std::uint8_t> data;
  const unsigned values[2][4] = {{10, 20, 30, 40}, {50, 60, 70, 1023}};
  for (const auto& row : values)
    for (unsigned v : row) {
      data.push_back(static_cast<std::uint8_t>(v & 0xff));
      data.push_back(static_cast<std::uint8_t>(v >> 8));
    }
  auto image = RawToLuminance(data, "SRGGB10", 4, 2, 8);
  ASSERT_TRUE(image.ok()) << image.status().ToString();
  ASSERT_EQ(image->pixels.size(), 2u);
  EXPECT_EQ(image->pixels[0], static_cast<float>(10 + 20 + 50 + 60) * 0.25f / 1023.0f);
  EXPECT_EQ(image->pixels[1], static_cast<float>(30 + 40 + 70 + 1023) * 0.25f / 1023.0f);
  auto info = FindRawFormat("SRGGB10");
  ASSERT_TRUE(info.ok());
  EXPECT_TRUE(info->bayer);
  EXPECT_TRUE(info->linear);
}

TEST(HwRawFormats, YuvAndRgbGiveTheirLuminance) {
  const std::vector<std::uint8_t> yuyv = {10, 128, 20, 129, 30, 128, 40, 129};
  auto y1 = RawToLuminance(yuyv, "YUYV", 4, 1, 8);
  ASSERT_TRUE(y1.ok());
  EXPECT_EQ(y1->pixels, (std::vector<float>{10 / 255.0f, 20 / 255.0f, 30 / 255.0f, 40 / 255.0f}));
  const std::vector<std::uint8_t> uyvy = {128, 10, 129, 20};
  auto y2 = RawToLuminance(uyvy, "UYVY", 2, 1, 4);
  ASSERT_TRUE(y2.ok());
  EXPECT_EQ(y2->pixels, (std::vector<float>{10 / 255.0f, 20 / 255.0f}));
  // NV12: the Y plane only (the chroma plane that follows is not read).
  const std::vector<std::uint8_t> nv12 = {1, 2, 3, 4};
  auto y3 = RawToLuminance(nv12, "NV12", 2, 2, 2);
  ASSERT_TRUE(y3.ok());
  EXPECT_EQ(y3->pixels[3], 4 / 255.0f);
  EXPECT_FALSE(FindRawFormat("NV12")->linear);
  // XRGB8888 in memory: B, G, R, X. RGBX8888: X, B, G, R.
  const std::vector<std::uint8_t> xrgb = {30, 60, 90, 255};
  EXPECT_EQ(RawToLuminance(xrgb, "XRGB8888", 1, 1, 4)->pixels[0], 60 / 255.0f);
  const std::vector<std::uint8_t> rgbx = {255, 30, 60, 90};
  EXPECT_EQ(RawToLuminance(rgbx, "RGBX8888", 1, 1, 4)->pixels[0], 60 / 255.0f);
}

TEST(HwRawFormats, PreferenceOrderAndErrors) {
  const std::vector<RawFormatInfo>& formats = RawFormats();
  ASSERT_FALSE(formats.empty());
  EXPECT_EQ(formats.front().name, "R12");  // mono raw first
  EXPECT_FALSE(formats.front().bayer);
  EXPECT_FALSE(formats.back().linear);     // RGB last

  EXPECT_EQ(FindRawFormat("MJPEG").status().code(), StatusCode::kNotFound);
  const std::vector<std::uint8_t> data(16, 0);
  auto unknown = RawToLuminance(data, "MJPEG", 2, 2, 2);
  EXPECT_EQ(unknown.status().code(), StatusCode::kNotFound);
  EXPECT_NE(unknown.status().message().find("MJPEG"), std::string::npos);
  auto narrow = RawToLuminance(data, "R10", 4, 2, 6);  // a row of 4 R10 pixels needs 8 bytes
  EXPECT_EQ(narrow.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(narrow.status().message().find("stride 6"), std::string::npos) << narrow.status().message();
  auto short_buffer = RawToLuminance(data, "R8", 4, 8, 4);
  EXPECT_EQ(short_buffer.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(short_buffer.status().message().find("needs 32"), std::string::npos) << short_buffer.status().message();
}

}  // namespace
}  // namespace sltune::devices::hw
