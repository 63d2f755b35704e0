#include "corner_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

namespace sltune::scan::internal {
namespace {

constexpr int kParams = 12;  // c (2), edge angles (2), edge widths (2), a, b (2), k, m (2)
using Params = std::array<double, kParams>;
using Matrix = cv::Matx<double, kParams, kParams>;
using Vector = cv::Matx<double, kParams, 1>;

// The window reaches this fraction of the way to the nearest parallel edge
// (the next square's), so no other edge enters it; measured on sim:calib, 0.4
// and 0.5 give the same focal lengths to 0.005%.
constexpr double kWindowFraction = 0.5;
constexpr double kMaxWindowPx = 16.0;
constexpr int kMinWindowPixels = 30;    // 12 parameters want several pixels each
constexpr double kMaxJumpPx = 1.0;      // farther from the detector's corner: a wrong fit, keep the detector's
constexpr int kMaxIterations = 100;
// erf(t / s) is a Gaussian-blurred step of sigma s / sqrt 2; a sharp edge
// averaged over one pixel has sigma 1 / sqrt 12, so s = 0.41.
constexpr double kMinEdgeWidthPx = 0.4;
constexpr double kConvergedPx = 1e-6;
constexpr float kFullScale = 1.0f - 1e-6f;  // at or above: saturated (censored)

struct Sample {
  double x, y, value;
  bool saturated;
};

// The model at one sample and, when `jacobian`, its derivatives by the parameters.
double Model(const Params& q, const Sample& s, double* jacobian) {
  const double ux = s.x - q[0], uy = s.y - q[1];
  const double c1 = std::cos(q[2]), s1 = std::sin(q[2]), c2 = std::cos(q[3]), s2 = std::sin(q[3]);
  const double t1 = (c1 * ux + s1 * uy) / q[4], t2 = (c2 * ux + s2 * uy) / q[5];
  const double e1 = std::erf(t1), e2 = std::erf(t2);
  const double x_junction = e1 * e2;
  const double amplitude = q[9] + q[10] * ux + q[11] * uy;
  const double value = q[6] + q[7] * ux + q[8] * uy + amplitude * x_junction;
  if (jacobian) {
    constexpr double kErfSlope = 2.0 * std::numbers::inv_sqrtpi;
    const double d1 = amplitude * kErfSlope * std::exp(-t1 * t1) * e2;  // dI / dt1
    const double d2 = amplitude * kErfSlope * std::exp(-t2 * t2) * e1;  // dI / dt2
    jacobian[0] = -q[7] - q[10] * x_junction - d1 * c1 / q[4] - d2 * c2 / q[5];
    jacobian[1] = -q[8] - q[11] * x_junction - d1 * s1 / q[4] - d2 * s2 / q[5];
    jacobian[2] = d1 * (-s1 * ux + c1 * uy) / q[4];
    jacobian[3] = d2 * (-s2 * ux + c2 * uy) / q[5];
    jacobian[4] = -d1 * t1 / q[4];
    jacobian[5] = -d2 * t2 / q[5];
    jacobian[6] = 1.0;
    jacobian[7] = ux;
    jacobian[8] = uy;
    jacobian[9] = x_junction;
    jacobian[10] = ux * x_junction;
    jacobian[11] = uy * x_junction;
  }
  return value;
}

// A saturated sample's residual counts only when the model falls below full scale.
double Residual(const Params& q, const Sample& s, double* jacobian) {
  const double r = s.value - Model(q, s, jacobian);
  return s.saturated && r <= 0.0 ? 0.0 : r;
}

double Cost(const Params& q, const std::vector<Sample>& samples) {
  double sum = 0.0;
  for (const Sample& s : samples) {
    const double r = Residual(q, s, nullptr);
    sum += r * r;
  }
  return sum;
}

// The lighting (a, b, k, m) by linear least squares for the geometry in q.
void FitLighting(const std::vector<Sample>& samples, Params& q) {
  cv::Mat A(static_cast<int>(samples.size()), 6, CV_64F), y(static_cast<int>(samples.size()), 1, CV_64F);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    double jacobian[kParams];
    Model(q, samples[i], jacobian);
    for (int k = 0; k < 6; ++k) A.at<double>(static_cast<int>(i), k) = jacobian[6 + k];
    y.at<double>(static_cast<int>(i)) = samples[i].value;
  }
  cv::Mat x;
  if (!cv::solve(A, y, x, cv::DECOMP_SVD)) return;
  for (int k = 0; k < 6; ++k) q[static_cast<std::size_t>(6 + k)] = x.at<double>(k);
}

// Levenberg-Marquardt from q; false when it fails to converge to a valid fit.
bool Fit(const std::vector<Sample>& samples, Params& q) {
  double lambda = 1e-3, cost = Cost(q, samples);
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    Matrix normal = Matrix::zeros();
    Vector gradient = Vector::zeros();
    for (const Sample& s : samples) {
      double jacobian[kParams];
      const double r = Residual(q, s, jacobian);
      if (s.saturated && r == 0.0) continue;
      for (int a = 0; a < kParams; ++a) {
        gradient(a) += jacobian[a] * r;
        for (int b = a; b < kParams; ++b) normal(a, b) += jacobian[a] * jacobian[b];
      }
    }
    for (int a = 0; a < kParams; ++a)
      for (int b = 0; b < a; ++b) normal(a, b) = normal(b, a);
    bool improved = false;
    for (int attempt = 0; attempt < 12 && !improved; ++attempt, lambda *= 10.0) {
      Matrix damped = normal;
      for (int a = 0; a < kParams; ++a) damped(a, a) = normal(a, a) * (1.0 + lambda) + 1e-12;
      Vector step;
      if (!cv::solve(damped, gradient, step, cv::DECOMP_CHOLESKY)) continue;
      Params trial = q;
      for (int a = 0; a < kParams; ++a) trial[static_cast<std::size_t>(a)] += step(a);
      // No edge is sharper than a pixel's own width: below it the cost is
      // flat between two pixel centres and c would wander.
      trial[4] = std::max(trial[4], kMinEdgeWidthPx);
      trial[5] = std::max(trial[5], kMinEdgeWidthPx);
      const double trial_cost = Cost(trial, samples);
      if (!(trial_cost < cost)) continue;
      q = trial;
      cost = trial_cost;
      lambda = std::max(lambda / 100.0, 1e-9);  // /10 after the loop's *10
      improved = true;
      if (std::hypot(step(0), step(1)) < kConvergedPx) return true;
    }
    if (!improved) return std::isfinite(cost);  // at a minimum (no step lowers the cost)
  }
  return true;
}

}  // namespace

CornerModelReport RefineCornersByModel(const cv::Mat& image, const BoardSpec& board,
                                       std::vector<cv::Point2f>& corners) {
  CornerModelReport report;
  const int columns = board.inner_columns, rows = board.inner_rows;
  if (image.type() != CV_32FC1 || static_cast<int>(corners.size()) != board.corner_count()) return report;
  const std::vector<cv::Point2f> detected = corners;
  auto at = [&](int i, int j) { return cv::Point2d(detected[static_cast<std::size_t>(j * columns + i)]); };
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < columns; ++i) {
      const cv::Point2d c0 = at(i, j);
      // Edge 1 runs along the row of corners, edge 2 along the column; their normals.
      const cv::Point2d along_row = at(std::min(i + 1, columns - 1), j) - at(std::max(i - 1, 0), j);
      const cv::Point2d along_column = at(i, std::min(j + 1, rows - 1)) - at(i, std::max(j - 1, 0));
      const double angle1 = std::atan2(along_row.x, -along_row.y);
      const double angle2 = std::atan2(along_column.x, -along_column.y);
      const cv::Point2d n1(std::cos(angle1), std::sin(angle1)), n2(std::cos(angle2), std::sin(angle2));
      double reach = kMaxWindowPx / kWindowFraction;
      for (int k = -1; k <= 1; k += 2) {
        if (j + k >= 0 && j + k < rows) reach = std::min(reach, std::abs(n1.dot(at(i, j + k) - c0)));
        if (i + k >= 0 && i + k < columns) reach = std::min(reach, std::abs(n2.dot(at(i + k, j) - c0)));
      }
      const double radius = kWindowFraction * reach;
      std::vector<Sample> samples;
      const int x0 = std::max(0, static_cast<int>(std::floor(c0.x - radius)));
      const int x1 = std::min(image.cols - 1, static_cast<int>(std::ceil(c0.x + radius)));
      const int y0 = std::max(0, static_cast<int>(std::floor(c0.y - radius)));
      const int y1 = std::min(image.rows - 1, static_cast<int>(std::ceil(c0.y + radius)));
      for (int y = y0; y <= y1; ++y) {
        const float* row = image.ptr<float>(y);
        for (int x = x0; x <= x1; ++x) {
          if (std::hypot(x - c0.x, y - c0.y) > radius || !std::isfinite(row[x])) continue;
          samples.push_back({static_cast<double>(x), static_cast<double>(y), static_cast<double>(row[x]),
                             row[x] >= kFullScale});
        }
      }
      Params q{c0.x, c0.y, angle1, angle2, 1.0, 1.0, 0, 0, 0, 0, 0, 0};
      bool ok = static_cast<int>(samples.size()) >= kMinWindowPixels;
      if (ok) {
        FitLighting(samples, q);
        ok = Fit(samples, q);
      }
      if (!ok || !std::isfinite(q[0]) || !std::isfinite(q[1]) || std::hypot(q[0] - c0.x, q[1] - c0.y) > kMaxJumpPx) {
        ++report.kept;
        continue;
      }
      corners[static_cast<std::size_t>(j * columns + i)] = cv::Point2f(static_cast<float>(q[0]), static_cast<float>(q[1]));
      ++report.refined;
    }
  }
  return report;
}

}  // namespace sltune::scan::internal
