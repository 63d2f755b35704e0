// The virtual rig (issue 3, section 2): geometry against analytic projections,
// shadows, every optional effect (identity when off, the expected change when
// on), the noise model, determinism, scene files, meshes through assimp, the
// presets and the rig factory.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numeric>
#include <set>
#include <string>

#include <unistd.h>

#include <opencv2/core.hpp>

#include "sltune/devices/backends.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/virtual_rig.h"
#include "sltune/testing/files.h"
#include "sltune/testing/temp_dir.h"

namespace sltune::devices::sim {
namespace {

namespace fs = std::filesystem;
using core::PatternSet;
using core::StatusCode;

constexpr int kW = 160, kH = 120, kN = 256;

// A small, noiseless, linear rig looking at a fronto-parallel plane at 1 m;
// the projector is translated (no rotation) so columns follow analytically.
Scene PlaneScene(double z = 1.0) {
  Scene s;
  s.name = "test plane";
  s.seed = 11;
  s.camera.width = kW;
  s.camera.height = kH;
  s.camera.fx = s.camera.fy = 150.0;
  s.camera.bits = 16;
  s.projector.columns = kN;
  s.projector.rows = 192;
  s.projector.fx = s.projector.fy = 212.5;
  s.projector.position = {0.1, 0.0, 0.0};
  s.projector.rotation_deg = {0.0, 0.0, 0.0};
  s.projector.cx = 0.5 * (kN - 1) + 21.25;  // shifts the frame so the translated projector covers the view
  s.projector.bits = 16;
  s.projector.power = 0.8;
  Object plane;
  plane.kind = Object::Kind::kPlane;
  plane.center = {0.0, 0.0, z};
  plane.material.albedo.kind = Texture::Kind::kRandom;
  plane.material.albedo.low = 0.4;
  plane.material.albedo.high = 0.9;
  plane.material.albedo.cell = 0.01;
  s.objects.push_back(plane);
  return s;
}

std::unique_ptr<Rig> MakeRig(const Scene& scene) {
  auto rig = CreateVirtualRig(scene, "sim:test");
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  if (!rig.ok()) return nullptr;
  EXPECT_TRUE((*rig)->Acquire("test").ok());
  return std::move(*rig);
}

std::vector<CameraImage> Shoot(Rig& rig, const PatternSet& pats) {
  auto r = rig.Capture("test", pats);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? std::move(*r) : std::vector<CameraImage>{};
}

std::vector<CameraImage> Render(const Scene& scene, const PatternSet& pats) {
  auto rig = MakeRig(scene);
  if (!rig) return {};
  return Shoot(*rig, pats);
}

SimTruth Truth(const Rig& rig) {
  auto t = TruthOf(rig);
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  return t.ok() ? *t : SimTruth{};
}

// Patterns used by the effect tests: white, ramp, square wave (period 16), black, grey 0.5.
PatternSet TestPatterns(int n = kN) {
  PatternSet p(5, n, 0.0f);
  for (int c = 0; c < n; ++c) {
    p.at(0, c) = 1.0f;
    p.at(1, c) = static_cast<float>(c) / (n - 1);
    p.at(2, c) = (c / 8) % 2 ? 1.0f : 0.0f;
    p.at(3, c) = 0.0f;
    p.at(4, c) = 0.5f;
  }
  return p;
}

double Analytic(const Scene& s, int x, double z) {
  const double cx = 0.5 * (s.camera.width - 1);
  const double X = (x - cx) / s.camera.fx * z;
  const double pcx = s.projector.cx.value_or(0.5 * (s.projector.columns - 1));
  return s.projector.fx * (X - s.projector.position[0]) / z + pcx;
}

using sltune::testing::WriteText;

// ---------------------------------------------------------------- geometry

TEST(SimGeometry, FrontoParallelPlaneMatchesAnalyticProjection) {
  for (double z : {0.7, 1.0, 1.6}) {
    const Scene s = PlaneScene(z);
    auto rig = MakeRig(s);
    ASSERT_TRUE(rig);
    const SimTruth t = Truth(*rig);
    ASSERT_EQ(t.width, kW);
    ASSERT_EQ(t.height, kH);
    int checked = 0;
    double worst = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * kW + x;
        EXPECT_NEAR(t.depth[i], z, 1e-6);
        const double u = Analytic(s, x, z);
        if (u < 0.0 || u > kN - 1) {
          EXPECT_TRUE(std::isnan(t.column[i]));
          EXPECT_EQ(t.valid[i], 0);
          continue;
        }
        ASSERT_EQ(t.valid[i], 1) << x << "," << y;
        worst = std::max(worst, std::abs(t.column[i] - u));
        ++checked;
      }
    EXPECT_LT(worst, 1e-3) << "z = " << z;
    EXPECT_GT(checked, kW * kH / 2);
  }
}

TEST(SimGeometry, RotatedProjectorMatchesAnalyticProjection) {
  Scene s = PlaneScene(1.2);
  s.projector.position = {0.15, 0.03, -0.02};
  s.projector.rotation_deg = {0.0, -7.0, 0.0};  // R = Ry(-7 deg): projector-to-camera
  s.projector.cx.reset();
  s.camera.cx = 81.0;
  s.camera.cy = 57.5;
  auto rig = MakeRig(s);
  ASSERT_TRUE(rig);
  const SimTruth t = Truth(*rig);
  const double th = -7.0 * M_PI / 180.0, c = std::cos(th), sn = std::sin(th);
  int checked = 0;
  for (int y = 0; y < kH; y += 3)
    for (int x = 0; x < kW; x += 3) {
      const double z = 1.2, X = (x - 81.0) / 150.0 * z, Y = (y - 57.5) / 150.0 * z;
      const double vx = X - 0.15, vy = Y - 0.03, vz = z + 0.02;
      // R^T v for R = Ry: (c vx - s vz, vy, s vx + c vz)
      const double px = c * vx - sn * vz, pz = sn * vx + c * vz;
      (void)vy;
      const double u = 212.5 * px / pz + 0.5 * (kN - 1);
      const std::size_t i = static_cast<std::size_t>(y) * kW + x;
      if (u < 0.5 || u > kN - 1.5) continue;
      ASSERT_EQ(t.valid[i], 1);
      EXPECT_NEAR(t.column[i], u, 1e-3);
      ++checked;
    }
  EXPECT_GT(checked, 500);
}

TEST(SimGeometry, PixelValueIsThePatternAtTheSubColumn) {
  // Linear, noiseless, 16-bit: ramp / white = u / (N - 1) at every lit pixel.
  const Scene s = PlaneScene(1.0);
  auto rig = MakeRig(s);
  ASSERT_TRUE(rig);
  const SimTruth t = Truth(*rig);
  const auto img = Shoot(*rig, TestPatterns());
  ASSERT_EQ(img.size(), 5u);
  double worst = 0;
  for (std::size_t i = 0; i < t.valid.size(); ++i) {
    if (!t.valid[i]) continue;
    const double u = img[1].pixels[i] / img[0].pixels[i] * (kN - 1);
    worst = std::max(worst, std::abs(u - t.column[i]));
  }
  EXPECT_LT(worst, 0.02);
}

TEST(SimGeometry, ShadowsReceiveAmbientOnlyAndAreInvalid) {
  Scene s = PlaneScene(1.2);
  s.ambient = 0.15;
  s.projector.black_level = 0.05;  // a black frame still emits light: shadows must not get it
  Object box;
  box.kind = Object::Kind::kBox;
  box.center = {-0.05, 0.0, 0.8};
  box.size = {0.15, 0.3, 0.1};
  box.material.albedo.value = 0.6;
  s.objects.push_back(box);
  auto rig = MakeRig(s);
  ASSERT_TRUE(rig);
  const SimTruth t = Truth(*rig);
  const auto img = Shoot(*rig, TestPatterns());
  ASSERT_EQ(img.size(), 5u);
  int shadow = 0, lit = 0;
  for (std::size_t i = 0; i < t.valid.size(); ++i) {
    if (std::isnan(t.depth[i])) continue;
    if (!t.valid[i]) {
      ++shadow;
      // White, ramp, stripes and black frames all give the same ambient-only value.
      for (int k = 1; k < 5; ++k) ASSERT_EQ(img[k].pixels[i], img[0].pixels[i]) << i;
      EXPECT_GT(img[0].pixels[i], 0.0f);
    } else {
      ++lit;
      EXPECT_GT(img[0].pixels[i], img[3].pixels[i]);
    }
  }
  EXPECT_GT(shadow, 300);  // the box casts a shadow on the plane to its left
  EXPECT_GT(lit, 10000);
  // A shadow pixel on the plane keeps its geometric column (finite) while
  // being invalid; its value is exactly exposure * gain * albedo * ambient.
  const Scene flat = PlaneScene(1.2);
  auto flat_rig = MakeRig([&] {
    Scene f = flat;
    f.ambient = 0.15;
    f.projector.power = 0.0;
    return f;
  }());
  ASSERT_TRUE(flat_rig);
  const auto ambient_only = Shoot(*flat_rig, TestPatterns());
  int on_plane = 0;
  for (std::size_t i = 0; i < t.valid.size(); ++i)
    if (!t.valid[i] && std::abs(t.depth[i] - 1.2f) < 1e-5f) {
      EXPECT_EQ(img[0].pixels[i], ambient_only[0].pixels[i]);
      on_plane += !std::isnan(t.column[i]);  // inside the projector's frame: a cast shadow
    }
  EXPECT_GT(on_plane, 300);
}

// ---------------------------------------------------------------- effects

struct Effect {
  const char* name;
  std::function<void(Scene&)> off;  // sets the effect's identity value explicitly
  std::function<void(Scene&)> on;
  // Checks the change, given the images without (base) and with the effect.
  std::function<void(const std::vector<CameraImage>& base, const std::vector<CameraImage>& with, const SimTruth&)> check;
};

double MeanOf(const CameraImage& img, const SimTruth& t) {
  double s = 0;
  int n = 0;
  for (std::size_t i = 0; i < img.pixels.size(); ++i)
    if (t.valid[i]) s += img.pixels[i], ++n;
  return n ? s / n : 0;
}

// Fraction of valid pixels whose stripe-pattern value is strictly between 10% and 90% of white.
double Intermediate(const std::vector<CameraImage>& img, const SimTruth& t) {
  int n = 0, mid = 0;
  for (std::size_t i = 0; i < t.valid.size(); ++i) {
    if (!t.valid[i] || img[0].pixels[i] <= 0) continue;
    const double r = img[2].pixels[i] / img[0].pixels[i];
    ++n;
    mid += (r > 0.1 && r < 0.9);
  }
  return n ? static_cast<double>(mid) / n : 0;
}

TEST(SimEffects, EachEffectChangesTheImageOnlyWhenSwitchedOn) {
  const PatternSet pats = TestPatterns();
  const Scene base_scene = PlaneScene(1.0);
  auto base_rig = MakeRig(base_scene);
  ASSERT_TRUE(base_rig);
  const SimTruth truth = Truth(*base_rig);
  const auto base = Shoot(*base_rig, pats);
  ASSERT_EQ(base.size(), 5u);

  const std::vector<Effect> effects = {
      {"projector black level", [](Scene& s) { s.projector.black_level = 0.0; },
       [](Scene& s) { s.projector.black_level = 0.2; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         for (std::size_t i = 0; i < t.valid.size(); ++i) {
           if (!t.valid[i]) continue;
           ASSERT_EQ(b[3].pixels[i], 0.0f);
           ASSERT_NEAR(w[3].pixels[i] / w[0].pixels[i], 0.2, 2e-3);  // contrast 5:1
           ASSERT_NEAR(w[0].pixels[i], b[0].pixels[i], 2e-5);        // white unchanged
         }
       }},
      {"projector gamma", [](Scene& s) { s.projector.gamma = 1.0; }, [](Scene& s) { s.projector.gamma = 2.2; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         const double q = std::round(0.5 * 65535) / 65535;
         for (std::size_t i = 0; i < t.valid.size(); ++i) {
           if (!t.valid[i]) continue;
           ASSERT_NEAR(b[4].pixels[i] / b[0].pixels[i], q, 2e-3);
           ASSERT_NEAR(w[4].pixels[i] / w[0].pixels[i], std::pow(q, 2.2), 2e-3);
         }
       }},
      {"projector input quantisation", [](Scene& s) { s.projector.bits = 16; }, [](Scene& s) { s.projector.bits = 3; },
       [](const auto&, const auto& w, const SimTruth& t) {
         // 3 bits: the ramp takes 8 values relative to white.
         std::set<int> levels;
         for (std::size_t i = 0; i < t.valid.size(); ++i)
           if (t.valid[i] && w[0].pixels[i] > 0.05f) {
             const double r = w[1].pixels[i] / w[0].pixels[i] * 7.0;
             // Interpolation between columns mixes two neighbouring levels only at the steps.
             if (std::abs(r - std::round(r)) < 0.01) levels.insert(static_cast<int>(std::lround(r)));
           }
         EXPECT_EQ(levels.size(), 8u);
       }},
      {"projector defocus", [](Scene& s) { s.projector.defocus = 0.0; }, [](Scene& s) { s.projector.defocus = 3.0; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         EXPECT_LT(Intermediate(b, t), 0.25);
         EXPECT_GT(Intermediate(w, t), 0.6);
         EXPECT_NEAR(MeanOf(w[0], t) / MeanOf(b[0], t), 1.0, 2e-3);  // a blurred white frame is white
       }},
      {"camera exposure", [](Scene& s) { s.camera.exposure = 1.0; }, [](Scene& s) { s.camera.exposure = 0.5; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         for (std::size_t i = 0; i < t.valid.size(); ++i)
           if (t.valid[i]) {
             ASSERT_NEAR(w[0].pixels[i], 0.5 * b[0].pixels[i], 2e-5);
           }
       }},
      {"camera gain", [](Scene& s) { s.camera.gain = 1.0; }, [](Scene& s) { s.camera.gain = 1.5; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         for (std::size_t i = 0; i < t.valid.size(); ++i)
           if (t.valid[i]) {
             ASSERT_NEAR(w[1].pixels[i], std::min(1.0, 1.5 * b[1].pixels[i]), 2e-5);
           }
       }},
      {"camera response", [](Scene& s) { s.camera.gamma = 1.0; }, [](Scene& s) { s.camera.gamma = 2.2; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         for (std::size_t i = 0; i < t.valid.size(); ++i)
           if (t.valid[i] && b[1].pixels[i] > 0.01f) {
             ASSERT_NEAR(w[1].pixels[i], std::pow(b[1].pixels[i], 1.0 / 2.2), 1e-3);
           }
       }},
      {"saturation", [](Scene& s) { s.camera.exposure = 1.0; }, [](Scene& s) { s.camera.exposure = 4.0; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         int sat = 0, n = 0;
         for (std::size_t i = 0; i < t.valid.size(); ++i) {
           if (!t.valid[i]) continue;
           ++n;
           ASSERT_LT(b[0].pixels[i], 1.0f);
           ASSERT_LE(w[0].pixels[i], 1.0f);
           sat += w[0].pixels[i] == 1.0f;
           if (4.0 * b[0].pixels[i] < 0.99) {
             ASSERT_NEAR(w[0].pixels[i], 4.0 * b[0].pixels[i], 1e-4);
           }
         }
         EXPECT_GT(sat, n / 2);
       }},
      {"camera quantisation", [](Scene& s) { s.camera.bits = 16; }, [](Scene& s) { s.camera.bits = 4; },
       [](const auto&, const auto& w, const SimTruth&) {
         std::set<float> levels(w[1].pixels.begin(), w[1].pixels.end());
         EXPECT_LE(levels.size(), 16u);
         EXPECT_GE(levels.size(), 8u);  // the ramp image reaches about 0.7 of full scale
         for (float v : levels) EXPECT_NEAR(v * 15.0f, std::round(v * 15.0f), 1e-4);
         EXPECT_EQ(w[1].bit_depth, 4);
       }},
      {"vignetting", [](Scene& s) { s.camera.vignetting = 0.0; }, [](Scene& s) { s.camera.vignetting = 0.8; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         for (int y : {0, kH / 2, kH - 1})
           for (int x : {0, kW / 2, kW - 1}) {
             const std::size_t i = static_cast<std::size_t>(y) * kW + x;
             if (!t.valid[i]) continue;
             const double dx = (x - 0.5 * (kW - 1)) / 150.0, dy = (y - 0.5 * (kH - 1)) / 150.0;
             const double c2 = 1.0 / (1.0 + dx * dx + dy * dy);
             EXPECT_NEAR(w[0].pixels[i] / b[0].pixels[i], 1.0 - 0.8 * (1.0 - c2 * c2), 1e-3) << x << "," << y;
           }
       }},
      {"lens blur", [](Scene& s) { s.camera.lens_blur = 0.0; }, [](Scene& s) { s.camera.lens_blur = 2.0; },
       [](const auto& b, const auto& w, const SimTruth&) {
         // Blur removes pixel-to-pixel contrast of the random albedo.
         auto roughness = [](const CameraImage& img) {
           double s = 0;
           for (int y = 10; y < kH - 10; ++y)
             for (int x = 10; x < kW - 11; ++x) {
               const std::size_t i = static_cast<std::size_t>(y) * kW + x;
               s += std::abs(img.pixels[i + 1] - img.pixels[i]);
             }
           return s;
         };
         EXPECT_LT(roughness(w[0]), 0.5 * roughness(b[0]));
       }},
      {"texture samples", [](Scene& s) { s.camera.texture_samples = 1; }, [](Scene& s) { s.camera.texture_samples = 4; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         // The albedo averaged over each pixel's area: less pixel-to-pixel
         // contrast, the same mean level.
         auto roughness = [](const CameraImage& img) {
           double s = 0;
           for (int y = 10; y < kH - 10; ++y)
             for (int x = 10; x < kW - 11; ++x) {
               const std::size_t i = static_cast<std::size_t>(y) * kW + x;
               s += std::abs(img.pixels[i + 1] - img.pixels[i]);
             }
           return s;
         };
         EXPECT_LT(roughness(w[0]), 0.9 * roughness(b[0]));
         double mb = 0, mw = 0;
         for (std::size_t i = 0; i < t.valid.size(); ++i) mb += b[0].pixels[i], mw += w[0].pixels[i];
         EXPECT_NEAR(mw / mb, 1.0, 0.02);
       }},
      {"indirect light", [](Scene& s) { s.objects[0].material.indirect = 0.0; },
       [](Scene& s) { s.objects[0].material.indirect = 0.5; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         // Dark stripes receive light scattered from the bright ones.
         int dark = 0, filled = 0;
         for (std::size_t i = 0; i < t.valid.size(); ++i) {
           if (!t.valid[i] || b[2].pixels[i] != 0.0f) continue;
           ++dark;
           filled += w[2].pixels[i] > 0.1f * w[0].pixels[i];
         }
         EXPECT_GT(dark, 1000);
         EXPECT_GT(filled, dark * 9 / 10);
         // Energy is roughly conserved away from the borders.
         const std::size_t c = static_cast<std::size_t>(kH / 2) * kW + kW / 2;
         EXPECT_NEAR(w[0].pixels[c] / b[0].pixels[c], 1.0, 0.15);
       }},
      {"noise", [](Scene& s) { s.camera.shot_noise = false; s.camera.read_noise = 0.0; },
       [](Scene& s) { s.camera.shot_noise = true; s.camera.read_noise = 3.0; },
       [](const auto& b, const auto& w, const SimTruth& t) {
         int differ = 0, n = 0;
         for (std::size_t i = 0; i < t.valid.size(); ++i)
           if (t.valid[i]) ++n, differ += w[0].pixels[i] != b[0].pixels[i];
         EXPECT_GT(differ, n * 9 / 10);
         EXPECT_NEAR(MeanOf(w[0], t), MeanOf(b[0], t), 1e-3);
       }},
  };

  for (const Effect& e : effects) {
    SCOPED_TRACE(e.name);
    Scene off = base_scene, on = base_scene;
    e.off(off);
    e.on(on);
    const auto img_off = Render(off, pats);
    const auto img_on = Render(on, pats);
    ASSERT_EQ(img_off.size(), 5u);
    ASSERT_EQ(img_on.size(), 5u);
    for (int k = 0; k < 5; ++k) EXPECT_EQ(img_off[k].pixels, base[k].pixels) << "off must equal the default, image " << k;
    bool changed = false;
    for (int k = 0; k < 5; ++k) changed |= img_on[k].pixels != base[k].pixels;
    EXPECT_TRUE(changed);
    e.check(base, img_on, truth);
  }
}

TEST(SimEffects, DepthDependentDefocusBlursOutOfFocusDepthsOnly) {
  // Two half planes, near (0.7 m) and far (1.4 m); focus on the near one.
  Scene s = PlaneScene(0.7);
  s.objects[0].size = {0.15, 1.0};
  s.objects[0].center = {-0.1, 0.0, 0.7};
  Object far = s.objects[0];
  far.size = {1.0, 2.0};
  far.center = {0.45, 0.0, 1.4};
  s.objects.push_back(far);
  s.projector.cx.reset();
  const PatternSet pats = TestPatterns();
  auto plain = MakeRig(s);
  ASSERT_TRUE(plain);
  const SimTruth t = Truth(*plain);
  const auto sharp = Shoot(*plain, pats);
  Scene d = s;
  // sigma = 8 |1/dist - 1/0.73| columns: <= 0.33 on the near plane (0.71 to
  // 0.75 m from the projector), about 5.4 on the far one.
  d.projector.defocus_slope = 8.0;
  d.projector.focus_distance = 0.73;
  const auto blurred = Render(d, pats);
  ASSERT_EQ(blurred.size(), 5u);
  auto intermediate = [&](const std::vector<CameraImage>& img, bool near) {
    int n = 0, mid = 0;
    for (std::size_t i = 0; i < t.valid.size(); ++i) {
      if (!t.valid[i] || (std::abs(t.depth[i] - 0.7f) < 1e-4f) != near) continue;
      const double r = img[2].pixels[i] / img[0].pixels[i];
      ++n;
      mid += (r > 0.1 && r < 0.9);
    }
    return static_cast<double>(mid) / std::max(n, 1);
  };
  EXPECT_LT(intermediate(sharp, false), 0.3);
  EXPECT_LT(intermediate(sharp, true), 0.3);
  EXPECT_GT(intermediate(blurred, false), 0.7);
  EXPECT_LT(intermediate(blurred, true), 0.35);
}

TEST(SimEffects, QuantisationLevelsArePowersOfTwo) {
  for (int bits : {1, 8, 10, 12}) {
    SCOPED_TRACE(bits);
    Scene s = PlaneScene(1.0);
    s.camera.bits = bits;
    s.camera.exposure = 1.8;
    const auto img = Render(s, TestPatterns());
    ASSERT_EQ(img.size(), 5u);
    const double levels = std::ldexp(1.0, bits) - 1.0;
    std::set<float> distinct;
    for (int k = 0; k < 5; ++k)
      for (float v : img[k].pixels) {
        ASSERT_NEAR(v * levels, std::round(v * levels), 1e-3 * std::max(1.0, levels / 1000.0));
        distinct.insert(v);
      }
    EXPECT_LE(distinct.size(), static_cast<std::size_t>(levels + 1));
    EXPECT_GE(distinct.size(), static_cast<std::size_t>(0.6 * (levels + 1)));
  }
}

// ---------------------------------------------------------------- noise

TEST(SimNoise, VarianceFollowsShotPlusReadNoise) {
  Scene s = PlaneScene(1.0);
  s.camera.full_well = 2000;
  s.camera.gain = 1.5;
  s.camera.shot_noise = true;
  s.camera.read_noise = 12.0;
  Scene clean = s;
  clean.camera.shot_noise = false;
  clean.camera.read_noise = 0;
  PatternSet pats(1, kN, 0.6f);
  const auto mean = Render(clean, pats);
  auto rig = MakeRig(s);
  ASSERT_TRUE(rig);
  const SimTruth t = Truth(*rig);
  const auto a = Shoot(*rig, pats);
  const auto b = Shoot(*rig, pats);
  ASSERT_FALSE(mean.empty());
  double ratio = 0, bias = 0;
  int n = 0;
  for (std::size_t i = 0; i < t.valid.size(); ++i) {
    if (!t.valid[i]) continue;
    const double m = mean[0].pixels[i];
    const double var = m * 1.5 / 2000 + std::pow(1.5 * 12.0 / 2000, 2);  // full-scale units
    const double d = a[0].pixels[i] - b[0].pixels[i];
    ratio += d * d / (2 * var);
    bias += (a[0].pixels[i] - m) / std::sqrt(var);
    ++n;
  }
  ASSERT_GT(n, 10000);
  EXPECT_NEAR(ratio / n, 1.0, 0.05);           // variance (n ~ 16000: statistical error ~1%)
  EXPECT_NEAR(bias / n, 0.0, 0.05);            // unbiased
}

TEST(SimNoise, DeterministicForASeedAndFreshPerCapture) {
  Scene s = PlaneScene(1.0);
  s.camera.shot_noise = true;
  s.camera.read_noise = 5.0;
  s.camera.bits = 10;
  const PatternSet pats = TestPatterns();
  auto r1 = MakeRig(s);
  auto r2 = MakeRig(s);
  ASSERT_TRUE(r1 && r2);
  const auto a1 = Shoot(*r1, pats), a2 = Shoot(*r1, pats);
  const auto b1 = Shoot(*r2, pats), b2 = Shoot(*r2, pats);
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(a1[k].pixels, b1[k].pixels);   // same seed, same capture number: identical
    EXPECT_EQ(a2[k].pixels, b2[k].pixels);
    EXPECT_NE(a1[k].pixels, a2[k].pixels);   // each capture draws fresh noise
  }
  EXPECT_NE(a1[0].pixels, a1[3].pixels);
  EXPECT_EQ(Truth(*r1).column, Truth(*r2).column);

  // Independent of the number of threads.
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  auto r3 = MakeRig(s);
  const auto c1 = Shoot(*r3, pats);
  cv::setNumThreads(threads);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(c1[k].pixels, a1[k].pixels);

  // Another seed: another texture and other noise.
  s.seed = 12;
  const auto d1 = Render(s, pats);
  EXPECT_NE(d1[0].pixels, a1[0].pixels);
}

// ---------------------------------------------------------------- rig behaviour

class NotVirtual final : public Rig {
 protected:
  RigDescription DoDescribe() const override { return {"fake:1", "fake", 16, 4, 4, 4, 8, false, 0}; }
  core::StatusOr<std::vector<CameraImage>> DoCapture(const PatternSet&, const CaptureOptions&) override {
    return std::vector<CameraImage>{};
  }
};

TEST(SimRig, DescribesItselfAndKeepsTheStateMachine) {
  auto rig = CreateVirtualRig(PlaneScene(), "sim:plane");
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  Rig& r = **rig;
  const RigDescription d = r.Describe();
  EXPECT_EQ(d.spec, "sim:plane");
  EXPECT_EQ(d.kind, "sim");
  EXPECT_EQ(d.projector_columns, kN);
  EXPECT_EQ(d.projector_rows, 192);
  EXPECT_EQ(d.camera_width, kW);
  EXPECT_EQ(d.camera_height, kH);
  EXPECT_EQ(d.bit_depth, 16);

  const PatternSet pats(2, kN, 0.5f);
  auto refused = r.Capture("alice", pats);  // not acquired
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kFailedPrecondition);
  ASSERT_TRUE(r.Acquire("alice").ok());
  const core::Status second = r.Acquire("bob");
  EXPECT_EQ(second.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(second.message().find("alice"), std::string::npos);
  EXPECT_FALSE(r.Capture("bob", pats).ok());
  auto ok = r.Capture("alice", pats);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  ASSERT_EQ(ok->size(), 2u);
  EXPECT_EQ((*ok)[0].width, kW);
  EXPECT_EQ((*ok)[0].height, kH);
  EXPECT_EQ((*ok)[0].bit_depth, 16);
  EXPECT_EQ((*ok)[0].pixels.size(), static_cast<std::size_t>(kW * kH));
  EXPECT_EQ(r.state(), RigState::kAcquired);
  auto wrong_n = r.Capture("alice", PatternSet(2, kN + 1, 0.5f));
  EXPECT_EQ(wrong_n.status().code(), StatusCode::kInvalidArgument);
  ASSERT_TRUE(r.Release("alice").ok());
  EXPECT_TRUE(r.Acquire("bob").ok());

  auto scene = SceneOf(r);
  ASSERT_TRUE(scene.ok());
  EXPECT_EQ(scene->camera.width, kW);
}

TEST(SimRig, TruthOnlyForVirtualRigs) {
  NotVirtual fake;
  auto t = TruthOf(fake);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(t.status().message().find("fake:1"), std::string::npos);
  EXPECT_EQ(SceneOf(fake).status().code(), StatusCode::kFailedPrecondition);
}

TEST(SimRig, FactorySpecs) {
  auto board = CreateRig("sim:board");
  ASSERT_TRUE(board.ok()) << board.status().ToString();
  const RigDescription d = (*board)->Describe();
  EXPECT_EQ(d.spec, "sim:board");
  EXPECT_EQ(d.projector_columns, 1024);
  EXPECT_EQ(d.camera_width, 640);
  EXPECT_EQ(d.camera_height, 480);
  // Hardware rigs (issue 6) look for their camera first: without one, a clear
  // error naming what was looked for (tests/devices/hw_camera_test.cc covers more).
  if (!std::filesystem::exists("/dev/video0")) {
    auto r = CreateRig("v4l2:/dev/video0");
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
    EXPECT_NE(r.status().message().find("v4l2: no camera at '/dev/video0'"), std::string::npos)
        << r.status().message();
  }
  auto no_camera = CreateRig("libcamera:sltune-no-such-camera");
  ASSERT_FALSE(no_camera.ok());
  if (kWithLibcamera) {
    EXPECT_EQ(no_camera.status().code(), StatusCode::kNotFound);
    EXPECT_NE(no_camera.status().message().find("libcamera: no camera with id 'sltune-no-such-camera' (found: "),
              std::string::npos)
        << no_camera.status().message();
  } else {  // a simulator-only build: the backend's stub names the option
    EXPECT_EQ(no_camera.status().code(), StatusCode::kFailedPrecondition);
    EXPECT_NE(no_camera.status().message().find("SLTUNE_WITH_LIBCAMERA"), std::string::npos)
        << no_camera.status().message();
  }
  auto bogus = CreateRig("camera0");
  ASSERT_FALSE(bogus.ok());
  EXPECT_EQ(bogus.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bogus.status().message().find("camera0"), std::string::npos);
  EXPECT_NE(bogus.status().message().find("sim:PRESET"), std::string::npos);
  EXPECT_EQ(CreateRig("sim:").status().code(), StatusCode::kInvalidArgument);
  auto unknown = CreateRig("sim:nosuchpreset");
  EXPECT_EQ(unknown.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.status().message().find("board"), std::string::npos);
  auto missing = CreateRig("sim:/no/such/scene.json");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/no/such/scene.json"), std::string::npos);
}

// ---------------------------------------------------------------- scene files

// A scene in a scene dir may be named by a remote client: a syntax error says
// where, never what the file holds (nlohmann's own message quotes the bytes).
TEST(SimScene, SyntaxErrorsGiveThePositionNotTheContent) {
  const struct {
    const char* text;
    const char* where;
  } cases[] = {
      {"{\"objects\": hunter2-secret}", "line 1, column 13"},
      {"{\n  \"seed\": 1,\n  \"x\": secret\"quoted\"\n}", "line 3, column 8"},
      {"secret", "line 1, column 1"},
      {"{\"seed\": 1e999999}", "a number is out of range"},
  };
  for (const auto& c : cases) {
    auto scene = sltune::devices::sim::ParseScene(c.text, "planted.json");
    ASSERT_FALSE(scene.ok()) << c.text;
    const std::string& msg = scene.status().message();
    EXPECT_EQ(msg.find("secret"), std::string::npos) << msg;
    EXPECT_EQ(msg.find("99999"), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.where), std::string::npos) << msg;
  }
}

// Keys and values a schema error shows are cut to a short prefix.
TEST(SimScene, SchemaErrorsShowAShortPrefixOfLongKeysAndValues) {
  const std::string long_key = "{\"" + std::string(20000, 'k') + "\": 1, \"objects\": [{\"type\": \"plane\"}]}";
  const std::string long_value =
      "{\"ambient\": \"" + std::string(20000, 'v') + "\", \"objects\": [{\"type\": \"plane\"}]}";
  // The key's 20000 bytes; the value's too (a string is shown by its text, not its dump).
  for (const auto& [text, cut] : {std::pair{long_key, "(20000 bytes)"}, std::pair{long_value, "(20000 bytes)"}}) {
    auto scene = ParseScene(text, "long.json");
    ASSERT_FALSE(scene.ok());
    const std::string& msg = scene.status().message();
    EXPECT_LT(msg.size(), 1000u) << msg.substr(0, 1000);
    EXPECT_NE(msg.find(cut), std::string::npos) << msg.substr(0, 1000);
  }
}

TEST(SimScene, BadSceneFilesAreRefusedWithPathAndField) {
  const sltune::testing::TempDir temp("sltune_sim_test_bad");
  const std::string dir = temp.path().string();
  struct Bad {
    const char* file;
    const char* text;
    const char* expect;  // in the message besides the path
  };
  const Bad cases[] = {
      {"syntax.json", "{\"objects\": [ {\"type\": \"plane\" ", "not valid JSON"},
      {"width.json", R"({"camera": {"width": -5}, "objects": [{"type": "plane"}]})", "camera.width must be in [8, 8192], got -5"},
      {"typo.json", R"({"camera": {"widht": 640}, "objects": [{"type": "plane"}]})", "camera.widht is not a field"},
      {"type.json", R"({"objects": [{"type": "torus"}]})", "objects[0].type must be one of"},
      {"radius.json", R"({"objects": [{"type": "plane"}, {"type": "sphere", "radius": 0}]})", "objects[1].radius must be in (0"},
      {"string.json", R"({"projector": {"gamma": "high"}, "objects": [{"type": "plane"}]})", "projector.gamma must be a number"},
      {"empty.json", R"({"objects": []})", "objects must list 1 to 10000"},
      {"noobj.json", R"({"seed": 3})", "objects is missing"},
      {"texture.json", R"({"objects": [{"type": "plane", "material": {"albedo": {"type": "random", "high": 2}}}]})",
       "objects[0].material.albedo.high must be in"},
      {"black.json", R"({"projector": {"black_level": 1}, "objects": [{"type": "plane"}]})", "projector.black_level must be in [0, 1)"},
      {"samples.json", R"({"camera": {"texture_samples": 0}, "objects": [{"type": "plane"}]})",
       "camera.texture_samples must be in [1, 8], got 0"},
      {"mesh.json", R"({"objects": [{"type": "mesh", "path": "missing.obj"}]})", "missing.obj"},
  };
  for (const Bad& b : cases) {
    SCOPED_TRACE(b.file);
    const std::string path = dir + "/" + b.file;
    WriteText(path, b.text);
    auto rig = CreateRig("sim:" + path);
    ASSERT_FALSE(rig.ok());
    const std::string& msg = rig.status().message();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find(b.expect), std::string::npos) << msg;
    EXPECT_NE(rig.status().code(), StatusCode::kOk);
  }
}

TEST(SimScene, CheckNamesTheField) {
  Scene s = PlaneScene();
  s.projector.columns = 4;
  EXPECT_NE(s.Check().message().find("projector.columns must be in [8, 8192], got 4"), std::string::npos);
  s = PlaneScene();
  s.camera.vignetting = 2;
  EXPECT_NE(s.Check().message().find("camera.vignetting"), std::string::npos);
  s = PlaneScene();
  s.objects[0].material.indirect = -0.1;
  EXPECT_NE(s.Check().message().find("objects[0].material.indirect"), std::string::npos);
  s = PlaneScene();
  s.objects[0].size = {1.0, 0.0, 0.0};  // half-infinite plane: refused
  EXPECT_NE(s.Check().message().find("objects[0].size[1]"), std::string::npos);
  EXPECT_TRUE(PlaneScene().Check().ok());
  // CreateVirtualRig refuses an unchecked scene too.
  s = PlaneScene();
  s.camera.bits = 20;
  EXPECT_EQ(CreateVirtualRig(s).status().code(), StatusCode::kInvalidArgument);
}

TEST(SimScene, SceneFileRoundTrip) {
  const sltune::testing::TempDir temp("sltune_sim_test_file");
  const std::string dir = temp.path().string();
  const std::string path = dir + "/scene.json";
  WriteText(path, R"({
    "name": "desk", "seed": 9,
    "camera": {"width": 96, "height": 64, "fx": 90, "fy": 90, "bits": 10, "vignetting": 0.2},
    "projector": {"columns": 128, "rows": 96, "fx": 120, "fy": 120, "position": [0.05, 0, 0], "rotation_deg": [0, 0, 0]},
    "ambient": 0.05,
    "objects": [
      {"type": "plane", "center": [0, 0, 1], "material": {"albedo": {"type": "checker", "low": 0.2, "high": 0.8, "cell": 0.05}}},
      {"type": "cylinder", "center": [0, 0, 0.8], "radius": 0.05, "length": 0.2, "material": {"albedo": 0.5}},
      {"type": "heightfield", "center": [0.1, 0.1, 0.9], "size": [0.2, 0.2], "resolution": [8, 8]}
    ]})");
  auto scene = LoadScene(path);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  EXPECT_EQ(scene->name, "desk");
  EXPECT_EQ(scene->seed, 9u);
  EXPECT_EQ(scene->camera.bits, 10);
  EXPECT_EQ(scene->objects.size(), 3u);
  EXPECT_EQ(scene->objects[1].kind, Object::Kind::kCylinder);
  EXPECT_EQ(scene->objects[0].material.albedo.kind, Texture::Kind::kChecker);
  auto rig = CreateRig("sim:" + path);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  EXPECT_EQ((*rig)->Describe().projector_columns, 128);
  const SimTruth t = Truth(**rig);
  // The cylinder is in front at the centre: depth = 0.8 - radius.
  EXPECT_NEAR(t.depth[32 * 96 + 48], 0.75, 2e-3);
}

// ---------------------------------------------------------------- meshes

TEST(SimMesh, ObjThroughAssimpMatchesTheAnalyticPlane) {
  const sltune::testing::TempDir temp("sltune_sim_test_mesh");
  const std::string dir = temp.path().string();
  fs::create_directories(dir + "/meshes");
  // A 1 m square (two triangles) in its local x-y plane.
  WriteText(dir + "/meshes/quad.obj",
            "v -0.5 -0.5 0\nv 0.5 -0.5 0\nv 0.5 0.5 0\nv -0.5 0.5 0\nf 1 2 3\nf 1 3 4\n");
  Scene s = PlaneScene(1.0);
  s.objects[0].size = {1.0, 1.0, 0.0};
  s.objects[0].material.albedo.kind = Texture::Kind::kConstant;
  auto plane_rig = MakeRig(s);
  ASSERT_TRUE(plane_rig);
  const SimTruth plane = Truth(*plane_rig);

  const std::string path = dir + "/scene.json";
  WriteText(path, R"({"camera": {"width": 160, "height": 120, "fx": 150, "fy": 150, "bits": 16},
    "projector": {"columns": 256, "rows": 192, "fx": 212.5, "fy": 212.5, "cx": 148.75,
                  "position": [0.1, 0, 0], "rotation_deg": [0, 0, 0], "bits": 16, "power": 0.8},
    "objects": [{"type": "mesh", "path": "meshes/quad.obj", "center": [0, 0, 1]}]})");
  auto rig = CreateVirtualRig(path);  // relative mesh path: from the scene file's directory
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  const SimTruth mesh = Truth(**rig);
  int both = 0;
  for (std::size_t i = 0; i < mesh.valid.size(); ++i) {
    ASSERT_EQ(mesh.valid[i], plane.valid[i]) << i;
    if (!mesh.valid[i]) continue;
    ++both;
    ASSERT_NEAR(mesh.column[i], plane.column[i], 1e-4);
    ASSERT_NEAR(mesh.depth[i], 1.0, 1e-6);
  }
  EXPECT_GT(both, 5000);

  // fit_size scales the mesh: 0.5 m across now covers a quarter of the area.
  WriteText(path, R"({"camera": {"width": 160, "height": 120, "fx": 150, "fy": 150},
    "objects": [{"type": "mesh", "path": "meshes/quad.obj", "center": [0, 0, 1], "fit_size": 0.5}]})");
  auto small = CreateVirtualRig(path);
  ASSERT_TRUE(small.ok()) << small.status().ToString();
  const SimTruth st = Truth(**small);
  const auto seen = std::count_if(st.depth.begin(), st.depth.end(), [](float d) { return !std::isnan(d); });
  EXPECT_NEAR(static_cast<double>(seen), 75.0 * 75.0, 200.0);  // 0.5 m at 1 m, fx 150: 75 pixels across

  // A broken mesh: assimp's refusal comes back with both paths.
  WriteText(dir + "/meshes/broken.obj", "v 0 0 0\nf 1 2 7\n");
  WriteText(path, R"({"objects": [{"type": "mesh", "path": "meshes/broken.obj"}]})");
  auto broken = CreateVirtualRig(path);
  ASSERT_FALSE(broken.ok());
  EXPECT_NE(broken.status().message().find(path), std::string::npos) << broken.status().message();
  EXPECT_NE(broken.status().message().find("broken.obj"), std::string::npos) << broken.status().message();
}

TEST(SimMesh, TestModelsFromAssimpTestmodels) {
  const std::string wuson = "/usr/share/assimp/models/PLY/Wuson.ply";
  if (!fs::exists(wuson)) GTEST_SKIP() << "assimp-testmodels is not installed";
  Scene s = PlaneScene(1.0);
  s.objects[0].center = {0.0, 0.0, 1.5};
  Object m;
  m.kind = Object::Kind::kMesh;
  m.path = wuson;
  m.fit_size = 0.6;
  m.center = {0.0, 0.0, 1.0};
  m.rotation_deg = {180.0, 90.0, 0.0};
  s.objects.push_back(m);
  auto rig = MakeRig(s);
  ASSERT_TRUE(rig);
  const SimTruth t = Truth(*rig);
  const auto on_mesh = std::count_if(t.depth.begin(), t.depth.end(), [](float d) { return d < 1.4f; });
  EXPECT_GT(on_mesh, 1000);
  // Depth on the mesh lies within its 0.6 m bounding box around 1 m.
  for (float d : t.depth)
    if (d < 1.4f) {
      ASSERT_TRUE(d > 0.69f && d < 1.31f) << d;
    }

  // pond.0.ply holds points only: refused, naming the file.
  const std::string pond = "/usr/share/assimp/models/PLY/pond.0.ply";
  if (fs::exists(pond)) {
    s.objects[1].path = pond;
    auto r = CreateVirtualRig(s);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find(pond), std::string::npos) << r.status().message();
  }
}

// ---------------------------------------------------------------- presets

TEST(SimPresets, AllPresetsLoadAndRender) {
  const std::vector<std::string> names = PresetNames();
  EXPECT_EQ(names, (std::vector<std::string>{"board", "objects", "corner", "wax", "models", "board_real", "objects_real",
                                            "models_real", "calib", "calib_real"}));
  // The embedded text is the shipped file.
  const fs::path dir = fs::path(__FILE__).parent_path().parent_path().parent_path() / "devices/sim/presets";
  for (const std::string& name : names) {
    SCOPED_TRACE(name);
    auto text = PresetText(name);
    ASSERT_TRUE(text.ok());
    if (fs::exists(dir)) {
      std::ifstream in(dir / (name + ".json"));
      const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      EXPECT_EQ(*text, file);
    }
    auto scene = LoadScene(name);
    ASSERT_TRUE(scene.ok()) << scene.status().ToString();
    EXPECT_EQ(scene->camera.width, 640);
    EXPECT_EQ(scene->camera.height, 480);
    EXPECT_EQ(scene->projector.columns, 1024);
    // The *_real presets are their base scene on real-like devices: same geometry.
    const std::string base = name.ends_with("_real") ? name.substr(0, name.size() - 5) : name;
    if (base == "models" && !fs::exists("/usr/share/assimp/models/PLY/Wuson.ply")) continue;
    auto rig = CreateRig("sim:" + name);
    ASSERT_TRUE(rig.ok()) << rig.status().ToString();
    const SimTruth t = Truth(**rig);
    const double valid = std::accumulate(t.valid.begin(), t.valid.end(), 0.0) / t.valid.size();
    if (base == "calib") {  // a board alone, nothing behind it
      EXPECT_GT(valid, 0.1);
      EXPECT_LT(valid, 0.3);
    } else {
      EXPECT_GT(valid, base == "board" || base == "corner" ? 0.99 : 0.85);
    }
    if (base == "objects" || base == "wax" || base == "models") {
      EXPECT_LT(valid, 0.995);  // shadows
    }
    ASSERT_TRUE((*rig)->Acquire("t").ok());
    auto img = (*rig)->Capture("t", PatternSet(1, 1024, 1.0f));
    ASSERT_TRUE(img.ok());
    double mean = 0;
    for (float v : (*img)[0].pixels) mean += v;
    mean /= (*img)[0].pixels.size();
    EXPECT_GT(mean, 0.05);
    EXPECT_LT(mean, 0.9);
  }
}

TEST(SimPresets, BoardIsNearlyPlanarAndTilted) {
  auto rig = CreateVirtualRig("board");
  ASSERT_TRUE(rig.ok());
  const SimTruth t = Truth(**rig);
  // Depth within the board's tilt range around 1 m, columns spanning most of the projector.
  float lo = 1e9f, hi = -1e9f, cmin = 1e9f, cmax = -1e9f;
  for (std::size_t i = 0; i < t.depth.size(); ++i) {
    lo = std::min(lo, t.depth[i]);
    hi = std::max(hi, t.depth[i]);
    if (t.valid[i]) cmin = std::min(cmin, t.column[i]), cmax = std::max(cmax, t.column[i]);
  }
  EXPECT_GT(lo, 0.8f);
  EXPECT_LT(hi, 1.2f);
  EXPECT_GT(hi - lo, 0.05f);  // tilted
  EXPECT_GT(cmax - cmin, 700.0f);
}

// A pattern value outside [0, 1] is named with FormatNumber, the convention of
// status.h (issue 14): "is 1.5", not std::to_string's "is 1.500000".
TEST(RigCapture, APatternValueOutsideTheUnitRangeIsNamedInItsShortestForm) {
  auto rig = MakeRig(PlaneScene());
  ASSERT_NE(rig, nullptr);
  PatternSet pats(2, rig->Describe().projector_columns);
  pats.at(1, 3) = 1.5f;
  auto refused = rig->Capture("test", pats);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().message(), "pattern 1 column 3 is 1.5; values must be in [0, 1]");
}

}  // namespace
}  // namespace sltune::devices::sim
