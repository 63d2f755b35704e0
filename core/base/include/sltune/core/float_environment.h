// Flush-to-zero (FTZ) and denormals-are-zero (DAZ) for the calling thread.
//
// Why: Intel cores take a microcode assist (about 100 cycles) for every float
// operation that reads or writes a subnormal value; AMD Zen cores mostly do
// not. A trained, sharp softmax puts subnormal-sized terms into every product
// of the backward pass, so without these modes a session slows 15-30x on Intel
// as it converges (docs/numerics.md, "Subnormals"). With both modes on, a
// subnormal input reads as 0 and a result that would be subnormal is 0.
//
// Scope: the modes are per thread; a thread started afterwards by this thread
// inherits them (pthread_create copies the floating-point environment). So
// every program calls FlushDenormals() first thing in main(), every thread that
// computes calls it at its start, and core's parallel loops (parallel.h) set
// them for their body whatever thread runs it.
//
// Platforms: x86-64 sets MXCSR.FTZ (bit 15) and MXCSR.DAZ (bit 6), which act on
// SSE and AVX code, float and double; aarch64 sets FPCR.FZ (bit 24), which does
// both. Elsewhere the calls do nothing and DenormalsFlushed() is false.
#pragma once

#include <cstdint>

namespace sltune::core {

// Whether this platform has the modes (x86-64, aarch64).
bool CanFlushDenormals();
// Turns both modes on in the calling thread.
void FlushDenormals();
// Both modes are on in the calling thread.
bool DenormalsFlushed();
// Turns both modes off in the calling thread (tests, comparisons).
void KeepDenormals();

// Turns the modes on for a scope and gives the thread its previous modes back
// at the end: for library code that computes on threads it does not own (a
// caller's thread, OpenCV's parallel_for_ workers).
class ScopedDenormalFlush {
 public:
  ScopedDenormalFlush();
  ~ScopedDenormalFlush();
  ScopedDenormalFlush(const ScopedDenormalFlush&) = delete;
  ScopedDenormalFlush& operator=(const ScopedDenormalFlush&) = delete;

 private:
  std::uint64_t saved_;
};

}  // namespace sltune::core
