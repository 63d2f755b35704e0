// The projector of a hardware rig: a borderless window covering exactly the
// projector's screen (a monitor rectangle of an X display), showing frames
// 1:1: one value per projector pixel, no scaling, no filtering, no colour
// management (Xlib XPutImage into an override-redirect window: no toolkit, no
// DPI scaling, no window manager in the path).
#pragma once

#include <memory>
#include <span>
#include <string>

#include "sltune/core/status.h"

namespace sltune::devices::hw {

// A rectangle of the X screen, in root-window pixels: a monitor's geometry.
struct ScreenRect {
  int x = 0;
  int y = 0;
  int width = 0;   // 0 = the whole X screen
  int height = 0;
  // "WIDTHxHEIGHT+X+Y" (X11 geometry); refuses anything else naming the text.
  static core::StatusOr<ScreenRect> Parse(const std::string& text);
  std::string ToString() const;
};

struct ProjectorSettings {
  std::string display;  // X display name (":0"); "" = $DISPLAY
  ScreenRect screen;    // the projector's monitor; width 0 = the whole screen
  int bit_depth = 8;    // 8, or 10 (needs a depth-30 TrueColor visual)
};

class Projector {
 public:
  virtual ~Projector() = default;
  Projector(const Projector&) = delete;
  Projector& operator=(const Projector&) = delete;

  virtual int width() const = 0;      // projector pixels
  virtual int height() const = 0;
  virtual int bit_depth() const = 0;  // output quantisation: value v shows as round(v (2^bits - 1))
  virtual std::string name() const = 0;
  // Shows a frame made of two row-constant parts: rows [0, height - strip_rows)
  // show `top` (width() values), rows [height - strip_rows, height) show
  // `strip` (width() values; ignored when strip_rows is 0). Values in [0, 1]
  // (clamped). Returns once the X server has the frame (XSync); when it
  // reaches the light path is the display's business (latency is measured).
  virtual core::Status Show(std::span<const float> top, std::span<const float> strip, int strip_rows) = 0;
  // Shows a frame whose top band is constant along each row: row y of rows
  // [0, height - strip_rows) shows `rows[y]` (height - strip_rows values) in
  // columns [first_column, first_column + columns) and black elsewhere; the
  // strip as in Show. Values in [0, 1] (clamped). A projector that cannot
  // draw such frames says so with can_show_rows() and refuses them
  // (FAILED_PRECONDITION).
  virtual core::Status ShowRows(std::span<const float> rows, int first_column, int columns,
                                std::span<const float> strip, int strip_rows) = 0;
  virtual bool can_show_rows() const = 0;
  // Shows a 2-D frame (a set-up checkerboard): `image` holds `columns` values
  // per row for each of rows [0, height - strip_rows), row-major, drawn in
  // columns [first_column, first_column + columns) with black elsewhere; the
  // strip as in Show. Values in [0, 1] (clamped). A projector that cannot
  // refuses (FAILED_PRECONDITION, the default).
  virtual core::Status ShowImage(std::span<const float> /*image*/, int /*first_column*/, int /*columns*/,
                                 std::span<const float> /*strip*/, int /*strip_rows*/) {
    return core::FailedPrecondition("projector " + name() + " cannot draw 2-D frames");
  }

 protected:
  Projector() = default;
};

// Opens the display (a clear error if it cannot: no $DISPLAY, no server, no
// depth-30 visual for bit_depth 10, a rectangle off the screen) and maps the
// window, black.
core::StatusOr<std::unique_ptr<Projector>> OpenX11Projector(const ProjectorSettings& settings);

}  // namespace sltune::devices::hw
