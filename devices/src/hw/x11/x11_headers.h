// Internal: the Xlib headers, without their macros that collide with ours
// (Xlib #defines Status as int; sltune's Status is core::Status). Include
// this instead of <X11/...> directly.
#pragma once

#include <X11/Xatom.h>
#include <X11/Xlib.h>
#include <X11/Xutil.h>

#undef Status
