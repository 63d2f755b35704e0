#include "sltune/core/float_environment.h"

#if defined(__x86_64__)
#include <xmmintrin.h>
#endif

namespace sltune::core {
namespace {

#if defined(__x86_64__)
constexpr std::uint64_t kFlushBits = 0x8000 | 0x0040;  // MXCSR.FTZ | MXCSR.DAZ
std::uint64_t ReadControl() { return _mm_getcsr(); }
void WriteControl(std::uint64_t v) { _mm_setcsr(static_cast<unsigned>(v)); }
constexpr bool kSupported = true;
#elif defined(__aarch64__)
constexpr std::uint64_t kFlushBits = std::uint64_t{1} << 24;  // FPCR.FZ
std::uint64_t ReadControl() {
  std::uint64_t v;
  asm volatile("mrs %0, fpcr" : "=r"(v));
  return v;
}
void WriteControl(std::uint64_t v) { asm volatile("msr fpcr, %0" : : "r"(v)); }
constexpr bool kSupported = true;
#else
constexpr std::uint64_t kFlushBits = 0;
std::uint64_t ReadControl() { return 0; }
void WriteControl(std::uint64_t) {}
constexpr bool kSupported = false;
#endif

}  // namespace

bool CanFlushDenormals() { return kSupported; }

void FlushDenormals() {
  const std::uint64_t v = ReadControl();
  if ((v & kFlushBits) != kFlushBits) WriteControl(v | kFlushBits);
}

bool DenormalsFlushed() { return kSupported && (ReadControl() & kFlushBits) == kFlushBits; }

void KeepDenormals() {
  const std::uint64_t v = ReadControl();
  if (v & kFlushBits) WriteControl(v & ~kFlushBits);
}

ScopedDenormalFlush::ScopedDenormalFlush() : saved_(ReadControl()) {
  if ((saved_ & kFlushBits) != kFlushBits) WriteControl(saved_ | kFlushBits);
}

ScopedDenormalFlush::~ScopedDenormalFlush() {
  // Only the two modes are given back: exception flags raised in the scope stay raised.
  const std::uint64_t now = ReadControl();
  const std::uint64_t restored = (now & ~kFlushBits) | (saved_ & kFlushBits);
  if (restored != now) WriteControl(restored);
}

}  // namespace sltune::core
