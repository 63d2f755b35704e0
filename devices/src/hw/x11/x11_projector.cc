// The projector: an override-redirect window at the monitor's geometry,
// filled with XPutImage; frames constant down each column (Show) or along
// each row (ShowRows). Override-redirect keeps window managers out (no
// decorations, no placement, no fullscreen animation); XPutImage copies
// pixel values as given: no toolkit scaling or filtering, no colour
// management (X has none in this path).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "sltune/core/projector_level.h"
#include "sltune/devices/hw/projector.h"
#include "x11_display.h"

namespace sltune::devices::hw {

namespace {

using internal::ChannelField;
using internal::X11Display;

class X11Projector final : public Projector {
 public:
  X11Projector(std::unique_ptr<X11Display> display, ScreenRect rect, int bits) :
      display_(std::move(display)), rect_(rect), bits_(bits) {}

  ~X11Projector() override {
    Display* d = display_->get();
    if (image_ != nullptr) {
      image_->data = nullptr;  // pixels_ owns the memory, not Xlib
      XDestroyImage(image_);
    }
    if (gc_ != nullptr) XFreeGC(d, gc_);
    if (window_ != 0) XDestroyWindow(d, window_);
    if (cursor_ != 0) XFreeCursor(d, cursor_);
    if (colormap_ != 0) XFreeColormap(d, colormap_);
    XSync(d, False);
  }

  core::Status Init(const XVisualInfo& visual) {
    Display* d = display_->get();
    const Window root = RootWindow(d, visual.screen);
    visual_depth_ = visual.depth;
    red_ = ChannelField::FromMask(visual.red_mask);
    green_ = ChannelField::FromMask(visual.green_mask);
    blue_ = ChannelField::FromMask(visual.blue_mask);
    colormap_ = XCreateColormap(d, root, visual.visual, AllocNone);

    // An invisible cursor: the pointer may rest on the projector's screen.
    const char empty_bits[1] = {0};
    Pixmap empty = XCreateBitmapFromData(d, root, empty_bits, 1, 1);
    XColor black{};
    cursor_ = XCreatePixmapCursor(d, empty, empty, &black, &black, 0, 0);
    XFreePixmap(d, empty);

    XSetWindowAttributes attributes{};
    attributes.override_redirect = True;
    attributes.background_pixel = 0;
    attributes.border_pixel = 0;
    attributes.colormap = colormap_;
    attributes.cursor = cursor_;
    attributes.backing_store = Always;  // keeps the frame if something covers the window briefly
    const unsigned long mask =
        CWOverrideRedirect | CWBackPixel | CWBorderPixel | CWColormap | CWCursor | CWBackingStore;
    window_ = XCreateWindow(d, root, rect_.x, rect_.y, static_cast<unsigned>(rect_.width),
                            static_cast<unsigned>(rect_.height), 0, visual.depth, InputOutput, visual.visual, mask,
                            &attributes);
    XStoreName(d, window_, "sltune projector");
    // Ask compositors to leave the window alone (no blending, scaling or colour transforms).
    const Atom bypass = XInternAtom(d, "_NET_WM_BYPASS_COMPOSITOR", False);
    const long one = 1;
    XChangeProperty(d, window_, bypass, XA_CARDINAL, 32, PropModeReplace, reinterpret_cast<const unsigned char*>(&one),
                    1);
    gc_ = XCreateGC(d, window_, 0, nullptr);
    XMapRaised(d, window_);
    SLTUNE_RETURN_IF_ERROR(display_->Sync("projector: creating the window"));

    image_ = XCreateImage(d, visual.visual, static_cast<unsigned>(visual.depth), ZPixmap, 0, nullptr,
                          static_cast<unsigned>(rect_.width), static_cast<unsigned>(rect_.height), 32, 0);
    if (image_ == nullptr) return core::Internal("projector: XCreateImage failed");
    pixels_.assign(static_cast<std::size_t>(image_->bytes_per_line) * rect_.height, 0);
    image_->data = pixels_.data();
    std::vector<float> black_row(static_cast<std::size_t>(rect_.width), 0.0f);
    return Show(black_row, {}, 0);
  }

  int width() const override { return rect_.width; }
  int height() const override { return rect_.height; }
  int bit_depth() const override { return bits_; }
  std::string name() const override {
    return "x11:" + display_->name() + "@" + rect_.ToString() + "/" + std::to_string(bits_) + "bit";
  }

  core::Status Show(std::span<const float> top, std::span<const float> strip, int strip_rows) override {
    if (static_cast<int>(top.size()) != rect_.width)
      return core::InvalidArgument("projector: a frame row has " + std::to_string(top.size()) +
                                   " values; the projector is " + std::to_string(rect_.width) + " pixels wide");
    SLTUNE_RETURN_IF_ERROR(CheckStrip(strip, strip_rows));
    DropEvents();
    FillRows(top, 0, rect_.height - strip_rows);
    if (strip_rows > 0) FillRows(strip, rect_.height - strip_rows, rect_.height);
    return Present();
  }

  core::Status ShowRows(std::span<const float> rows, int first_column, int columns, std::span<const float> strip,
                        int strip_rows) override {
    SLTUNE_RETURN_IF_ERROR(CheckStrip(strip, strip_rows));
    const int band = rect_.height - strip_rows;
    if (static_cast<int>(rows.size()) != band)
      return core::InvalidArgument("projector: a row pattern has " + std::to_string(rows.size()) +
                                   " values; the frame has " + std::to_string(band) + " rows above a strip of " +
                                   std::to_string(strip_rows));
    if (first_column < 0 || columns < 0 || first_column + columns > rect_.width)
      return core::InvalidArgument("projector: columns [" + std::to_string(first_column) + ", " +
                                   std::to_string(first_column + columns) + ") of a row pattern are outside [0, " +
                                   std::to_string(rect_.width) + ")");
    DropEvents();
    const unsigned long black = PixelOf(0.0f);
    for (int y = 0; y < band; ++y) {
      row_pixels_.assign(static_cast<std::size_t>(rect_.width), black);
      std::fill_n(row_pixels_.begin() + first_column, columns, PixelOf(rows[static_cast<std::size_t>(y)]));
      WritePixelRow(y);
    }
    if (strip_rows > 0) FillRows(strip, band, rect_.height);
    return Present();
  }

  bool can_show_rows() const override { return true; }

  core::Status ShowImage(std::span<const float> image, int first_column, int columns, std::span<const float> strip,
                         int strip_rows) override {
    SLTUNE_RETURN_IF_ERROR(CheckStrip(strip, strip_rows));
    const int band = rect_.height - strip_rows;
    if (first_column < 0 || columns < 0 || first_column + columns > rect_.width)
      return core::InvalidArgument("projector: columns [" + std::to_string(first_column) + ", " +
                                   std::to_string(first_column + columns) + ") of a frame are outside [0, " +
                                   std::to_string(rect_.width) + ")");
    if (image.size() != static_cast<std::size_t>(band) * static_cast<std::size_t>(columns))
      return core::InvalidArgument("projector: a 2-D frame has " + std::to_string(image.size()) + " values for " +
                                   std::to_string(columns) + " x " + std::to_string(band) + " pixels");
    DropEvents();
    const unsigned long black = PixelOf(0.0f);
    for (int y = 0; y < band; ++y) {
      row_pixels_.assign(static_cast<std::size_t>(rect_.width), black);
      for (int x = 0; x < columns; ++x)
        row_pixels_[static_cast<std::size_t>(first_column + x)] =
            PixelOf(image[static_cast<std::size_t>(y) * columns + x]);
      WritePixelRow(y);
    }
    if (strip_rows > 0) FillRows(strip, band, rect_.height);
    return Present();
  }

 private:
  unsigned long PixelOf(float value) const {
    const unsigned q = core::ProjectorLevel(value, bits_);
    auto scaled = [&](const ChannelField& field) {
      // Same bits as the visual's channel: as is. Wider channel (8-bit output on a
      // 10-bit visual): replicate the top bits, so full scale stays full scale.
      if (field.bits == bits_) return field.Pack(q);
      if (field.bits > bits_) {
        unsigned wide = q << (field.bits - bits_);
        wide |= q >> (2 * bits_ - field.bits);
        return field.Pack(wide);
      }
      return field.Pack(q >> (bits_ - field.bits));
    };
    return scaled(red_) | scaled(green_) | scaled(blue_);
  }

  core::Status CheckStrip(std::span<const float> strip, int strip_rows) const {
    if (strip_rows < 0 || strip_rows > rect_.height)
      return core::InvalidArgument("projector: strip_rows " + std::to_string(strip_rows) + " is outside [0, " +
                                   std::to_string(rect_.height) + "]");
    if (strip_rows > 0 && static_cast<int>(strip.size()) != rect_.width)
      return core::InvalidArgument("projector: the strip has " + std::to_string(strip.size()) +
                                   " values; the projector is " + std::to_string(rect_.width) + " pixels wide");
    return core::Status::Ok();
  }

  // Nothing reads input from this window; drop whatever the server queued.
  void DropEvents() {
    Display* d = display_->get();
    while (XPending(d) > 0) {
      XEvent event;
      XNextEvent(d, &event);
    }
  }

  core::Status Present() {
    Display* d = display_->get();
    XRaiseWindow(d, window_);
    XPutImage(d, window_, gc_, image_, 0, 0, 0, 0, static_cast<unsigned>(rect_.width),
              static_cast<unsigned>(rect_.height));
    return display_->Sync("projector: showing a frame");
  }

  // row_pixels_ (rect_.width pixel values) into row y of the image.
  void WritePixelRow(int y) {
    char* const line = image_->data + static_cast<std::ptrdiff_t>(y) * image_->bytes_per_line;
    if (internal::IsNative32(*image_)) {
      auto* row = reinterpret_cast<std::uint32_t*>(line);
      for (std::size_t x = 0; x < row_pixels_.size(); ++x) row[x] = static_cast<std::uint32_t>(row_pixels_[x]);
    } else {
      for (int x = 0; x < rect_.width; ++x) XPutPixel(image_, x, y, row_pixels_[static_cast<std::size_t>(x)]);
    }
  }

  void FillRows(std::span<const float> values, int first_row, int end_row) {
    if (first_row >= end_row) return;
    row_pixels_.resize(values.size());
    for (std::size_t x = 0; x < values.size(); ++x) row_pixels_[x] = PixelOf(values[x]);
    WritePixelRow(first_row);
    // Every row of the band is the same (a column pattern is constant down a column).
    const char* const first = image_->data + static_cast<std::ptrdiff_t>(first_row) * image_->bytes_per_line;
    for (int y = first_row + 1; y < end_row; ++y)
      std::memcpy(image_->data + static_cast<std::ptrdiff_t>(y) * image_->bytes_per_line, first,
                  static_cast<std::size_t>(image_->bytes_per_line));
  }

  std::unique_ptr<X11Display> display_;
  ScreenRect rect_;
  int bits_;
  int visual_depth_ = 0;
  ChannelField red_, green_, blue_;
  Colormap colormap_ = 0;
  Cursor cursor_ = 0;
  Window window_ = 0;
  GC gc_ = nullptr;
  XImage* image_ = nullptr;
  std::vector<char> pixels_;
  std::vector<unsigned long> row_pixels_;
};

}  // namespace

core::StatusOr<std::unique_ptr<Projector>> OpenX11Projector(const ProjectorSettings& settings) {
  if (settings.bit_depth != 8 && settings.bit_depth != 10)
    return core::InvalidArgument("projector: depth " + std::to_string(settings.bit_depth) + " is not 8 or 10");
  auto display = X11Display::Open(settings.display, "projector");
  if (!display.ok()) return display.status();
  Display* d = (*display)->get();
  const int screen = DefaultScreen(d);
  const int screen_width = DisplayWidth(d, screen), screen_height = DisplayHeight(d, screen);
  ScreenRect rect = settings.screen;
  if (rect.width == 0) rect = ScreenRect{0, 0, screen_width, screen_height};
  if (rect.width <= 0 || rect.height <= 0 || rect.x < 0 || rect.y < 0 || rect.x + rect.width > screen_width ||
      rect.y + rect.height > screen_height)
    return core::InvalidArgument("projector: screen " + rect.ToString() + " is not inside X display '" +
                                 (*display)->name() + "' (" + std::to_string(screen_width) + "x" +
                                 std::to_string(screen_height) + ")");
  XVisualInfo visual{};
  if (settings.bit_depth == 10) {
    if (!XMatchVisualInfo(d, screen, 30, TrueColor, &visual))
      return core::FailedPrecondition("projector: 10-bit output needs a depth-30 TrueColor visual; X display '" +
                                      (*display)->name() +
                                      "' has none (Xorg: DefaultDepth 30 in the Screen section; or use depth=8)");
  } else if (!XMatchVisualInfo(d, screen, 24, TrueColor, &visual) &&
             !XMatchVisualInfo(d, screen, 30, TrueColor, &visual)) {
    return core::FailedPrecondition("projector: X display '" + (*display)->name() +
                                    "' has no depth-24 or depth-30 TrueColor visual");
  }
  auto projector = std::make_unique<X11Projector>(std::move(*display), rect, settings.bit_depth);
  SLTUNE_RETURN_IF_ERROR(projector->Init(visual));
  return std::unique_ptr<Projector>(std::move(projector));
}

}  // namespace sltune::devices::hw
