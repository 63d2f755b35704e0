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

double AlbedoAt(const Texture& t, V3 p, std::uint64_t seed) {
  switch (t.kind) {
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
};

// Noise, saturation, response, quantisation of one pixel's mean value.
template <bool kNoise, bool kResponse>
inline float Finish(float m, const FinishParams& fp, FastRng& rng, const Ziggurat& zig) {
  if constexpr (kNoise) m += std::sqrt(m * fp.k1 + fp.k0) * zig.Normal(rng);
  m = std::min(std::max(m, 0.0f), 1.0f);
  if constexpr (kResponse) {
    const float t = m * kRespSize;
    const int i = std::min(static_cast<int>(t), kRespSize - 1);
    m = fp.resp[i] + (t - static_cast<float>(i)) * (fp.resp[i + 1] - fp.resp[i]);
  }
  return static_cast<float>(static_cast<int>(m * fp.qmax + 0.5f)) * fp.inv_qmax;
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
  r->BuildLuts();
  r->BuildStatic(*world);
  return r;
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

void Renderer::BuildStatic(const World& world) {
  const CameraModel& cam = scene_.camera;
  const ProjectorModel& pr = scene_.projector;
  const std::size_t m = static_cast<std::size_t>(w_) * h_;
  const double cx = cam.cx.value_or(0.5 * (w_ - 1)), cy = cam.cy.value_or(0.5 * (h_ - 1));
  const double pcx = pr.cx.value_or(0.5 * (n_ - 1)), pcy = pr.cy.value_or(0.5 * (pr.rows - 1));
  const Pose proj{RotationFromDegrees(pr.rotation_deg), V3(pr.position)};

  truth_.width = w_;
  truth_.height = h_;
  truth_.column.assign(m, kNaN);
  truth_.valid.assign(m, 0);
  truth_.depth.assign(m, kNaN);
  col_.assign(m, 0.0f);
  a_.assign(m, 0.0f);
  b_.assign(m, 0.0f);
  for (const Object& o : scene_.objects) has_indirect_ |= o.material.indirect > 0.0;
  if (has_indirect_) {
    src_.assign(m, 0.0f);
    recv_.assign(m, 0.0f);
  }
  const bool depth_defocus = pr.defocus_slope > 0.0;
  std::vector<double> sigma(depth_defocus ? m : 0, -1.0);

  std::vector<std::uint64_t> tex_seed(scene_.objects.size());
  for (std::size_t i = 0; i < tex_seed.size(); ++i) {
    const std::uint64_t s = scene_.objects[i].material.albedo.seed;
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
        truth_.depth[i] = static_cast<float>(p.z);
        const Object& obj = scene_.objects[hit.object];
        const double albedo = std::clamp(
            AlbedoAt(obj.material.albedo, world.object_poses[hit.object].ToLocal(p), tex_seed[hit.object]), 0.0, 1.0);
        const double r2 = ((x - cx) / cam.fx) * ((x - cx) / cam.fx) + ((y - cy) / cam.fy) * ((y - cy) / cam.fy);
        const double cos2 = 1.0 / (1.0 + r2);
        const double vig = 1.0 - cam.vignetting * (1.0 - cos2 * cos2);
        const double k = gain * vig * albedo;
        b_[i] = static_cast<float>(k * scene_.ambient);
        const double ind = obj.material.indirect;
        if (has_indirect_ && ind > 0.0) recv_[i] = static_cast<float>(k);

        // Projector: its coordinate, its frame, facing, shadow.
        const V3 pp = proj.ToLocal(p);
        if (!(pp.z > 0.0)) continue;
        const double u = pr.fx * pp.x / pp.z + pcx;
        const double v = pr.fy * pp.y / pp.z + pcy;
        if (!(u >= 0.0 && u <= n_ - 1 && v >= -0.5 && v <= pr.rows - 0.5)) continue;
        truth_.column[i] = static_cast<float>(u);
        const V3 to_proj = proj.t - p;
        const double dist = Norm(to_proj);
        const V3 lp = to_proj * (1.0 / dist);
        const double cos_cam = -Dot(hit.normal, dir);
        const double cos_proj = Dot(hit.normal, lp);
        if (cos_cam * cos_proj <= 0.0) continue;  // lit from behind: attached shadow
        const V3 side = cos_proj > 0.0 ? hit.normal : -hit.normal;
        const V3 origin = p + side * (1e-7 * (1.0 + Norm(p)));
        if (world.Occluded({origin, proj.t - origin}, 1e-9, 1.0 - 1e-9)) continue;  // cast shadow
        truth_.valid[i] = 1;
        col_[i] = static_cast<float>(std::min(u, n_ - 1.0));
        const double irradiance = pr.power * std::abs(cos_proj) / (dist * dist);
        a_[i] = static_cast<float>(k * irradiance * (1.0 - ind));
        if (has_indirect_) src_[i] = static_cast<float>(ind * irradiance);
        if (depth_defocus)
          sigma[i] = pr.defocus + pr.defocus_slope * std::abs(1.0 / dist - 1.0 / pr.focus_distance);
      }
  });

  // Defocus levels: one (constant sigma) or up to kMaxLevels spanning the
  // scene's range of sigma, interpolated per pixel.
  level_sigma_.assign(1, pr.defocus);
  num_levels_ = 1;
  if (depth_defocus) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (double s : sigma)
      if (s >= 0.0) {
        lo = std::min(lo, s);
        hi = std::max(hi, s);
      }
    if (hi > lo + 1e-3) {
      num_levels_ = kMaxLevels;
      level_sigma_.resize(num_levels_);
      for (int l = 0; l < num_levels_; ++l) level_sigma_[l] = lo + (hi - lo) * l / (num_levels_ - 1);
      lvl_.assign(m, 0);
      lvlw_.assign(m, 0.0f);
      for (std::size_t i = 0; i < m; ++i) {
        if (sigma[i] < 0.0) continue;
        const double t = (sigma[i] - lo) / (hi - lo) * (num_levels_ - 1);
        const int l = std::clamp(static_cast<int>(t), 0, num_levels_ - 2);
        lvl_[i] = static_cast<std::uint8_t>(l);
        lvlw_[i] = static_cast<float>(std::clamp(t - l, 0.0, 1.0));
      }
    } else if (hi >= lo) {
      level_sigma_[0] = lo;
    }
  }
}

void Renderer::ProjectorRadiance(std::span<const float> pattern, float* out) const {
  const int qmax = (1 << scene_.projector.bits) - 1;
  std::vector<float> lin(n_);
  for (int c = 0; c < n_; ++c) {
    const int q = std::clamp(static_cast<int>(std::lround(pattern[c] * static_cast<float>(qmax))), 0, qmax);
    lin[c] = proj_lut_[q];
  }
  const int stride = n_ + 1;
  for (int l = 0; l < num_levels_; ++l) {
    float* row = out + static_cast<std::ptrdiff_t>(l) * stride;
    BlurLine(lin.data(), n_, level_sigma_[l], row);
    row[n_] = row[n_ - 1];
  }
}

void Renderer::Render(const core::PatternSet& patterns, std::uint64_t capture_index, std::vector<CameraImage>* out) {
  const int k = patterns.num_patterns();
  const int bits = scene_.camera.bits;
  out->resize(k);
  for (CameraImage& img : *out) {
    img.width = w_;
    img.height = h_;
    img.bit_depth = bits;
    img.pixels.resize(static_cast<std::size_t>(w_) * h_);
  }
  const int stride = n_ + 1;
  radiance_.resize(static_cast<std::size_t>(k) * num_levels_ * stride);
  for (int p = 0; p < k; ++p)
    ProjectorRadiance(patterns.pattern(p), radiance_.data() + static_cast<std::ptrdiff_t>(p) * num_levels_ * stride);
  if (!has_indirect_ && scene_.camera.lens_blur <= 0.0) {
    RenderFused(patterns, capture_index, out);
  } else {
    RenderStaged(patterns, capture_index, out);
  }
}

namespace {

// Everything per pixel in one pass (no effect needs the whole frame).
template <bool kNoise, bool kResponse, bool kLevels>
void FusedRows(const cv::Range& range, int w, int h, int levels_stride, int stride, const float* radiance,
               const float* col, const float* a, const float* b, const std::uint8_t* lvl, const float* lvlw,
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
      const float s = Sample<kLevels>(rad, stride, col[i], kLevels ? lvl[i] : 0, kLevels ? lvlw[i] : 0.0f);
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
void MeanRows(const cv::Range& range, int w, int stride, const float* rad, const float* col, const float* a,
              const float* b, const std::uint8_t* lvl, const float* lvlw, const float* src, float* mean, float* srcf) {
  for (int y = range.start; y < range.end; ++y) {
    const std::size_t base = static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      const std::size_t i = base + x;
      const float s = Sample<kLevels>(rad, stride, col[i], kLevels ? lvl[i] : 0, kLevels ? lvlw[i] : 0.0f);
      mean[i] = a[i] * s + b[i];
      if (srcf) srcf[i] = src[i] * s;
    }
  }
}

}  // namespace

void Renderer::RenderFused(const core::PatternSet& patterns, std::uint64_t capture_index,
                           std::vector<CameraImage>* out) {
  const int k = patterns.num_patterns();
  const FinishParams fp{k0_, k1_, qmax_, 1.0f / qmax_, resp_lut_.data()};
  const int stride = n_ + 1, levels_stride = num_levels_ * stride;
  const bool levels = num_levels_ > 1;
  const float* rad = radiance_.data();
  const std::uint64_t seed = scene_.seed;
  auto body = [&](const cv::Range& r) {
#define SLTUNE_FUSED(N, R, L)                                                                                   \
  FusedRows<N, R, L>(r, w_, h_, levels_stride, stride, rad, col_.data(), a_.data(), b_.data(), lvl_.data(),    \
                     lvlw_.data(), fp, seed, capture_index, out)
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

void Renderer::Indirect() {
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
    for (std::size_t i = static_cast<std::size_t>(rows.start) * w_; i < end; ++i) mean_[i] += recv_[i] * f[i];
  });
}

void Renderer::RenderStaged(const core::PatternSet& patterns, std::uint64_t capture_index,
                            std::vector<CameraImage>* out) {
  const int k = patterns.num_patterns();
  const std::size_t m = static_cast<std::size_t>(w_) * h_;
  mean_.resize(m);
  if (has_indirect_) srcf_.resize(m);
  const FinishParams fp{k0_, k1_, qmax_, 1.0f / qmax_, resp_lut_.data()};
  const int stride = n_ + 1;
  const bool levels = num_levels_ > 1;
  const int stripes = std::max(1, h_ / 8);
  for (int p = 0; p < k; ++p) {
    const float* rad = radiance_.data() + static_cast<std::ptrdiff_t>(p) * num_levels_ * stride;
    float* srcf = has_indirect_ ? srcf_.data() : nullptr;
    core::ParallelFor(cv::Range(0, h_), [&](const cv::Range& r) {
      if (levels)
        MeanRows<true>(r, w_, stride, rad, col_.data(), a_.data(), b_.data(), lvl_.data(), lvlw_.data(),
                       src_.data(), mean_.data(), srcf);
      else
        MeanRows<false>(r, w_, stride, rad, col_.data(), a_.data(), b_.data(), lvl_.data(), lvlw_.data(),
                        src_.data(), mean_.data(), srcf);
    }, stripes);
    if (has_indirect_) Indirect();
    if (scene_.camera.lens_blur > 0.0) {
      cv::Mat frame(h_, w_, CV_32F, mean_.data());
      cv::GaussianBlur(frame, frame, cv::Size(0, 0), scene_.camera.lens_blur, scene_.camera.lens_blur,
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

}  // namespace sltune::devices::sim::internal
