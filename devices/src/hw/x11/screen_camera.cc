// Reading the X screen back (XGetImage on the root window: what the server
// scans out, the projector window included, with no window manager or
// compositor in between under Xvfb).
#include "sltune/devices/hw/screen_camera.h"


#include <chrono>
#include <deque>

#include "x11_display.h"

namespace sltune::devices::hw {

namespace {

using internal::ChannelField;
using internal::X11Display;

core::StatusOr<ScreenPixels> ReadScreen(X11Display& display, const ScreenRect& requested) {
  Display* d = display.get();
  const int screen = DefaultScreen(d);
  const int screen_width = DisplayWidth(d, screen), screen_height = DisplayHeight(d, screen);
  ScreenRect rect = requested;
  if (rect.width == 0) rect = ScreenRect{0, 0, screen_width, screen_height};
  if (rect.width <= 0 || rect.height <= 0 || rect.x < 0 || rect.y < 0 || rect.x + rect.width > screen_width ||
      rect.y + rect.height > screen_height)
    return core::InvalidArgument("screen grab: " + rect.ToString() + " is not inside X display '" + display.name() +
                                 "' (" + std::to_string(screen_width) + "x" + std::to_string(screen_height) + ")");
  XImage* image = XGetImage(d, RootWindow(d, screen), rect.x, rect.y, static_cast<unsigned>(rect.width),
                            static_cast<unsigned>(rect.height), AllPlanes, ZPixmap);
  if (image == nullptr) {
    SLTUNE_RETURN_IF_ERROR(display.Sync("screen grab"));
    return core::Internal("screen grab: XGetImage of " + rect.ToString() + " failed");
  }
  const Visual* visual = DefaultVisual(d, screen);
  const ChannelField red = ChannelField::FromMask(visual->red_mask);
  const ChannelField green = ChannelField::FromMask(visual->green_mask);
  const ChannelField blue = ChannelField::FromMask(visual->blue_mask);
  ScreenPixels pixels;
  pixels.width = rect.width;
  pixels.height = rect.height;
  pixels.bits_per_channel = green.bits;
  const std::size_t count = static_cast<std::size_t>(rect.width) * rect.height;
  pixels.red.resize(count);
  pixels.green.resize(count);
  pixels.blue.resize(count);
  const bool native = internal::IsNative32(*image);
  for (int y = 0; y < rect.height; ++y) {
    const auto* row = reinterpret_cast<const std::uint32_t*>(image->data + static_cast<std::ptrdiff_t>(y) *
                                                                                 image->bytes_per_line);
    for (int x = 0; x < rect.width; ++x) {
      const unsigned long pixel = native ? row[x] : XGetPixel(image, x, y);
      const std::size_t i = static_cast<std::size_t>(y) * rect.width + x;
      pixels.red[i] = static_cast<std::uint16_t>(red.Unpack(pixel));
      pixels.green[i] = static_cast<std::uint16_t>(green.Unpack(pixel));
      pixels.blue[i] = static_cast<std::uint16_t>(blue.Unpack(pixel));
    }
  }
  XDestroyImage(image);
  return pixels;
}

CameraImage Luminance(const ScreenPixels& pixels) {
  CameraImage image;
  image.width = pixels.width;
  image.height = pixels.height;
  image.bit_depth = pixels.bits_per_channel;
  const float levels = static_cast<float>((1u << pixels.bits_per_channel) - 1u);
  image.pixels.resize(pixels.green.size());
  for (std::size_t i = 0; i < image.pixels.size(); ++i) {
    // Rounded integer mean: exact for a grey projector image (r = g = b).
    const unsigned sum = 0u + pixels.red[i] + pixels.green[i] + pixels.blue[i];
    image.pixels[i] = static_cast<float>((sum + 1u) / 3u) / levels;
  }
  return image;
}

class ScreenCamera final : public Camera {
 public:
  ScreenCamera(std::unique_ptr<X11Display> display, ScreenRect rect, ScreenCameraOptions options) :
      display_(std::move(display)), rect_(rect), options_(options) {}

  std::string name() const override { return "screen:" + display_->name() + "@" + rect_.ToString(); }

  core::Status Configure(const CameraSettings& settings) override {
    if ((settings.width != 0 && settings.width != rect_.width) ||
        (settings.height != 0 && settings.height != rect_.height))
      return core::InvalidArgument("screen camera: its frames are the screen rectangle " + rect_.ToString() +
                                   "; width/height cannot differ");
    auto probe = ReadScreen(*display_, rect_);
    if (!probe.ok()) return probe.status();
    format_.width = probe->width;
    format_.height = probe->height;
    format_.bit_depth = probe->bits_per_channel;
    format_.pixel_format = "X11 root window";
    if (settings.exposure_us > 0 || settings.gain > 0) format_.notes.push_back("exposure/gain: not applicable");
    return core::Status::Ok();
  }
  CameraFormat format() const override { return format_; }
  core::Status Start() override {
    delayed_.clear();
    return core::Status::Ok();
  }
  core::StatusOr<CameraFrame> Grab() override {
    ++grabs_;
    if (options_.stale_every > 0 && grabs_ % options_.stale_every == 0 && has_last_) {
      CameraFrame stale = last_;
      stale.sequence = sequence_++;
      return stale;
    }
    auto pixels = ReadScreen(*display_, rect_);
    if (!pixels.ok()) return pixels.status();
    CameraFrame frame;
    frame.image = Luminance(*pixels);
    frame.timestamp_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                             std::chrono::steady_clock::now().time_since_epoch()).count();
    // Prime the delay line with the first read, as a pipeline full of the current picture.
    if (delayed_.empty())
      for (int i = 0; i < options_.delay_frames; ++i) delayed_.push_back(frame);
    delayed_.push_back(std::move(frame));
    CameraFrame out = std::move(delayed_.front());
    delayed_.pop_front();
    out.sequence = sequence_++;
    last_ = out;
    has_last_ = true;
    return out;
  }
  core::Status Stop() override { return core::Status::Ok(); }

 private:
  std::unique_ptr<X11Display> display_;
  ScreenRect rect_;
  ScreenCameraOptions options_;
  CameraFormat format_;
  std::deque<CameraFrame> delayed_;
  CameraFrame last_;
  bool has_last_ = false;
  long long grabs_ = 0;
  std::uint64_t sequence_ = 0;
};

}  // namespace

core::StatusOr<ScreenPixels> GrabScreen(const std::string& display, const ScreenRect& rect) {
  auto connection = X11Display::Open(display, "screen grab");
  if (!connection.ok()) return connection.status();
  return ReadScreen(**connection, rect);
}

core::StatusOr<std::unique_ptr<Camera>> OpenScreenCamera(const std::string& display, const ScreenRect& rect,
                                                         const ScreenCameraOptions& options) {
  if (options.delay_frames < 0 || options.delay_frames > 60)
    return core::InvalidArgument("screen camera: delay_frames " + std::to_string(options.delay_frames) +
                                 " is outside [0, 60]");
  if (options.stale_every < 0)
    return core::InvalidArgument("screen camera: stale_every must be >= 0");
  auto connection = X11Display::Open(display, "screen camera");
  if (!connection.ok()) return connection.status();
  return std::unique_ptr<Camera>(new ScreenCamera(std::move(*connection), rect, options));
}

}  // namespace sltune::devices::hw
