// Internal: an X display connection that reports failures as Status instead
// of letting Xlib exit the process (its default error handlers do).
#pragma once

#include "x11_headers.h"

#include <atomic>
#include <memory>
#include <string>

#include "sltune/core/status.h"

namespace sltune::devices::hw::internal {

class X11Display {
 public:
  // Opens `name` ("" = $DISPLAY). Error: FAILED_PRECONDITION naming the display.
  static core::StatusOr<std::unique_ptr<X11Display>> Open(const std::string& name, const std::string& who);
  ~X11Display();
  X11Display(const X11Display&) = delete;
  X11Display& operator=(const X11Display&) = delete;

  Display* get() const { return display_; }
  const std::string& name() const { return name_; }
  // Syncs with the server and turns any X error since the last call, or a lost
  // connection, into a Status naming `what`.
  core::Status Sync(const std::string& what);

 private:
  X11Display(Display* display, std::string name) : display_(display), name_(std::move(name)) {}
  Display* display_;
  std::string name_;
  std::atomic<bool> lost_{false};  // set by Xlib's IO-error exit handler
};

}  // namespace sltune::devices::hw::internal

namespace sltune::devices::hw::internal {

// Where a TrueColor visual keeps one channel in a pixel value.
struct ChannelField {
  int shift = 0;
  int bits = 0;
  static ChannelField FromMask(unsigned long mask);
  unsigned long Pack(unsigned value) const { return static_cast<unsigned long>(value) << shift; }
  unsigned Unpack(unsigned long pixel) const { return static_cast<unsigned>((pixel >> shift) & ((1ul << bits) - 1)); }
};

// True when an XImage's pixels are 32-bit words in this host's byte order (the fast path).
bool IsNative32(const XImage& image);

}  // namespace sltune::devices::hw::internal
