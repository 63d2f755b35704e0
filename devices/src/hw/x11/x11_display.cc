#include "x11_display.h"

#include <atomic>
#include <bit>
#include <cstdlib>
#include <mutex>

namespace sltune::devices::hw::internal {

namespace {

// Xlib's handlers are process-wide: the last error is kept per process (X
// errors are rare and only ever read right after an XSync of the same thread).
std::atomic<int> g_last_error_code{0};
std::atomic<int> g_last_request_code{0};

int RecordXError(Display*, XErrorEvent* event) {
  g_last_error_code = event->error_code;
  g_last_request_code = event->request_code;
  return 0;
}

// The connection died (server gone): Xlib calls this, then the exit handler.
int RecordIOError(Display*) { return 0; }
// Returning (instead of exit()) leaves the Display dead but the process alive.
void DoNotExit(Display*, void* lost) { static_cast<std::atomic<bool>*>(lost)->store(true); }

void InstallHandlersOnce() {
  static std::once_flag once;
  std::call_once(once, [] {
    XInitThreads();  // displays may be used from the capture thread of a server
    XSetErrorHandler(RecordXError);
    XSetIOErrorHandler(RecordIOError);
  });
}

}  // namespace

core::StatusOr<std::unique_ptr<X11Display>> X11Display::Open(const std::string& name, const std::string& who) {
  InstallHandlersOnce();
  std::string shown = name;
  if (shown.empty()) {
    const char* env = std::getenv("DISPLAY");
    if (env == nullptr || *env == '\0')
      return core::FailedPrecondition(who + ": no X display: $DISPLAY is not set and the spec names none "
                                            "(e.g. display=:0)");
    shown = env;
  }
  Display* display = XOpenDisplay(shown.c_str());
  if (display == nullptr)
    return core::FailedPrecondition(who + ": cannot open X display '" + shown +
                                    "' (no X server there, or not authorised: check $XAUTHORITY)");
  std::unique_ptr<X11Display> result(new X11Display(display, shown));
  XSetIOErrorExitHandler(display, DoNotExit, &result->lost_);
  return result;
}

// Closed even when the connection was lost: Xlib then only frees its memory.
X11Display::~X11Display() { XCloseDisplay(display_); }

core::Status X11Display::Sync(const std::string& what) {
  if (lost_.load())
    return core::FailedPrecondition(what + ": the connection to X display '" + name_ + "' was lost");
  g_last_error_code = 0;
  XSync(display_, False);
  if (lost_.load())
    return core::FailedPrecondition(what + ": the connection to X display '" + name_ + "' was lost");
  const int code = g_last_error_code.exchange(0);
  if (code != 0) {
    char text[256] = {};
    XGetErrorText(display_, code, text, sizeof text);
    return core::Internal(what + ": X error " + std::to_string(code) + " (" + text + ") on request " +
                          std::to_string(g_last_request_code.load()) + " of display '" + name_ + "'");
  }
  return core::Status::Ok();
}

}  // namespace sltune::devices::hw::internal

namespace sltune::devices::hw::internal {

ChannelField ChannelField::FromMask(unsigned long mask) {
  ChannelField field;
  if (mask == 0) return field;
  while (((mask >> field.shift) & 1ul) == 0) ++field.shift;
  while (((mask >> (field.shift + field.bits)) & 1ul) != 0) ++field.bits;
  return field;
}

bool IsNative32(const XImage& image) {
  const int host_order = (std::endian::native == std::endian::little) ? LSBFirst : MSBFirst;
  return image.bits_per_pixel == 32 && image.byte_order == host_order;
}

}  // namespace sltune::devices::hw::internal
