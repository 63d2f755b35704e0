// V4L2 cameras (webcams, HDMI capture dongles) through OpenCV's VideoCapture
// with the V4L2 backend. The device node is checked before OpenCV sees it, so
// a missing camera is a clear error, not an OpenCV warning and a dead object.
#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <opencv2/videoio.hpp>

#include "sltune/core/format_number.h"

#include "opencv_frames.h"
#include "sltune/devices/hw/camera.h"

namespace sltune::devices::hw {

namespace {

namespace fs = std::filesystem;

std::string JoinOrNone(const std::vector<std::string>& items) {
  if (items.empty()) return "none";
  std::string out;
  for (const std::string& item : items) out += (out.empty() ? "" : ", ") + item;
  return out;
}

// Grey formats stream one channel (of 8 or 16 bits) that OpenCV hands over as
// is when its RGB conversion is off; everything else is converted to BGR.
bool IsGreyFourcc(const std::string& fourcc) {
  return fourcc == "GREY" || fourcc == "Y8  " || fourcc == "Y10 " || fourcc == "Y12 " || fourcc == "Y16 ";
}

class V4l2Camera final : public Camera {
 public:
  explicit V4l2Camera(std::string device) : device_(std::move(device)) {}

  std::string name() const override { return "v4l2:" + device_; }

  core::Status Configure(const CameraSettings& settings) override {
    try {
      if (!capture_.isOpened() && !capture_.open(device_, cv::CAP_V4L2))
        return core::FailedPrecondition("v4l2: cannot open '" + device_ +
                                        "' (busy, not a capture device, or no permission: is the user in group video?)");
      format_ = CameraFormat{};
      std::string fourcc = settings.pixel_format;
      if (!fourcc.empty()) {
        fourcc.resize(4, ' ');
        if (!capture_.set(cv::CAP_PROP_FOURCC, cv::VideoWriter::fourcc(fourcc[0], fourcc[1], fourcc[2], fourcc[3])))
          format_.notes.push_back("pixel format " + settings.pixel_format + ": refused by the driver");
      }
      if (settings.width > 0) capture_.set(cv::CAP_PROP_FRAME_WIDTH, settings.width);
      if (settings.height > 0) capture_.set(cv::CAP_PROP_FRAME_HEIGHT, settings.height);
      // V4L2's exposure menu: 1 = manual, 3 = aperture priority (OpenCV passes the value through).
      if (settings.exposure_us > 0) {
        if (!capture_.set(cv::CAP_PROP_AUTO_EXPOSURE, 1))
          format_.notes.push_back("auto exposure off: not supported by the driver");
        // exposure_time_absolute is in units of 100 us.
        if (!capture_.set(cv::CAP_PROP_EXPOSURE, std::max(1.0, settings.exposure_us / 100.0)))
          format_.notes.push_back("exposure: not supported by the driver");
      }
      if (settings.gain > 0 && !capture_.set(cv::CAP_PROP_GAIN, settings.gain))
        format_.notes.push_back("gain: not supported by the driver");
      capture_.set(cv::CAP_PROP_AUTO_WB, 0);  // best effort: a white balance loop changes intensities
      capture_.set(cv::CAP_PROP_BUFFERSIZE, 2);  // best effort: fewer queued frames, less latency
      const int code = static_cast<int>(capture_.get(cv::CAP_PROP_FOURCC));
      std::string actual(4, ' ');
      for (int i = 0; i < 4; ++i) actual[i] = static_cast<char>((code >> (8 * i)) & 0xff);
      grey_ = IsGreyFourcc(actual);
      capture_.set(cv::CAP_PROP_CONVERT_RGB, grey_ ? 0 : 1);
      format_.pixel_format = actual;
      format_.width = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_WIDTH));
      format_.height = static_cast<int>(capture_.get(cv::CAP_PROP_FRAME_HEIGHT));
      format_.bit_depth = actual == "Y10 " ? 10 : actual == "Y12 " ? 12 : actual == "Y16 " ? 16 : 8;
      if (!grey_) format_.notes.push_back("luminance from " + actual + " via BGR: gamma-encoded by the camera");
    } catch (const cv::Exception& e) {
      return core::Internal("v4l2: configuring '" + device_ + "': " + e.what());
    }
    return core::Status::Ok();
  }
  CameraFormat format() const override { return format_; }
  core::Status Start() override {
    if (!capture_.isOpened()) return core::FailedPrecondition("v4l2: '" + device_ + "' is not configured");
    return core::Status::Ok();  // VideoCapture streams from the first grab on
  }
  core::StatusOr<CameraFrame> Grab() override {
    cv::Mat mat;
    try {
      if (!capture_.read(mat) || mat.empty())
        return core::Internal("v4l2: '" + device_ + "' delivered no frame (unplugged or stalled?)");
    } catch (const cv::Exception& e) {
      return core::Internal("v4l2: grabbing from '" + device_ + "': " + e.what());
    }
    auto image = internal::ToLuminance(mat, format_.bit_depth == 8 ? 0 : format_.bit_depth, name());
    if (!image.ok()) return image.status();
    CameraFrame frame;
    frame.image = std::move(*image);
    frame.sequence = sequence_++;
    frame.timestamp_ns = static_cast<std::int64_t>(capture_.get(cv::CAP_PROP_POS_MSEC) * 1e6);
    return frame;
  }
  // exposure_time_absolute, in units of 100 us (V4L2_CID_EXPOSURE_ABSOLUTE):
  // its range from the driver (VIDIOC_QUERYCTRL on a second descriptor, which
  // V4L2 allows for controls), its value and setting through OpenCV's
  // CAP_PROP_EXPOSURE, which passes those units through.
  core::StatusOr<CameraControlRange> exposure_us() const override {
    const int fd = ::open(device_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) return core::FailedPrecondition("v4l2: cannot open '" + device_ + "' to read its exposure control");
    v4l2_queryctrl query{};
    query.id = V4L2_CID_EXPOSURE_ABSOLUTE;
    const bool found = ::ioctl(fd, VIDIOC_QUERYCTRL, &query) == 0 && !(query.flags & V4L2_CTRL_FLAG_DISABLED);
    v4l2_control control{};
    control.id = V4L2_CID_EXPOSURE_ABSOLUTE;
    const bool read = found && ::ioctl(fd, VIDIOC_G_CTRL, &control) == 0;
    ::close(fd);
    if (!found)
      return core::FailedPrecondition("v4l2: '" + device_ + "' has no exposure_time_absolute control");
    CameraControlRange range;
    range.min = 100.0 * query.minimum;
    range.max = 100.0 * query.maximum;
    range.value = 100.0 * (read ? control.value : query.default_value);
    return range;
  }
  core::Status SetExposureUs(double value_us) override {
    auto range = exposure_us();
    if (!range.ok()) return range.status();
    if (!(value_us >= range->min && value_us <= range->max))
      return core::InvalidArgument("v4l2: '" + device_ + "': exposure_us must be in [" +
                                   core::FormatNumber(range->min) + ", " + core::FormatNumber(range->max) +
                                   "] (exposure_time_absolute, 100 us units), got " + core::FormatNumber(value_us));
    try {
      if (!capture_.set(cv::CAP_PROP_AUTO_EXPOSURE, 1))  // 1 = manual in V4L2's exposure menu
        return core::FailedPrecondition("v4l2: '" + device_ + "' would not switch auto exposure off");
      if (!capture_.set(cv::CAP_PROP_EXPOSURE, std::round(value_us / 100.0)))
        return core::FailedPrecondition("v4l2: '" + device_ + "' refused exposure " + core::FormatNumber(value_us) + " us");
    } catch (const cv::Exception& e) {
      return core::Internal("v4l2: setting the exposure of '" + device_ + "': " + e.what());
    }
    return core::Status::Ok();
  }

  core::Status Stop() override {
    try {
      capture_.release();
    } catch (const cv::Exception& e) {
      return core::Internal("v4l2: closing '" + device_ + "': " + e.what());
    }
    return core::Status::Ok();
  }

 private:
  std::string device_;
  cv::VideoCapture capture_;
  CameraFormat format_;
  bool grey_ = false;
  std::uint64_t sequence_ = 0;
};

}  // namespace

std::vector<std::string> ListV4l2Devices() {
  std::vector<std::string> devices;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator("/dev", error)) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with("video")) devices.push_back(entry.path().string());
  }
  std::sort(devices.begin(), devices.end());
  return devices;
}

std::string NoV4l2CameraAt(const std::string& path) {
  return "v4l2: no camera at '" + path + "' (a V4L2 camera is a character device such as /dev/video0; found: " +
         JoinOrNone(ListV4l2Devices()) + ")";
}

core::StatusOr<std::unique_ptr<Camera>> OpenV4l2Camera(const std::string& device) {
  if (device.empty()) return core::InvalidArgument("v4l2: no device named (e.g. v4l2:/dev/video0)");
  std::string path = device;
  if (std::all_of(device.begin(), device.end(), [](unsigned char c) { return std::isdigit(c); }))
    path = "/dev/video" + device;
  std::error_code error;
  if (!fs::exists(path, error))
    return core::NotFound(NoV4l2CameraAt(path));
  return std::unique_ptr<Camera>(new V4l2Camera(path));
}

}  // namespace sltune::devices::hw
