// The image Jacobian J = d image / d pattern, measured optically (paper 3, 4.1).
//
// Strided probes: for pattern k, a base capture of the projected pattern c and
// B probe captures of c + h a_b, where a_b raises every column n = b (mod B)
// (lowers it by h where c + h would exceed 1). Without indirect light pixel m
// responds only to columns near its correspondence, so each probe's image
// difference at m is the Jacobian entry of the one probed column nearest the
// correspondence; the B probes together give m's window of B consecutive
// columns centred on the correspondence. Exact while the response's column
// support is shorter than B columns (MeasureColumnSupport measures it,
// AcquireJacobianAutoStride widens B until it is).
//
// Each entry is a forward difference (i' - i) / (actual step), the actual step
// being the float difference between the probe and the base value of that
// column (+h, or -h where stepped down): a secant of the projector-camera
// response over [c, c + h], as the paper's optical subroutine returns.
//
// Hadamard multiplexing (spec.hadamard, for rigs with indirect light, paper 5):
// instead of raising one stride class per capture, capture j raises the
// classes b with S[j][b] = 1, S being the first B columns of the S-matrix of
// order L = 2^p - 1 >= B (from the Sylvester Hadamard matrix of order L + 1:
// S[j][b] = 1 where popcount((j + 1) & (b + 1)) is odd; with L = B each capture
// raises (L + 1) / 2 classes, about half of them otherwise). The B class
// responses are recovered from the L differences by the least-squares inverse
// (S^T S)^-1 S^T (the plain inverse when L = B, e.g. B = 3, 7, 15, 31, 63;
// other B cost L probes, e.g. B = 8: 15). On a linear system the result equals the plain
// strided one; with signal-independent noise of variance s^2 per image an entry's
// variance (times h^2) is 4 s^2 / (L + 1) instead of the plain probes' 2 s^2
// (L = B = 7: a quarter; the base image's noise included).
//
// Captures: every probe (and the base) is captured `samples` times and the
// images averaged. Probes go to the system in batches of at most 16 images per
// Capture call (a batch holds whole K-pattern sets).
//
// Stored sparsely: per pixel, the first column of its window, and per pattern
// B values. Never M x N. Acquisition memory: the values (K M B floats), the
// averaged base (K M floats) and one batch of captured images.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "sltune/core/imaging.h"
#include "sltune/core/limits.h"  // the stride, step and samples ranges
#include "sltune/core/pattern_set.h"
#include "sltune/core/status.h"

namespace sltune::core {

struct JacobianSpec {
  int stride = 7;          // B, in [2, 64] (and <= N)
  double step = 0.1;       // h, in [1e-4, 0.5]: well above 8-bit quantisation and noise
  int samples = 1;         // captures averaged per probe, in [1, 16]
  bool hadamard = false;   // Hadamard-multiplexed probes (rigs with indirect light)

  // Refuses a field out of range, naming it and its range.
  Status Check() const;
  // Probe captures per pattern and sample: B (plain) or L = 2^p - 1 >= B
  // (Hadamard; B = 7 -> 7, B = 8 -> 15). Precondition: Check() is OK.
  int ProbesPerPattern() const;
  // Captures (camera images) one acquisition costs for K patterns:
  //   K * samples * (1 + ProbesPerPattern())
  // i.e. K (B + 1) samples plain (K = 4, B = 7: 32), K (L + 1) samples Hadamard
  // (B = 7: 32 too). With reuse_base (AcquireJacobian given base images), the
  // base costs samples - 1 captures per pattern instead of samples.
  int CapturesFor(int num_patterns, bool reuse_base = false) const;
};

// Jacobian w.r.t. PROJECTED columns (after any circular shift).
struct SparseJacobian {
  int num_patterns = 0;
  int num_columns = 0;
  int width = 0;
  int height = 0;
  int stride = 0;                     // window length B
  // Per pixel (row-major, width x height): first projected column of its
  // window, -1 = no data. A pixel with correspondence u has
  // first = clamp(round(u - (B - 1) / 2), 0, N - B): for odd B the window is
  // round(u) - (B-1)/2 .. round(u) + (B-1)/2; for even B it is centred on u
  // (B = 2: the two columns u is interpolated between); clamped to the projector.
  std::vector<std::int32_t> first;
  std::vector<float> values;          // [k][pixel][b]: d i_k[pixel] / d c_k[first + b]

  float at(int k, std::size_t pixel, int b) const {
    return values[(static_cast<std::size_t>(k) * first.size() + pixel) * stride + b];
  }
};

// Measures J at the projected patterns `projected` (K x N, values in [0, 1]).
// `correspondence` holds each pixel's projected sub-column (width x height;
// NaN, or anything outside [-0.5, N - 0.5], = unknown: those pixels get
// first = -1 and zero values). Errors: a bad spec, a pattern set whose N
// differs from the system's or with a value outside [0, 1], a correspondence
// of the wrong size (all INVALID_ARGUMENT naming the field); a capture's error
// is passed on; a capture returning the wrong number of values is INTERNAL.
StatusOr<SparseJacobian> AcquireJacobian(ImagingSystem& system, const PatternSet& projected,
                                         std::span<const float> correspondence, const JacobianSpec& spec);

// The same, with `base_images` (K x height x width, [k][y][x]) already captured
// of `projected` (e.g. the tuning iteration's own capture): it serves as one
// base sample, so only samples - 1 further base samples are captured
// (CapturesFor(K, true)). An empty span captures the base as above.
StatusOr<SparseJacobian> AcquireJacobian(ImagingSystem& system, const PatternSet& projected,
                                         std::span<const float> correspondence, const JacobianSpec& spec,
                                         std::span<const float> base_images);

// The same, into *out, reusing its buffers' capacity: a tuning loop that
// re-acquires every 15 iterations into the same SparseJacobian avoids
// allocating (and page-faulting) K M B floats each time, which on a VM costs
// more than the acquisition's own arithmetic. On error *out is valid but
// unspecified.
Status AcquireJacobianInto(ImagingSystem& system, const PatternSet& projected, std::span<const float> correspondence,
                           const JacobianSpec& spec, std::span<const float> base_images, SparseJacobian* out);

// Chains an image gradient with J into a pattern gradient (paper Eq. 7-8):
//   d_patterns[k][(n - shift) mod N] += sum_m d_images[k][m] * J[k][m][n]
// for the `rows` (camera row indices) the minibatch used, d_images laid out
// [k][r][x] over those rows (ComputeLossAndGradients' d_images). `shift` is the
// circular shift the patterns were projected with (projected column n shows
// pattern column (n - shift) mod N); any integer, negative included.
// d_patterns is K x N and is added to (pass the loss's d_patterns to get the
// total gradient). Serial, summed in double per pattern column: deterministic.
// Errors (INVALID_ARGUMENT, naming the field): an inconsistent jacobian, a row
// outside [0, height), d_images not K x rows x width, d_patterns not K x N.
Status ChainImageGradient(const SparseJacobian& jacobian, std::span<const int> rows, std::span<const float> d_images,
                          int shift, std::span<float> d_patterns);

// Column support of the response: the number of window entries b whose
// |response| exceeds `fraction` of the window's largest, the response being
// sum_k J_k (all patterns together) averaged over a tile of tile x tile pixels
// (tile = 1 is per pixel; with tile > 1 windows clamped at the projector's
// ends, first = 0 or N - B, are left out, being off-centre, and tiles need
// usable data on at least half their pixels).
// Averaging the signed entries over a tile cancels the camera noise, which
// per pixel is commonly above 5% of the largest entry, while the support
// (defocus, blur) varies only slowly across the image. But on a noisy rig
// the tile's mean of a pure-noise entry still clears 5% of the largest (7
// counts of noise on a 10-bit camera made 4 true columns read as 29, issue
// 31), so with tile > 1 an entry counts only when its tile mean is also
// `min_significance` standard errors from 0 (the spread of that entry over
// the tile's pixels / sqrt(pixels)): a significance test against the noise
// the measurement carries anyway. At 4 standard errors a pure-noise entry
// passes with probability 6e-5, so among 31 entries of a tile one passes in
// about 0.2% of the tiles, below the 1% the 99th percentile ignores. The
// spread also holds the response's own variation across the tile (pixels
// see different sub-columns), which only makes the test stricter at the
// support's faint edges. min_significance 0 is the plain 5% rule (tile = 1
// always is: one pixel has no spread). Returns the 99th percentile over
// tiles (0 when none has data). Support >= B (it cannot exceed B: wider
// responses fold back into the window) means the strided recovery is no
// longer exact. fraction in (0, 1), tile in [1, 256], min_significance in
// [0, 100]; out-of-range values are clamped into those ranges.
inline constexpr double kColumnSupportSignificance = 4.0;
int MeasureColumnSupport(const SparseJacobian& jacobian, double fraction = 0.05, int tile = 8,
                         double min_significance = kColumnSupportSignificance);

// Auto stride (issue 4): acquires with spec.stride, measures the support and,
// while it reaches the stride and the stride is below max_stride, acquires
// again with B = min(2 B + 1, max_stride). Never lowers B below spec.stride.
struct AutoStrideResult {
  SparseJacobian jacobian;  // the last acquisition, at `stride`
  int stride = 0;           // the B finally used
  int support = 0;          // MeasureColumnSupport of `jacobian`
  bool exact = false;       // support < stride; false = warn: wider than max_stride allows
  long long captures = 0;   // captures spent by all acquisitions together
};
// max_stride in [spec.stride, 64]; errors as AcquireJacobian's.
StatusOr<AutoStrideResult> AcquireJacobianAutoStride(ImagingSystem& system, const PatternSet& projected,
                                                     std::span<const float> correspondence, const JacobianSpec& spec,
                                                     int max_stride = 31, double fraction = 0.05, int tile = 8);

}  // namespace sltune::core
