#include "gemm.h"

#include <atomic>

#include <Eigen/Core>

namespace sltune::core::internal {
namespace {

template <typename T>
using RowMajor = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename T>
using ConstMap = Eigen::Map<const RowMajor<T>, Eigen::Unaligned, Eigen::OuterStride<>>;
template <typename T>
using Map = Eigen::Map<RowMajor<T>, Eigen::Unaligned, Eigen::OuterStride<>>;

template <typename T>
void GemmImpl(bool trans_a, bool trans_b, int m, int n, int k, T alpha, const T* a, int lda, const T* b, int ldb,
              T beta, T* c, int ldc) {
  Map<T> cm(c, m, n, Eigen::OuterStride<>(ldc));
  if (m == 0 || n == 0) return;
  if (beta == T(0)) {
    cm.setZero();  // never read C when beta is 0 (it may hold garbage or NaN)
  } else if (beta != T(1)) {
    cm *= beta;
  }
  if (k == 0 || alpha == T(0)) return;
  const ConstMap<T> am(a, trans_a ? k : m, trans_a ? m : k, Eigen::OuterStride<>(lda));
  const ConstMap<T> bm(b, trans_b ? n : k, trans_b ? k : n, Eigen::OuterStride<>(ldb));
  if (!trans_a && !trans_b) cm.noalias() += alpha * am * bm;
  else if (!trans_a && trans_b) cm.noalias() += alpha * am * bm.transpose();
  else if (trans_a && !trans_b) cm.noalias() += alpha * am.transpose() * bm;
  else cm.noalias() += alpha * am.transpose() * bm.transpose();
}

std::atomic<GemmProbe> gemm_probe{nullptr};

}  // namespace

void SetGemmProbe(GemmProbe probe) { gemm_probe.store(probe); }

void Gemm(bool trans_a, bool trans_b, int m, int n, int k, float alpha, const float* a, int lda, const float* b,
          int ldb, float beta, float* c, int ldc) {
  GemmImpl(trans_a, trans_b, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
  if (const GemmProbe probe = gemm_probe.load(std::memory_order_relaxed))
    probe(GemmCall{trans_a, trans_b, m, n, k, a, lda, b, ldb, c, ldc});
}

void Gemm(bool trans_a, bool trans_b, int m, int n, int k, double alpha, const double* a, int lda,
          const double* b, int ldb, double beta, double* c, int ldc) {
  GemmImpl(trans_a, trans_b, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
}

}  // namespace sltune::core::internal
