#include "sltune/client/formats.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "sltune/client/exit_codes.h"
#include "sltune/core/json_input.h"
#include "sltune/core/projector_level.h"
#include "sltune/report/files.h"

namespace sltune::client {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the .npy and frame writers assume a little-endian host");

// A file that was read but holds the wrong thing is an invalid argument; a
// file that cannot be read or written is a local I/O error.
[[noreturn]] void FormatError(const std::string& message) {
  throw CommandError(ExitCode::kInvalid, message);
}

// The image in `bytes`, which must be a PNG file (else FormatError naming
// `source`); empty when OpenCV cannot decode it. PNG only: cv::imdecode would
// hand any other format to its codec (JPEG 2000, TIFF, ...), decoders far more
// exposed than libpng's (fuzzing found OpenJPEG failing on a truncated stream).
cv::Mat DecodePngFile(const std::string& bytes, const std::string& source) {
  static constexpr char kSignature[] = "\x89PNG\r\n\x1a\n";
  if (bytes.compare(0, 8, kSignature, 8) != 0)
    FormatError(source + ": not a PNG file (no PNG signature)");
  try {
    return cv::imdecode(std::vector<unsigned char>(bytes.begin(), bytes.end()),
                        cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {  // e.g. an assertion on a malformed file
    return cv::Mat();
  }
}

[[noreturn]] void IoError(const std::string& message) {
  throw CommandError(ExitCode::kLocalIo, message);
}

std::size_t ElementCount(const std::vector<std::size_t>& shape) {
  std::size_t count = 1;
  for (std::size_t dim : shape) count *= dim;
  return count;
}

// The double whose shortest text is the float's shortest text, so that
// nlohmann writes "0.1" and not "0.10000000149011612".
double AsShortDouble(float value) { return std::strtod(FloatText(value).c_str(), nullptr); }

std::uint16_t ToUnit16(float value) {
  const float clamped = std::clamp(value, 0.0f, 1.0f);
  return static_cast<std::uint16_t>(std::lround(clamped * 65535.0f));
}

}  // namespace

std::string ReadFile(const std::filesystem::path& path) {
  core::StatusOr<std::string> text = report::ReadTextFile(path);
  if (!text.ok()) IoError(text.status().message());
  return std::move(*text);
}

nlohmann::json ParseJsonText(const std::string& text, const std::string& source) {
  auto parsed = core::ParseJsonInputFrom(text, source);
  if (!parsed.ok()) FormatError(parsed.status().message());
  return std::move(*parsed);
}

void WriteFile(const std::filesystem::path& path, const std::string& bytes) {
  if (const core::Status written = report::WriteTextFile(path, bytes); !written.ok())
    IoError(written.message());
}

std::string FloatText(float value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

// ---- JSON --------------------------------------------------------------------------

std::string PatternsToJson(const v1::PatternSet& patterns) {
  const int k = patterns.num_patterns(), n = patterns.num_columns();
  // Written by hand so that each pattern is one line: the file stays readable
  // (K lines of numbers) instead of K * N lines.
  std::string out = "{\n";
  out += "  \"format\": \"sltune-patterns\",\n";
  out += "  \"version\": 1,\n";
  out += "  \"num_patterns\": " + std::to_string(k) + ",\n";
  out += "  \"num_columns\": " + std::to_string(n) + ",\n";
  out += "  \"session_id\": " + nlohmann::json(patterns.session_id()).dump() + ",\n";
  out += "  \"iteration\": " + std::to_string(patterns.iteration()) + ",\n";
  out += "  \"checkpoint_id\": " + nlohmann::json(patterns.checkpoint_id()).dump() + ",\n";
  out += "  \"rig\": " + nlohmann::json(patterns.rig()).dump() + ",\n";
  out += "  \"decoder\": " + nlohmann::json(patterns.decoder()).dump() + ",\n";
  out += "  \"patterns\": [\n";
  for (int p = 0; p < k; ++p) {
    out += "    [";
    for (int c = 0; c < n; ++c) {
      if (c) out += ", ";
      out += nlohmann::json(AsShortDouble(patterns.values(p * n + c))).dump();
    }
    out += p + 1 < k ? "],\n" : "]\n";
  }
  out += "  ]\n}\n";
  return out;
}

v1::PatternSet PatternsFromJson(const std::string& text, const std::string& source) {
  const nlohmann::json doc = ParseJsonText(text, source);
  auto fail = [&](const std::string& field, const std::string& why) -> void {
    FormatError(source + ": " + field + ": " + why);
  };
  if (!doc.is_object()) fail("(top level)", "must be an object");
  if (doc.contains("format") && doc["format"] != "sltune-patterns")
    fail("format", "must be \"sltune-patterns\"");
  if (doc.contains("version") && doc["version"] != 1)
    fail("version", "must be 1 (the only version)");
  if (!doc.contains("patterns") || !doc["patterns"].is_array() || doc["patterns"].empty())
    fail("patterns", "required: an array of K arrays of N numbers");
  const nlohmann::json& rows = doc["patterns"];
  const std::size_t k = rows.size();
  if (!rows[0].is_array() || rows[0].empty())
    fail("patterns[0]", "must be a non-empty array of numbers");
  const std::size_t n = rows[0].size();
  auto check_count = [&](const char* field, std::size_t actual) {
    if (!doc.contains(field)) return;
    if (!doc[field].is_number_integer() ||
        doc[field].get<std::int64_t>() != static_cast<std::int64_t>(actual))
      fail(field, "is " + doc[field].dump() + " but patterns has " + std::to_string(actual));
  };
  check_count("num_patterns", k);
  check_count("num_columns", n);

  v1::PatternSet patterns;
  patterns.set_num_patterns(static_cast<int>(k));
  patterns.set_num_columns(static_cast<int>(n));
  patterns.mutable_values()->Reserve(static_cast<int>(k * n));
  for (std::size_t p = 0; p < k; ++p) {
    const std::string row_name = "patterns[" + std::to_string(p) + "]";
    if (!rows[p].is_array() || rows[p].size() != n)
      fail(row_name,
           "must be an array of " + std::to_string(n) + " numbers (the length of patterns[0])");
    for (std::size_t c = 0; c < n; ++c) {
      const nlohmann::json& value = rows[p][c];
      const std::string name = row_name + "[" + std::to_string(c) + "]";
      if (!value.is_number()) fail(name, "must be a number");
      const double v = value.get<double>();
      if (!(v >= 0.0 && v <= 1.0)) fail(name, "is " + value.dump() + ", outside [0, 1]");
      patterns.add_values(static_cast<float>(v));
    }
  }
  auto text_field = [&](const char* field) -> std::string {
    if (!doc.contains(field)) return "";
    if (!doc[field].is_string()) fail(field, "must be a string");
    return doc[field].get<std::string>();
  };
  patterns.set_session_id(text_field("session_id"));
  patterns.set_checkpoint_id(text_field("checkpoint_id"));
  patterns.set_rig(text_field("rig"));
  patterns.set_decoder(text_field("decoder"));
  if (doc.contains("iteration")) {
    if (!doc["iteration"].is_number_integer()) fail("iteration", "must be an integer");
    patterns.set_iteration(doc["iteration"].get<int>());
  }
  return patterns;
}

// ---- CSV ---------------------------------------------------------------------------

std::string PatternsToCsv(const v1::PatternSet& patterns) {
  const int k = patterns.num_patterns(), n = patterns.num_columns();
  std::string out = "column";
  for (int p = 0; p < k; ++p) {
    out += ",pattern_";
    out += std::to_string(p);
  }
  out += "\n";
  for (int c = 0; c < n; ++c) {
    out += std::to_string(c);
    for (int p = 0; p < k; ++p) {
      out += ',';
      out += FloatText(patterns.values(p * n + c));
    }
    out += "\n";
  }
  return out;
}

v1::PatternSet PatternsFromCsv(const std::string& text) {
  std::istringstream in(text);
  std::string line;
  if (!std::getline(in, line) || line.rfind("column", 0) != 0)
    FormatError("csv: the first line must be the header");
  const int k = static_cast<int>(std::count(line.begin(), line.end(), ','));
  if (k < 1) FormatError("csv: the header names no pattern (expected column,pattern_0,...)");
  std::vector<std::vector<float>> columns;
  int line_number = 1;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty()) continue;
    const std::string where = "csv: line " + std::to_string(line_number);
    std::vector<float> row;
    std::istringstream fields(line);
    std::string field;
    std::getline(fields, field, ',');  // the column index
    while (std::getline(fields, field, ',')) {
      // Whole-field parses: "0.5x" or "" is refused, not read as 0.5 or 0.
      float value = 0;
      const auto [end, error] = std::from_chars(field.data(), field.data() + field.size(), value);
      if (error != std::errc() || end != field.data() + field.size() ||
          !(value >= 0.0f && value <= 1.0f))
        FormatError(where + ", value " + std::to_string(row.size() + 1) +
                    ": expected a number in [0, 1]");
      row.push_back(value);
    }
    if (static_cast<int>(row.size()) != k)
      FormatError(where + " has " + std::to_string(row.size()) + " values, expected " +
                  std::to_string(k));
    columns.push_back(std::move(row));
  }
  if (columns.empty()) FormatError("csv: no column rows after the header");
  v1::PatternSet patterns;
  const int n = static_cast<int>(columns.size());
  patterns.set_num_patterns(k);
  patterns.set_num_columns(n);
  for (int p = 0; p < k; ++p)
    for (int c = 0; c < n; ++c)
      patterns.add_values(columns[static_cast<std::size_t>(c)][static_cast<std::size_t>(p)]);
  return patterns;
}

// ---- PNG bands -----------------------------------------------------------------------

Image16 PatternsToBands(const v1::PatternSet& patterns, int band_height) {
  const int k = patterns.num_patterns(), n = patterns.num_columns();
  Image16 image;
  image.width = n;
  image.height = k * band_height;
  image.pixels.resize(static_cast<std::size_t>(image.width) *
                      static_cast<std::size_t>(image.height));
  for (int p = 0; p < k; ++p)
    for (int y = p * band_height; y < (p + 1) * band_height; ++y)
      for (int c = 0; c < n; ++c)
        image.pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(n) +
                     static_cast<std::size_t>(c)] = ToUnit16(patterns.values(p * n + c));
  return image;
}

v1::PatternSet PatternsFromBands(const Image16& image, int num_patterns) {
  if (num_patterns < 1 || image.height % num_patterns != 0)
    FormatError("png: expected an image of K equal bands");
  const int band_height = image.height / num_patterns;
  v1::PatternSet patterns;
  patterns.set_num_patterns(num_patterns);
  patterns.set_num_columns(image.width);
  for (int p = 0; p < num_patterns; ++p)
    for (int c = 0; c < image.width; ++c)
      patterns.add_values(static_cast<float>(image.at(c, p * band_height)) / 65535.0f);
  return patterns;
}

std::string EncodePng(const Image16& image) {
  const cv::Mat view(image.height, image.width, CV_16UC1,
                     const_cast<std::uint16_t*>(image.pixels.data()));
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", view, bytes)) FormatError("png: OpenCV could not encode the image");
  return std::string(bytes.begin(), bytes.end());
}

std::string EncodePng8(int width, int height, const std::vector<std::uint8_t>& pixels) {
  const cv::Mat view(height, width, CV_8UC1, const_cast<std::uint8_t*>(pixels.data()));
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", view, bytes)) FormatError("png: OpenCV could not encode the image");
  return std::string(bytes.begin(), bytes.end());
}

Image16 DecodePng16(const std::string& bytes) {
  const cv::Mat decoded = DecodePngFile(bytes, "png");
  if (decoded.empty() || decoded.type() != CV_16UC1) FormatError("png: not a 16-bit grey image");
  Image16 image;
  image.width = decoded.cols;
  image.height = decoded.rows;
  image.pixels.resize(static_cast<std::size_t>(image.width) *
                      static_cast<std::size_t>(image.height));
  for (int y = 0; y < image.height; ++y)
    std::memcpy(
        image.pixels.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width),
        decoded.ptr<std::uint16_t>(y),
        static_cast<std::size_t>(image.width) * sizeof(std::uint16_t));
  return image;
}

v1::Frame FrameFromImage(const std::string& bytes, const std::string& source, int bit_depth) {
  cv::Mat image = DecodePngFile(bytes, source);
  if (image.empty())
    throw CommandError(ExitCode::kInvalid, source + ": not an image OpenCV can read");
  if (image.channels() == 3) cv::cvtColor(image, image, cv::COLOR_BGR2GRAY);
  if (image.channels() == 4) cv::cvtColor(image, image, cv::COLOR_BGRA2GRAY);
  if (image.channels() != 1 || (image.depth() != CV_8U && image.depth() != CV_16U))
    throw CommandError(ExitCode::kInvalid,
                       source + ": only 8-bit and 16-bit grey images are decoded");
  v1::Frame frame;
  frame.set_width(image.cols);
  frame.set_height(image.rows);
  if (image.depth() == CV_8U) {
    frame.set_format(v1::PIXEL_FORMAT_GRAY8);
    frame.set_bit_depth(8);
  } else {
    frame.set_format(v1::PIXEL_FORMAT_GRAY16_LE);
    frame.set_bit_depth(bit_depth > 0 ? bit_depth : 16);
  }
  const std::size_t row_bytes = static_cast<std::size_t>(image.cols) * image.elemSize();
  std::string data(row_bytes * static_cast<std::size_t>(image.rows), '\0');
  for (int y = 0; y < image.rows; ++y)
    std::memcpy(data.data() + y * row_bytes, image.ptr(y), row_bytes);
  frame.set_data(std::move(data));
  return frame;
}

std::string PatternsToPng(const v1::PatternSet& patterns, int band_height) {
  return EncodePng(PatternsToBands(patterns, band_height));
}

std::string PatternFramePng(const v1::PatternSet& patterns, int k, int rows) {
  const int n = patterns.num_columns();
  std::vector<std::uint8_t> row(static_cast<std::size_t>(n));
  for (int c = 0; c < n; ++c)
    row[static_cast<std::size_t>(c)] = static_cast<std::uint8_t>(core::ProjectorLevel(patterns.values(k * n + c), 8));
  std::vector<std::uint8_t> pixels;
  pixels.reserve(static_cast<std::size_t>(n) * static_cast<std::size_t>(rows));
  for (int y = 0; y < rows; ++y) pixels.insert(pixels.end(), row.begin(), row.end());
  return EncodePng8(n, rows, pixels);
}

std::string PatternFrameName(int k) {
  char name[32];
  std::snprintf(name, sizeof name, "pattern_%02d.png", k);
  return name;
}

std::string PatternFramesManifest(const v1::PatternSet& patterns, int rows) {
  nlohmann::json files = nlohmann::json::array();
  for (int k = 0; k < patterns.num_patterns(); ++k) files.push_back(PatternFrameName(k));
  const nlohmann::json manifest = {{"format", "sltune-pattern-frames"}, {"version", 1},
                                   {"num_patterns", patterns.num_patterns()}, {"width", patterns.num_columns()},
                                   {"height", rows}, {"bits", 8}, {"iteration", patterns.iteration()},
                                   {"files", files}};
  return manifest.dump(2) + "\n";
}

// ---- NPY -----------------------------------------------------------------------------

std::string NpyHeader(const std::vector<std::size_t>& shape, const std::string& descr) {
  std::string shape_text = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i) shape_text += ", ";
    shape_text += std::to_string(shape[i]);
  }
  if (shape.size() == 1) shape_text += ",";  // a Python 1-tuple
  shape_text += ")";
  std::string dict =
      "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shape_text + ", }";
  // Magic (6) + version (2) + HEADER_LEN (2) + dict + padding + '\n' is a
  // multiple of 64, as NumPy writes it, so that the data is aligned.
  constexpr std::size_t kPreamble = 10, kAlign = 64;
  const std::size_t unpadded = kPreamble + dict.size() + 1;
  dict.append((kAlign - unpadded % kAlign) % kAlign, ' ');
  dict += '\n';
  const std::size_t header_len = dict.size();
  std::string out("\x93NUMPY\x01\x00", 8);
  out += static_cast<char>(header_len & 0xff);
  out += static_cast<char>((header_len >> 8) & 0xff);
  return out + dict;
}

std::string EncodeNpyFloat32(const std::vector<float>& values,
                             const std::vector<std::size_t>& shape) {
  if (ElementCount(shape) != values.size())
    FormatError("npy: the shape does not match the number of values");
  std::string out = NpyHeader(shape, "<f4");
  const std::size_t offset = out.size();
  out.resize(offset + values.size() * sizeof(float));
  std::memcpy(out.data() + offset, values.data(), values.size() * sizeof(float));
  return out;
}

NpyFloat32 DecodeNpyFloat32(const std::string& bytes) {
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0)
    FormatError("npy: no \\x93NUMPY magic");
  const auto major = static_cast<unsigned char>(bytes[6]);
  std::size_t header_len = 0, preamble = 0;
  if (major == 1) {
    header_len = static_cast<unsigned char>(bytes[8]) |
                 (static_cast<std::size_t>(static_cast<unsigned char>(bytes[9])) << 8);
    preamble = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) FormatError("npy: truncated header");
    for (int i = 0; i < 4; ++i)
      header_len |= static_cast<std::size_t>(
                        static_cast<unsigned char>(bytes[8 + static_cast<std::size_t>(i)]))
                    << (8 * i);
    preamble = 12;
  } else {
    FormatError("npy: unsupported format version " + std::to_string(major));
  }
  if (bytes.size() < preamble + header_len) FormatError("npy: truncated header");
  const std::string dict = bytes.substr(preamble, header_len);
  if (dict.find("'descr': '<f4'") == std::string::npos)
    FormatError("npy: only little-endian float32 ('<f4') is read");
  if (dict.find("'fortran_order': False") == std::string::npos)
    FormatError("npy: only C order is read");
  const std::size_t open = dict.find("'shape': (");
  const std::size_t close = dict.find(')', open);
  if (open == std::string::npos || close == std::string::npos)
    FormatError("npy: no shape in the header");
  NpyFloat32 array;
  std::istringstream dims(dict.substr(open + 10, close - open - 10));
  std::string dim;
  const std::size_t data_bytes = bytes.size() - preamble - header_len;
  std::size_t count = 1;
  while (std::getline(dims, dim, ',')) {
    const auto first = dim.find_first_not_of(' ');
    if (first == std::string::npos) continue;
    const auto last = dim.find_last_not_of(' ');
    std::size_t size = 0;
    const char* begin = dim.data() + first;
    const char* end = dim.data() + last + 1;
    const auto [stop, error] = std::from_chars(begin, end, size);
    if (error != std::errc() || stop != end) FormatError("npy: the shape must list whole numbers");
    // Bounded by the data actually there, so that the product cannot wrap.
    if (size != 0 && count > data_bytes / sizeof(float) / size)
      FormatError("npy: the data size does not match the shape");
    count *= size;
    array.shape.push_back(size);
  }
  if (data_bytes != count * sizeof(float))
    FormatError("npy: the data size does not match the shape");
  array.values.resize(count);
  std::memcpy(array.values.data(), bytes.data() + preamble + header_len, count * sizeof(float));
  return array;
}

std::string PatternsToNpy(const v1::PatternSet& patterns) {
  const std::vector<float> values(patterns.values().begin(), patterns.values().end());
  return EncodeNpyFloat32(values, {static_cast<std::size_t>(patterns.num_patterns()),
                                   static_cast<std::size_t>(patterns.num_columns())});
}

// ---- maps ------------------------------------------------------------------------------

Image16 ColumnMapToImage16(const std::vector<std::int32_t>& columns, int width, int height) {
  Image16 image;
  image.width = width;
  image.height = height;
  image.pixels.assign(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0);
  for (std::size_t i = 0; i < image.pixels.size() && i < columns.size(); ++i)
    if (columns[i] >= 0)
      image.pixels[i] = static_cast<std::uint16_t>(std::min<std::int32_t>(columns[i] + 1, 65535));
  return image;
}

}  // namespace sltune::client
