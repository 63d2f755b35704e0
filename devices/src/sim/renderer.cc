#include "renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geometry.h"
#include "noise.h"
#include "sltune/core/parallel.h"

namespace sltune::devices::sim::internal {

namespace {

constexpr int kRespSize = 16384;
constexpr int kMaxLevels = 16;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// One axis of a chessboard seen through a box filter `edge` wide (which turns
// every step into a linear ramp centred on it): `inside` is the filtered
// indicator of the board's extent along the axis, `parity` the filtered
// +1 / -1 of the squares (+1 for the first), 0 outside.
struct ChessboardAxis {
  double inside = 0, parity = 0;
};

ChessboardAxis ChessboardAlong(double x, int squares, double side, double edge) {
  const double half = 0.5 * squares * side;
  const double t = (x + half) / side;  // in squares from the board's negative end
  auto square = [&](double i) -> ChessboardAxis {
    if (i < 0 || i >= squares) return {};
    return {1.0, (static_cast<std::int64_t>(i) & 1) ? -1.0 : 1.0};
  };
  // The nearest edge; edges are `side` >= 2 * edge apart, so no other is in reach.
  const double j = std::clamp(std::round(t), 0.0, static_cast<double>(squares));
  const double d = x - (-half + j * side);
  if (!(std::abs(d) < 0.5 * edge)) return square(std::floor(t));
  const ChessboardAxis before = square(j - 1), after = square(j);
  const double w = (d + 0.5 * edge) / edge;
  return {before.inside + w * (after.inside - before.inside), before.parity + w * (after.parity - before.parity)};
}

// The board's black squares are inside_x * inside_y * (1 + parity_x * parity_y) / 2;
// a box filter is separable, so filtering each factor's axis filters the board.
double ChessboardAlbedo(const Texture& t, V3 p) {
  const double edge = t.chessboard_edge();
  const ChessboardAxis x = ChessboardAlong(p.x, t.squares[0], t.square, edge);
  const ChessboardAxis y = ChessboardAlong(p.y, t.squares[1], t.square, edge);
  const double black = 0.5 * (x.inside * y.inside + x.parity * y.parity);
  return t.high - (t.high - t.low) * black;
}

double AlbedoAt(const Texture& t, V3 p, std::uint64_t seed) {
  switch (t.kind) {
    case Texture::Kind::kChessboard: return ChessboardAlbedo(t, p);
    case Texture::Kind::kConstant: return t.value;
    case Texture::Kind::kChecker: {
      // +0.5: a plane's local z is 0 up to round-off, which must not flip the parity.
      const auto ix = static_cast<std::int64_t>(std::floor(p.x / t.cell + 0.5));
      const auto iy = static_cast<std::int64_t>(std::floor(p.y / t.cell + 0.5));
      const auto iz = static_cast<std::int64_t>(std::floor(p.z / t.cell + 0.5));
      return ((ix + iy + iz) & 1) ? t.high : t.low;
    }
    case Texture::Kind::kRandom: {
      double sum = 0, norm = 0, amp = 1, freq = 1.0 / t.cell;
      for (int o = 0; o < t.octaves; ++o) {
        sum += amp * ValueNoise3(p.x * freq, p.y * freq, p.z * freq, seed + static_cast<std::uint64_t>(o));
        norm += amp;
        amp *= 0.5;
        freq *= 2.0;
      }
      return t.low + (t.high - t.low) * (sum / norm);
    }
  }
  return t.value;
}

// Sampled, normalised Gaussian of `sigma` applied to `in` (n values) with
// zero padding (no light beyond the projector's frame).
void BlurLine(const float* in, int n, double sigma, float* out) {
  if (sigma < 0.05) {
    std::copy(in, in + n, out);
    return;
  }
  const int r = static_cast<int>(std::ceil(4.0 * sigma));
  std::vector<float> k(2 * r + 1);
  double sum = 0;
  for (int i = -r; i <= r; ++i) sum += k[i + r] = static_cast<float>(std::exp(-0.5 * i * i / (sigma * sigma)));
  for (float& v : k) v = static_cast<float>(v / sum);
  for (int x = 0; x < n; ++x) {
    float acc = 0;
    const int lo = std::max(-r, -x), hi = std::min(r, n - 1 - x);
    for (int i = lo; i <= hi; ++i) acc += k[i + r] * in[x + i];
    out[x] = acc;
  }
}

inline std::uint64_t RowSeed(std::uint64_t scene_seed, std::uint64_t capture, int k, int y) {
  return HashCombine(HashCombine(HashCombine(scene_seed, capture), static_cast<std::uint64_t>(k)),
                     static_cast<std::uint64_t>(y));
}

template <bool kLevels>
inline float Sample(const float* radiance, int stride, float u, std::uint8_t lvl, float lw) {
  const int i0 = static_cast<int>(u);
  const float w = u - static_cast<float>(i0);
  if constexpr (kLevels) {
    const float* p = radiance + static_cast<std::ptrdiff_t>(lvl) * stride;
    const float s0 = p[i0] + w * (p[i0 + 1] - p[i0]);
    p += stride;
    const float s1 = p[i0] + w * (p[i0 + 1] - p[i0]);
    return s0 + lw * (s1 - s0);
  } else {
    (void)stride;
    (void)lvl;
    (void)lw;
    return radiance[i0] + w * (radiance[i0 + 1] - radiance[i0]);
  }
}

struct FinishParams {
  float k0, k1, qmax, inv_qmax;
  const float* resp;
  float exposure;  // the camera's exposure relative to the scene's (1 = as the scene says)
};

// Noise, saturation, response, quantisation of one pixel's mean value.
template <bool kNoise, bool kResponse>
inline float Finish(float m, const FinishParams& fp, FastRng& rng, const Ziggurat& zig) {
  // Exposure integrates light before noise and saturation; 1 leaves m untouched (bit for bit).
  if (fp.exposure != 1.0f) m *= fp.exposure;
  if constexpr (kNoise) m += std::sqrt(m * fp.k1 + fp.k0) * zig.Normal(rng);
  m = std::min(std::max(m, 0.0f), 1.0f);
  if constexpr (kResponse) {
    const float t = m * kRespSize;
    const int i = std::min(static_cast<int>(t), kRespSize - 1);
    m = fp.resp[i] + (t - static_cast<float>(i)) * (fp.resp[i + 1] - fp.resp[i]);
  }
  return static_cast<float>(static_cast<int>(m * fp.qmax + 0.5f)) * fp.inv_qmax;
}

// The albedo a ray sees at `p` on the object it hit, in [0, 1].
double AlbedoOf(const Scene& placed, const World& world, const std::vector<std::uint64_t>& tex_seed, const Hit& hit,
                V3 p) {
  const Object& obj = placed.objects[static_cast<std::size_t>(hit.object)];
  return std::clamp(AlbedoAt(obj.material.albedo, world.object_poses[static_cast<std::size_t>(hit.object)].ToLocal(p),
                             tex_seed[static_cast<std::size_t>(hit.object)]),
                    0.0, 1.0);
}

// The albedo over pixel (x, y)'s area: the mean of texture_samples^2 rays on
// an even grid over it (0 where a ray hits nothing).
double AreaAlbedo(const Scene& placed, const World& world, const std::vector<std::uint64_t>& tex_seed,
                  const CameraModel& cam, int x, int y, double cx, double cy) {
  const int n = cam.texture_samples;
  double sum = 0.0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double sx = x + (i + 0.5) / n - 0.5, sy = y + (j + 0.5) / n - 0.5;
      const V3 dir((sx - cx) / cam.fx, (sy - cy) / cam.fy, 1.0);
      Hit hit;
      if (world.Intersect({V3(), dir}, 1e-9, &hit)) sum += AlbedoOf(placed, world, tex_seed, hit, dir * hit.t);
    }
  return sum / (n * n);
}

}  // namespace

core::StatusOr<std::unique_ptr<Renderer>> Renderer::Create(const Scene& scene) {
  SLTUNE_RETURN_IF_ERROR(scene.Check());
  auto world = BuildWorld(scene);
  if (!world.ok()) return world.status();
  std::unique_ptr<Renderer> r(new Renderer());
  r->scene_ = scene;
  r->w_ = scene.camera.width;
  r->h_ = scene.camera.height;
  r->n_ = scene.projector.columns;
  for (const Object& o : scene.objects) r->has_indirect_ |= o.material.indirect > 0.0;
  r->BuildLuts();
  r->BuildStatic(scene, *world, &r->base_);
  r->poses_.resize(static_cast<std::size_t>(scene.scripted_poses()));
  return r;
}

core::StatusOr<const StaticFrame*> Renderer::FrameOf(int pose) const {
  if (pose == -1) return &base_;
  if (pose < -1 || pose >= static_cast<int>(poses_.size()))
    return core::InvalidArgument("pose must be in [-1, " + std::to_string(poses_.size() - 1) + "] (the scene has " +
                                 std::to_string(poses_.size()) + " scripted poses), got " + std::to_string(pose));
  std::lock_guard lock(poses_mutex_);
  std::unique_ptr<const StaticFrame>& cached = poses_[static_cast<std::size_t>(pose)];
  if (!cached) {
    const Scene placed = scene_.AtPose(pose);
    auto world = BuildWorld(placed);
    if (!world.ok()) return world.status();
    auto frame = std::make_unique<StaticFrame>();
    BuildStatic(placed, *world, frame.get());
    cached = std::move(frame);
  }
  return cached.get();
}

core::StatusOr<SimTruth> Renderer::Truth(int pose) const {
  auto frame = FrameOf(pose);
  if (!frame.ok()) return frame.status();
  return (*frame)->truth;
}

void Renderer::BuildLuts() {
  const ProjectorModel& p = scene_.projector;
  const int levels = 1 << p.bits;
  proj_lut_.resize(levels);
  for (int q = 0; q < levels; ++q) {
    const double c = static_cast<double>(q) / (levels - 1);
    proj_lut_[q] = static_cast<float>(p.black_level + (1.0 - p.black_level) * std::pow(c, p.gamma));
  }
  const CameraModel& c = scene_.camera;
  response_ = c.gamma != 1.0;
  if (response_) {
    resp_lut_.resize(kRespSize + 1);
    for (int i = 0; i <= kRespSize; ++i)
      resp_lut_[i] = static_cast<float>(std::pow(static_cast<double>(i) / kRespSize, 1.0 / c.gamma));
  }
  noise_ = c.shot_noise || c.read_noise > 0.0;
  k1_ = c.shot_noise ? static_cast<float>(c.gain / c.full_well) : 0.0f;
  const double read = c.gain * c.read_noise / c.full_well;
  k0_ = static_cast<float>(read * read);
  qmax_ = static_cast<float>((1 << c.bits) - 1);
}

void Renderer::BuildStatic(const Scene& placed, const World& world, StaticFrame* frame) const {
  const CameraModel& cam = scene_.camera;
  const ProjectorModel& pr = scene_.projector;
  StaticFrame& f = *frame;
  SimTruth& truth = f.truth;
  const std::size_t m = static_cast<std::size_t>(w_) * h_;
  const double cx = cam.cx.value_or(0.5 * (w_ - 1)), cy = cam.cy.value_or(0.5 * (h_ - 1));
  const double pcx = pr.cx.value_or(0.5 * (n_ - 1)), pcy = pr.cy.value_or(0.5 * (pr.rows - 1));
  const Pose proj{RotationFromDegrees(pr.rotation_deg), V3(pr.position)};

  truth.width = w_;
  truth.height = h_;
  truth.column.assign(m, kNaN);
  truth.row.assign(m, kNaN);
  truth.valid.assign(m, 0);
  truth.depth.assign(m, kNaN);
  f.col.assign(m, 0.0f);
  f.row.assign(m, 0.0f);
  f.a.assign(m, 0.0f);
  f.b.assign(m, 0.0f);
  if (has_indirect_) {
    f.src.assign(m, 0.0f);
    f.recv.assign(m, 0.0f);
  }
  const double last_row = pr.rows - 1.0;
  const bool depth_defocus = pr.defocus_slope > 0.0;
  std::vector<double> sigma(depth_defocus ? m : 0, -1.0);

  std::vector<std::uint64_t> tex_seed(placed.objects.size());
  for (std::size_t i = 0; i < tex_seed.size(); ++i) {
    const std::uint64_t s = placed.objects[i].material.albedo.seed;
    tex_seed[i] = s != 0 ? s : HashCombine(scene_.seed, 2 * static_cast<std::uint64_t>(i) + 1);
  }
  const double gain = cam.exposure * cam.gain;

  core::ParallelFor(cv::Range(0, h_), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y)
      for (int x = 0; x < w_; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * w_ + x;
        const V3 dir((x - cx) / cam.fx, (y - cy) / cam.fy, 1.0);
        Hit hit;
        if (!world.Intersect({V3(), dir}, 1e-9, &hit)) continue;
        const V3 p = dir * hit.t;
        truth.depth[i] = static_cast<float>(p.z);
        const Object& obj = placed.objects[hit.object];
        const double albedo = cam.texture_samples > 1
                                  ? AreaAlbedo(placed, world, tex_seed, cam, x, y, cx, cy)
                                  : AlbedoOf(placed, world, tex_seed, hit, p);
        const double r2 = ((x - cx) / cam.fx) * ((x - cx) / cam.fx) + ((y - cy) / cam.fy) * ((y - cy) / cam.fy);
        const double cos2 = 1.0 / (1.0 + r2);
        const double vig = 1.0 - cam.vignetting * (1.0 - cos2 * cos2);
        const double k = gain * vig * albedo;
        f.b[i] = static_cast<float>(k * scene_.ambient);
        const double ind = obj.material.indirect;
        if (has_indirect_ && ind > 0.0) f.recv[i] = static_cast<float>(k);

        // Projector: its coordinate, its frame, facing, shadow.
        const V3 pp = proj.ToLocal(p);
        if (!(pp.z > 0.0)) continue;
        const double u = pr.fx * pp.x / pp.z + pcx;
        const double v = pr.fy * pp.y / pp.z + pcy;
        if (!(u >= 0.0 && u <= n_ - 1 && v >= -0.5 && v <= pr.rows - 0.5)) continue;
        truth.column[i] = static_cast<float>(u);
        truth.row[i] = static_cast<float>(v);
        const V3 to_proj = proj.t - p;
        const double dist = Norm(to_proj);
        const V3 lp = to_proj * (1.0 / dist);
        const double cos_cam = -Dot(hit.normal, dir);
        const double cos_proj = Dot(hit.normal, lp);
        if (cos_cam * cos_proj <= 0.0) continue;  // lit from behind: attached shadow
        const V3 side = cos_proj > 0.0 ? hit.normal : -hit.normal;
        const V3 origin = p + side * (1e-7 * (1.0 + Norm(p)));
        if (world.Occluded({origin, proj.t - origin}, 1e-9, 1.0 - 1e-9)) continue;  // cast shadow
        truth.valid[i] = 1;
        f.col[i] = static_cast<float>(std::min(u, n_ - 1.0));
        // Rows -0.5 .. 0 and rows - 1 .. rows - 0.5 see the end rows (as a column beyond N - 1 would).
        f.row[i] = static_cast<float>(std::clamp(v, 0.0, last_row));
        const double irradiance = pr.power * std::abs(cos_proj) / (dist * dist);
        f.a[i] = static_cast<float>(k * irradiance * (1.0 - ind));
        if (has_indirect_) f.src[i] = static_cast<float>(ind * irradiance);
        if (depth_defocus)
          sigma[i] = pr.defocus + pr.defocus_slope * std::abs(1.0 / dist - 1.0 / pr.focus_distance);
      }
  });

  // Defocus levels: one (constant sigma) or up to kMaxLevels spanning the
  // scene's range of sigma, interpolated per pixel.
  f.level_sigma.assign(1, pr.defocus);
  f.num_levels = 1;
  if (depth_defocus) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (double s : sigma)
      if (s >= 0.0) {
        lo = std::min(lo, s);
        hi = std::max(hi, s);
      }
    if (hi > lo + 1e-3) {
      f.num_levels = kMaxLevels;
      f.level_sigma.resize(f.num_levels);
      for (int l = 0; l < f.num_levels; ++l) f.level_sigma[l] = lo + (hi - lo) * l / (f.num_levels - 1);
      f.lvl.assign(m, 0);
      f.lvlw.assign(m, 0.0f);
      for (std::size_t i = 0; i < m; ++i) {
        if (sigma[i] < 0.0) continue;
        const double t = (sigma[i] - lo) / (hi - lo) * (f.num_levels - 1);
        const int l = std::clamp(static_cast<int>(t), 0, f.num_levels - 2);
        f.lvl[i] = static_cast<std::uint8_t>(l);
        f.lvlw[i] = static_cast<float>(std::clamp(t - l, 0.0, 1.0));
      }
    } else if (hi >= lo) {
      f.level_sigma[0] = lo;
    }
  }
}

void Renderer::ProjectorRadiance(std::span<const float> pattern, const StaticFrame& frame, float* out) const {
  const int qmax = (1 << scene_.projector.bits) - 1;
  const int length = static_cast<int>(pattern.size());
  std::vector<float> lin(length);
  for (int c = 0; c < length; ++c) {
    const int q = std::clamp(static_cast<int>(std::lround(pattern[c] * static_cast<float>(qmax))), 0, qmax);
    lin[c] = proj_lut_[q];
  }
  // Defocus blurs the profile alike along columns and rows (a round blur disc).
  const int stride = length + 1;
  for (int l = 0; l < frame.num_levels; ++l) {
    float* row = out + static_cast<std::ptrdiff_t>(l) * stride;
    BlurLine(lin.data(), length, frame.level_sigma[l], row);
    row[length] = row[length - 1];
  }
}

core::Status Renderer::Render(const core::PatternSet& patterns, const CaptureOptions& options,
                              std::uint64_t capture_index, std::vector<CameraImage>* out) {
  auto placed = FrameOf(options.pose);
  if (!placed.ok()) return placed.status();
  const StaticFrame& frame = **placed;
  const bool rows = options.axis == PatternAxis::kRows;
  const int length = rows ? scene_.projector.rows : n_;
  if (patterns.num_columns() != length)
    return core::InvalidArgument("virtual rig: patterns have " + std::to_string(patterns.num_columns()) +
                                 " values; along " + PatternAxisName(options.axis) + " the projector has " +
                                 std::to_string(length));
  // The pixel's coordinate along the pattern: its sub-column, or its sub-row.
  const float* coord = rows ? frame.row.data() : frame.col.data();
  const int k = patterns.num_patterns();
  const int bits = scene_.camera.bits;
  out->resize(k);
  for (CameraImage& img : *out) {
    img.width = w_;
    img.height = h_;
    img.bit_depth = bits;
    img.pixels.resize(static_cast<std::size_t>(w_) * h_);
  }
  const int stride = length + 1;
  radiance_.resize(static_cast<std::size_t>(k) * frame.num_levels * stride);
  for (int p = 0; p < k; ++p)
    ProjectorRadiance(patterns.pattern(p), frame,
                      radiance_.data() + static_cast<std::ptrdiff_t>(p) * frame.num_levels * stride);
  if (!has_indirect_ && scene_.camera.lens_blur <= 0.0) {
    RenderFused(frame, coord, stride, patterns, capture_index, out);
  } else {
    RenderStaged(frame, coord, stride, patterns, capture_index, out);
  }
  return core::Status::Ok();
}

namespace {

// Everything per pixel in one pass (no effect needs the whole frame).
template <bool kNoise, bool kResponse, bool kLevels>
void FusedRows(const cv::Range& range, int w, int h, int levels_stride, int stride, const float* radiance,
               const float* coord, const float* a, const float* b, const std::uint8_t* lvl, const float* lvlw,
               const FinishParams& fp, std::uint64_t seed, std::uint64_t capture, std::vector<CameraImage>* out) {
  const Ziggurat& zig = Ziggurat::Get();
  for (int idx = range.start; idx < range.end; ++idx) {
    const int k = idx / h, y = idx % h;
    FastRng rng(RowSeed(seed, capture, k, y));
    const float* rad = radiance + static_cast<std::ptrdiff_t>(k) * levels_stride;
    const std::size_t base = static_cast<std::size_t>(y) * w;
    float* dst = (*out)[k].pixels.data() + base;
    for (int x = 0; x < w; ++x) {
      const std::size_t i = base + x;
      const float s = Sample<kLevels>(rad, stride, coord[i], kLevels ? lvl[i] : 0, kLevels ? lvlw[i] : 0.0f);
      dst[x] = Finish<kNoise, kResponse>(a[i] * s + b[i], fp, rng, zig);
    }
  }
}

template <bool kNoise, bool kResponse>
void FinishRows(const cv::Range& range, int w, int k, const float* mean, const FinishParams& fp, std::uint64_t seed,
                std::uint64_t capture, float* dst_image) {
  const Ziggurat& zig = Ziggurat::Get();
  for (int y = range.start; y < range.end; ++y) {
    FastRng rng(RowSeed(seed, capture, k, y));
    const std::size_t base = static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) dst_image[base + x] = Finish<kNoise, kResponse>(mean[base + x], fp, rng, zig);
  }
}

template <bool kLevels>
void MeanRows(const cv::Range& range, int w, int stride, const float* rad, const float* coord, const float* a,
              const float* b, const std::uint8_t* lvl, const float* lvlw, const float* src, float* mean, float* srcf) {
  for (int y = range.start; y < range.end; ++y) {
    const std::size_t base = static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      const std::size_t i = base + x;
      const float s = Sample<kLevels>(rad, stride, coord[i], kLevels ? lvl[i] : 0, kLevels ? lvlw[i] : 0.0f);
      mean[i] = a[i] * s + b[i];
      if (srcf) srcf[i] = src[i] * s;
    }
  }
}

}  // namespace

void Renderer::RenderFused(const StaticFrame& frame, const float* coord, int stride, const core::PatternSet& patterns,
                           std::uint64_t capture_index, std::vector<CameraImage>* out) {
  const int k = patterns.num_patterns();
  const FinishParams fp{k0_, k1_, qmax_, 1.0f / qmax_, resp_lut_.data(), exposure_};
  const int levels_stride = frame.num_levels * stride;
  const bool levels = frame.num_levels > 1;
  const float* rad = radiance_.data();
  const std::uint64_t seed = scene_.seed;
  auto body = [&](const cv::Range& r) {
#define SLTUNE_FUSED(N, R, L)                                                                                   \
  FusedRows<N, R, L>(r, w_, h_, levels_stride, stride, rad, coord, frame.a.data(), frame.b.data(),             \
                     frame.lvl.data(), frame.lvlw.data(), fp, seed, capture_index, out)
    if (noise_) {
      if (response_) levels ? SLTUNE_FUSED(true, true, true) : SLTUNE_FUSED(true, true, false);
      else levels ? SLTUNE_FUSED(true, false, true) : SLTUNE_FUSED(true, false, false);
    } else {
      if (response_) levels ? SLTUNE_FUSED(false, true, true) : SLTUNE_FUSED(false, true, false);
      else levels ? SLTUNE_FUSED(false, false, true) : SLTUNE_FUSED(false, false, false);
    }
#undef SLTUNE_FUSED
  };
  const int total = k * h_;
  core::ParallelFor(cv::Range(0, total), body, std::max(1, total / 8));
}

void Renderer::Indirect(const StaticFrame& frame) {
  // Two-sided exponential spread: a causal first-order filter run forwards and
  // backwards along each axis; its kernel (1-a)/(1+a) a^|d| sums to one.
  const IndirectModel& ind = scene_.indirect;
  float* f = srcf_.data();
  if (ind.radius_x > 0.0) {
    const float al = static_cast<float>(std::exp(-1.0 / ind.radius_x)), g = 1.0f - al;
    core::ParallelFor(cv::Range(0, h_), [&](const cv::Range& rows) {
      for (int y = rows.start; y < rows.end; ++y) {
        float* row = f + static_cast<std::size_t>(y) * w_;
        float acc = 0;
        for (int x = 0; x < w_; ++x) row[x] = acc = g * row[x] + al * acc;
        acc = 0;
        for (int x = w_ - 1; x >= 0; --x) row[x] = acc = g * row[x] + al * acc;
      }
    });
  }
  if (ind.radius_y > 0.0) {
    const float al = static_cast<float>(std::exp(-1.0 / ind.radius_y)), g = 1.0f - al;
    constexpr int kBlock = 64;
    const int blocks = (w_ + kBlock - 1) / kBlock;
    core::ParallelFor(cv::Range(0, blocks), [&](const cv::Range& br) {
      float acc[kBlock];
      for (int bi = br.start; bi < br.end; ++bi) {
        const int x0 = bi * kBlock, x1 = std::min(w_, x0 + kBlock), nb = x1 - x0;
        std::fill(acc, acc + nb, 0.0f);
        for (int y = 0; y < h_; ++y) {
          float* row = f + static_cast<std::size_t>(y) * w_ + x0;
          for (int j = 0; j < nb; ++j) row[j] = acc[j] = g * row[j] + al * acc[j];
        }
        std::fill(acc, acc + nb, 0.0f);
        for (int y = h_ - 1; y >= 0; --y) {
          float* row = f + static_cast<std::size_t>(y) * w_ + x0;
          for (int j = 0; j < nb; ++j) row[j] = acc[j] = g * row[j] + al * acc[j];
        }
      }
    });
  }
  core::ParallelFor(cv::Range(0, h_), [&](const cv::Range& rows) {
    const std::size_t end = static_cast<std::size_t>(rows.end) * w_;
    for (std::size_t i = static_cast<std::size_t>(rows.start) * w_; i < end; ++i) mean_[i] += frame.recv[i] * f[i];
  });
}

void Renderer::RenderStaged(const StaticFrame& frame, const float* coord, int stride,
                            const core::PatternSet& patterns, std::uint64_t capture_index,
                            std::vector<CameraImage>* out) {
  const int k = patterns.num_patterns();
  const std::size_t m = static_cast<std::size_t>(w_) * h_;
  mean_.resize(m);
  if (has_indirect_) srcf_.resize(m);
  const FinishParams fp{k0_, k1_, qmax_, 1.0f / qmax_, resp_lut_.data(), exposure_};
  const bool levels = frame.num_levels > 1;
  const int stripes = std::max(1, h_ / 8);
  for (int p = 0; p < k; ++p) {
    const float* rad = radiance_.data() + static_cast<std::ptrdiff_t>(p) * frame.num_levels * stride;
    float* srcf = has_indirect_ ? srcf_.data() : nullptr;
    core::ParallelFor(cv::Range(0, h_), [&](const cv::Range& r) {
      if (levels)
        MeanRows<true>(r, w_, stride, rad, coord, frame.a.data(), frame.b.data(), frame.lvl.data(),
                       frame.lvlw.data(), frame.src.data(), mean_.data(), srcf);
      else
        MeanRows<false>(r, w_, stride, rad, coord, frame.a.data(), frame.b.data(), frame.lvl.data(),
                        frame.lvlw.data(), frame.src.data(), mean_.data(), srcf);
    }, stripes);
    if (has_indirect_) Indirect(frame);
    if (scene_.camera.lens_blur > 0.0) {
      cv::Mat means(h_, w_, CV_32F, mean_.data());
      cv::GaussianBlur(means, means, cv::Size(0, 0), scene_.camera.lens_blur, scene_.camera.lens_blur,
                       cv::BORDER_REFLECT_101);
    }
    float* dst = (*out)[p].pixels.data();
    const std::uint64_t seed = scene_.seed;
    core::ParallelFor(cv::Range(0, h_), [&](const cv::Range& r) {
      if (noise_) {
        if (response_) FinishRows<true, true>(r, w_, p, mean_.data(), fp, seed, capture_index, dst);
        else FinishRows<true, false>(r, w_, p, mean_.data(), fp, seed, capture_index, dst);
      } else {
        if (response_) FinishRows<false, true>(r, w_, p, mean_.data(), fp, seed, capture_index, dst);
        else FinishRows<false, false>(r, w_, p, mean_.data(), fp, seed, capture_index, dst);
      }
    }, stripes);
  }
}

namespace {

// Bilinear sample of `m` (rows x columns, CV_32F) at sub-column u, sub-row v.
inline float Bilinear(const cv::Mat& m, float u, float v) {
  const int x0 = std::clamp(static_cast<int>(u), 0, m.cols - 1), y0 = std::clamp(static_cast<int>(v), 0, m.rows - 1);
  const int x1 = std::min(x0 + 1, m.cols - 1), y1 = std::min(y0 + 1, m.rows - 1);
  const float wx = std::clamp(u - static_cast<float>(x0), 0.0f, 1.0f);
  const float wy = std::clamp(v - static_cast<float>(y0), 0.0f, 1.0f);
  const float* r0 = m.ptr<float>(y0);
  const float* r1 = m.ptr<float>(y1);
  const float top = r0[x0] + wx * (r0[x1] - r0[x0]);
  const float bottom = r1[x0] + wx * (r1[x1] - r1[x0]);
  return top + wy * (bottom - top);
}

}  // namespace

core::Status Renderer::RenderImage(std::span<const float> frame, std::uint64_t capture_index, CameraImage* out) {
  const StaticFrame& f = base_;
  const int cols = n_, rows = scene_.projector.rows;
  if (frame.size() != static_cast<std::size_t>(cols) * static_cast<std::size_t>(rows))
    return core::InvalidArgument("virtual rig: a projector frame has " + std::to_string(frame.size()) +
                                 " values; the projector has " + std::to_string(cols) + " x " + std::to_string(rows));
  // The projector's radiance of each pixel, then defocus: a round Gaussian of
  // each level's sigma, zero beyond the frame (as BlurLine does along one axis).
  const int qmax = (1 << scene_.projector.bits) - 1;
  cv::Mat lin(rows, cols, CV_32F);
  for (int y = 0; y < rows; ++y) {
    float* dst = lin.ptr<float>(y);
    for (int x = 0; x < cols; ++x) {
      const float v = frame[static_cast<std::size_t>(y) * cols + x];
      dst[x] = proj_lut_[static_cast<std::size_t>(std::clamp(static_cast<int>(std::lround(v * static_cast<float>(qmax))), 0, qmax))];
    }
  }
  std::vector<cv::Mat> levels(static_cast<std::size_t>(f.num_levels));
  for (int l = 0; l < f.num_levels; ++l) {
    const double sigma = f.level_sigma[static_cast<std::size_t>(l)];
    if (sigma < 0.05) {
      levels[static_cast<std::size_t>(l)] = lin;
    } else {
      cv::GaussianBlur(lin, levels[static_cast<std::size_t>(l)], cv::Size(0, 0), sigma, sigma, cv::BORDER_CONSTANT);
    }
  }
  const std::size_t m = static_cast<std::size_t>(w_) * h_;
  mean_.resize(m);
  if (has_indirect_) srcf_.resize(m);
  const bool multi = f.num_levels > 1;
  core::ParallelFor(cv::Range(0, h_), [&](const cv::Range& r) {
    for (int y = r.start; y < r.end; ++y)
      for (int x = 0; x < w_; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * w_ + x;
        float s = Bilinear(levels[multi ? f.lvl[i] : 0], f.col[i], f.row[i]);
        if (multi) s += f.lvlw[i] * (Bilinear(levels[static_cast<std::size_t>(f.lvl[i]) + 1], f.col[i], f.row[i]) - s);
        mean_[i] = f.a[i] * s + f.b[i];
        if (has_indirect_) srcf_[i] = f.src[i] * s;
      }
  });
  if (has_indirect_) Indirect(f);
  if (scene_.camera.lens_blur > 0.0) {
    cv::Mat means(h_, w_, CV_32F, mean_.data());
    cv::GaussianBlur(means, means, cv::Size(0, 0), scene_.camera.lens_blur, scene_.camera.lens_blur,
                     cv::BORDER_REFLECT_101);
  }
  out->width = w_;
  out->height = h_;
  out->bit_depth = scene_.camera.bits;
  out->pixels.resize(m);
  const FinishParams fp{k0_, k1_, qmax_, 1.0f / qmax_, resp_lut_.data(), exposure_};
  const std::uint64_t seed = scene_.seed;
  float* dst = out->pixels.data();
  core::ParallelFor(cv::Range(0, h_), [&](const cv::Range& r) {
    if (noise_) {
      if (response_) FinishRows<true, true>(r, w_, 0, mean_.data(), fp, seed, capture_index, dst);
      else FinishRows<true, false>(r, w_, 0, mean_.data(), fp, seed, capture_index, dst);
    } else {
      if (response_) FinishRows<false, true>(r, w_, 0, mean_.data(), fp, seed, capture_index, dst);
      else FinishRows<false, false>(r, w_, 0, mean_.data(), fp, seed, capture_index, dst);
    }
  });
  return core::Status::Ok();
}

}  // namespace sltune::devices::sim::internal
