// The scan's byte encodings, read back: PLY (header and binary body parsed
// here), depth PNG (cv::imdecode), .npy (header and body), Open3D intrinsics
// (by Open3D itself when python3-open3d is installed), the preview PNG.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>

#include "sltune/scan/scan_outputs.h"
#include "synthetic_rig.h"

namespace sltune::scan {
namespace scan_outputs_test {

// A small map: a tilted plane's depths on part of a 40 x 30 image, NaN elsewhere.
DepthMap SmallMap() {
  DepthMap map;
  map.width = 40;
  map.height = 30;
  map.depth_m.assign(40 * 30, NAN);
  for (int y = 5; y < 25; ++y) {
    for (int x = 3; x < 37; ++x) {
      const float z = 0.8f + 0.004f * x + 0.0021f * y;
      map.depth_m[y * 40 + x] = z;
      map.points.emplace_back((x - 19.5f) / 600.0f * z, (y - 14.5f) / 600.0f * z, z);
      map.pixel_index.push_back(y * 40 + x);
    }
  }
  map.counts.points = static_cast<long long>(map.points.size());
  return map;
}

template <typename T>
T ReadLittleEndian(const std::string& bytes, std::size_t at) {
  T value;
  std::memcpy(&value, bytes.data() + at, sizeof(T));  // the test runs on little-endian hosts (x86-64, arm64)
  return value;
}

TEST(ScanOutputs, PlyParsesBack) {
  const DepthMap map = SmallMap();
  std::vector<float> intensity(40 * 30);
  for (std::size_t i = 0; i < intensity.size(); ++i) intensity[i] = static_cast<float>(i % 101) / 100.0f;
  intensity[map.pixel_index[0]] = NAN;
  intensity[map.pixel_index[1]] = 7.0f;
  const auto ply = EncodePly(map, intensity);
  ASSERT_TRUE(ply.ok()) << ply.status().ToString();
  const std::size_t end = ply->find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  std::istringstream header(ply->substr(0, end));
  std::vector<std::string> lines;
  for (std::string line; std::getline(header, line);) lines.push_back(line);
  const std::vector<std::string> expected = {"ply",
                                             "format binary_little_endian 1.0",
                                             "comment sltune scan: camera frame, metres",
                                             "element vertex " + std::to_string(map.points.size()),
                                             "property float x",
                                             "property float y",
                                             "property float z",
                                             "property uchar red",
                                             "property uchar green",
                                             "property uchar blue"};
  EXPECT_EQ(lines, expected);
  const std::size_t body = end + std::strlen("end_header\n");
  ASSERT_EQ(ply->size() - body, map.points.size() * 15);
  for (std::size_t i = 0; i < map.points.size(); ++i) {
    const std::size_t at = body + 15 * i;
    EXPECT_EQ(ReadLittleEndian<float>(*ply, at), map.points[i].x);
    EXPECT_EQ(ReadLittleEndian<float>(*ply, at + 4), map.points[i].y);
    EXPECT_EQ(ReadLittleEndian<float>(*ply, at + 8), map.points[i].z);
    const float grey = intensity[map.pixel_index[i]];
    const int expected_grey = i == 0 ? 0 : i == 1 ? 255 : static_cast<int>(std::lround(grey * 255.0f));
    for (int c = 0; c < 3; ++c) EXPECT_EQ(static_cast<unsigned char>((*ply)[at + 12 + c]), expected_grey) << i;
  }
  const auto white = EncodePly(map, {});
  ASSERT_TRUE(white.ok());
  EXPECT_EQ(static_cast<unsigned char>(white->back()), 255);
  EXPECT_EQ(EncodePly(map, std::vector<float>(5)).status().message(),
            "intensity must be empty or hold width x height = 1200 values, got 5");
}

TEST(ScanOutputs, PlyCarriesTheNormalsAfterThePoints) {
  const DepthMap map = SmallMap();
  std::vector<cv::Point3f> normals(map.points.size());
  for (std::size_t i = 0; i < normals.size(); ++i)
    normals[i] = {0.1f * static_cast<float>(i % 7), -0.5f, -static_cast<float>(i) / static_cast<float>(normals.size())};
  const auto ply = EncodePly(map, {}, normals);
  ASSERT_TRUE(ply.ok()) << ply.status().ToString();
  const std::size_t end = ply->find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  const std::string header = ply->substr(0, end);
  EXPECT_NE(header.find("property float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
                        "property uchar red\n"),
            std::string::npos)
      << header;
  const std::size_t body = end + std::strlen("end_header\n");
  ASSERT_EQ(ply->size() - body, map.points.size() * 27);
  for (std::size_t i = 0; i < map.points.size(); ++i) {
    const std::size_t at = body + 27 * i;
    EXPECT_EQ(ReadLittleEndian<float>(*ply, at + 8), map.points[i].z);
    EXPECT_EQ(ReadLittleEndian<float>(*ply, at + 12), normals[i].x);
    EXPECT_EQ(ReadLittleEndian<float>(*ply, at + 16), normals[i].y);
    EXPECT_EQ(ReadLittleEndian<float>(*ply, at + 20), normals[i].z);
    EXPECT_EQ(static_cast<unsigned char>((*ply)[at + 24]), 255);
  }
  EXPECT_EQ(EncodePly(map, {}, std::vector<cv::Point3f>(3)).status().message(),
            "normals must be empty or hold one per point = " + std::to_string(map.points.size()) + ", got 3");
}

TEST(ScanOutputs, DepthPngDecodesToRoundedMillimetres) {
  DepthMap map = SmallMap();
  map.depth_m[6 * 40 + 10] = 1.2344999f;  // rounds down
  map.depth_m[6 * 40 + 11] = 1.2345001f;  // rounds up
  map.depth_m[6 * 40 + 12] = 65.535f;     // the largest that fits
  const auto png = EncodeDepthPng(map);
  ASSERT_TRUE(png.ok()) << png.status().ToString();
  const cv::Mat decoded = cv::imdecode(std::vector<unsigned char>(png->begin(), png->end()), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(decoded.type(), CV_16UC1);
  ASSERT_EQ(decoded.size(), cv::Size(40, 30));
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 40; ++x) {
      const float z = map.depth_m[y * 40 + x];
      const int expected = std::isnan(z) ? 0 : static_cast<int>(std::lround(z * 1000.0));
      EXPECT_EQ(decoded.at<std::uint16_t>(y, x), expected) << x << ", " << y;
    }
  }
  EXPECT_EQ(decoded.at<std::uint16_t>(6, 10), 1234);
  EXPECT_EQ(decoded.at<std::uint16_t>(6, 11), 1235);
  EXPECT_EQ(decoded.at<std::uint16_t>(6, 12), 65535);
  // Beyond 65.535 m (and below 0.5 mm) is refused with the count.
  map.depth_m[7 * 40 + 10] = 70.0f;
  map.depth_m[7 * 40 + 11] = 65.5356f;
  map.depth_m[7 * 40 + 12] = 0.0004f;
  const auto refused = EncodeDepthPng(map);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), core::StatusCode::kOutOfRange);
  EXPECT_EQ(refused.status().message(),
            "2 depths beyond 65.535 m and 1 below 0.5 mm do not fit a 16-bit millimetre PNG (0 = no value); lower "
            "TriangulationOptions::max_depth_m or use the .npy");
}

TEST(ScanOutputs, NpyHeaderAndBody) {
  const DepthMap map = SmallMap();
  const auto npy = EncodeDepthNpy(map);
  ASSERT_TRUE(npy.ok());
  ASSERT_GT(npy->size(), 10u);
  EXPECT_EQ(npy->substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const std::uint16_t header_length = ReadLittleEndian<std::uint16_t>(*npy, 8);
  EXPECT_EQ((10 + header_length) % 64, 0);
  const std::string header = npy->substr(10, header_length);
  EXPECT_EQ(header.substr(0, header.find('}') + 1), "{'descr': '<f4', 'fortran_order': False, 'shape': (30, 40), }");
  EXPECT_EQ(header.back(), '\n');
  ASSERT_EQ(npy->size(), 10u + header_length + 40 * 30 * 4);
  for (std::size_t i = 0; i < map.depth_m.size(); ++i) {
    const float z = ReadLittleEndian<float>(*npy, 10 + header_length + 4 * i);
    if (std::isnan(map.depth_m[i])) {
      EXPECT_TRUE(std::isnan(z));
    } else {
      EXPECT_EQ(z, map.depth_m[i]);
    }
  }
}

// A python3 that has open3d (Debian's python3-open3d is in /usr/bin/python3;
// a pyenv python3 on PATH may not have it), or "".
std::string PythonWithOpen3d() {
  for (const char* python : {"/usr/bin/python3", "python3"}) {
    const std::string command = std::string(python) + " -c 'import open3d' >/dev/null 2>&1";
    if (std::system(command.c_str()) == 0) return python;
  }
  return "";
}

TEST(ScanOutputs, Open3dIntrinsicsLayout) {
  Calibration calibration = testing::VirtualRigCalibration();
  calibration.camera.matrix = cv::Matx33d(600.25, 0, 319.75, 0, 601.5, 239.125, 0, 0, 1);
  const std::string ours = EncodeOpen3dIntrinsics(calibration);
  const nlohmann::json j = nlohmann::json::parse(ours);
  EXPECT_EQ(j["width"], 640);
  EXPECT_EQ(j["height"], 480);
  const std::vector<double> column_major = {600.25, 0, 0, 0, 601.5, 0, 319.75, 239.125, 1};
  EXPECT_EQ(j["intrinsic_matrix"].get<std::vector<double>>(), column_major);

  const std::string python = PythonWithOpen3d();
  if (python.empty()) GTEST_SKIP() << "python3-open3d is not installed: Open3D's own reading of the file is not checked";
  const std::string dir = ::testing::TempDir();
  const std::string ours_path = dir + "/sltune_scan_intrinsics.json", theirs_path = dir + "/sltune_scan_o3d.json",
                    read_path = dir + "/sltune_scan_o3d_read.txt";
  std::ofstream(ours_path) << ours;
  // Open3D reads ours (prints width, height, fx, fy, cx, cy) and writes its own from the same numbers.
  const std::string script =
      "import open3d as o3d\n"
      "i = o3d.io.read_pinhole_camera_intrinsic('" + ours_path + "')\n"
      "open('" + read_path + "', 'w').write(' '.join(repr(float(v)) for v in [i.width, i.height, *i.get_focal_length(), "
      "*i.get_principal_point()]))\n"
      "o3d.io.write_pinhole_camera_intrinsic('" + theirs_path + "', "
      "o3d.camera.PinholeCameraIntrinsic(640, 480, 600.25, 601.5, 319.75, 239.125))\n";
  const std::string script_path = dir + "/sltune_scan_o3d.py";
  std::ofstream(script_path) << script;
  ASSERT_EQ(std::system((python + " " + script_path + " >/dev/null 2>&1").c_str()), 0) << script;
  std::ifstream read(read_path);
  std::vector<double> values;
  for (double v; read >> v;) values.push_back(v);
  EXPECT_EQ(values, (std::vector<double>{640, 480, 600.25, 601.5, 319.75, 239.125}));
  std::ifstream theirs_file(theirs_path);
  const nlohmann::json theirs = nlohmann::json::parse(theirs_file);
  EXPECT_EQ(theirs["intrinsic_matrix"].get<std::vector<double>>(), column_major);
  EXPECT_EQ(theirs["width"], 640);
  EXPECT_EQ(theirs["height"], 480);
}

TEST(ScanOutputs, PreviewIsAPngOfTheRequestedSizeWithTheCloudInIt) {
  const DepthMap map = SmallMap();
  const auto png = RenderCloudPreview(map, {320, 240});
  ASSERT_TRUE(png.ok()) << png.status().ToString();
  const cv::Mat image = cv::imdecode(std::vector<unsigned char>(png->begin(), png->end()), cv::IMREAD_COLOR);
  ASSERT_EQ(image.size(), cv::Size(320, 240));
  // The points cover a good part of the frame: count pixels that are not
  // background and not the (grey) label text.
  int coloured = 0;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
      coloured += std::max({std::abs(p[0] - p[1]), std::abs(p[1] - p[2]), std::abs(p[0] - p[2])}) > 40;
    }
  EXPECT_GT(coloured, 320 * 240 / 10);
  EXPECT_EQ(RenderCloudPreview(map, {8, 240}).status().message(), "preview width must be in [16, 8192], got 8");
}

// The labels and the colour bar have their own space: the band above the
// cloud holds no point, and the bar runs from red (near, top) to blue (far).
TEST(ScanOutputs, PreviewKeepsItsLabelsAndColourBarClearOfThePoints) {
  const DepthMap map = SmallMap();
  const auto png = RenderCloudPreview(map, {480, 360});
  ASSERT_TRUE(png.ok()) << png.status().ToString();
  const cv::Mat image = cv::imdecode(std::vector<unsigned char>(png->begin(), png->end()), cv::IMREAD_COLOR);
  ASSERT_EQ(image.size(), cv::Size(480, 360));
  const auto saturated = [](const cv::Vec3b& p) {
    return std::max({std::abs(p[0] - p[1]), std::abs(p[1] - p[2]), std::abs(p[0] - p[2])}) > 40;
  };
  int in_band = 0, in_cloud = 0;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < 480 - 92; ++x) (y < 44 ? in_band : in_cloud) += saturated(image.at<cv::Vec3b>(y, x));
  EXPECT_EQ(in_band, 0);
  EXPECT_GT(in_cloud, 480 * 360 / 10);
  // The bar's middle column (x = 480 - 92 + 10 + 7), just inside its frame.
  const cv::Vec3b top = image.at<cv::Vec3b>(44 + 16 + 2, 480 - 92 + 17);
  const cv::Vec3b bottom = image.at<cv::Vec3b>(360 - 16 - 3, 480 - 92 + 17);
  EXPECT_GT(top[2], top[0]) << "near end is red (BGR)";
  EXPECT_GT(bottom[0], bottom[2]) << "far end is blue";
  // A thumbnail has no room for them: all of it is cloud, labels over it.
  const auto small = RenderCloudPreview(map, {160, 120});
  ASSERT_TRUE(small.ok());
  EXPECT_EQ(cv::imdecode(std::vector<unsigned char>(small->begin(), small->end()), cv::IMREAD_COLOR).size(),
            cv::Size(160, 120));
}

TEST(ScanOutputs, EmptyMapsEncode) {
  DepthMap map;
  map.width = 64;
  map.height = 48;
  map.depth_m.assign(64 * 48, NAN);
  const auto ply = EncodePly(map, {});
  ASSERT_TRUE(ply.ok());
  EXPECT_NE(ply->find("element vertex 0\n"), std::string::npos);
  EXPECT_EQ(ply->substr(ply->size() - 11), "end_header\n");
  const auto png = EncodeDepthPng(map);
  ASSERT_TRUE(png.ok());
  const cv::Mat decoded = cv::imdecode(std::vector<unsigned char>(png->begin(), png->end()), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(cv::countNonZero(decoded), 0);
  EXPECT_TRUE(EncodeDepthNpy(map).ok());
  const auto preview = RenderCloudPreview(map);
  ASSERT_TRUE(preview.ok());
  EXPECT_EQ(cv::imdecode(std::vector<unsigned char>(preview->begin(), preview->end()), cv::IMREAD_COLOR).size(),
            cv::Size(640, 480));
}

TEST(ScanOutputs, InconsistentMapsAreRefused) {
  DepthMap map = SmallMap();
  map.pixel_index.back() = 40 * 30;
  EXPECT_EQ(EncodePly(map, {}).status().message(), "depth map: pixel_index[679] must be in [0, 1199], got 1200");
  map = SmallMap();
  map.points.pop_back();
  EXPECT_EQ(EncodeDepthNpy(map).status().message(),
            "depth map: points (679) and pixel_index (680) must have the same length");
  map = SmallMap();
  map.depth_m.pop_back();
  EXPECT_EQ(EncodeDepthPng(map).status().message(), "depth map: depth_m must hold width x height = 1200 values, got 1199");
  map = DepthMap{};
  EXPECT_EQ(RenderCloudPreview(map).status().message(), "depth map width must be in [16, 16384], got 0");
}

}  // namespace scan_outputs_test
}  // namespace sltune::scan
