// Row-major matrix products for the tiles (internal to core).
//
// Eigen's GEMM runs in the calling thread, so tiles can be processed in
// parallel (cv::parallel_for_) with one product per worker; OpenBLAS's
// pthread pool cannot be nested that way (concurrent calls serialise or
// oversubscribe the two cores). See docs/performance.md.
#pragma once

#include <cstdint>

namespace sltune::core::internal {

// C = alpha * op(A) * op(B) + beta * C, all row-major; op(A) is m x k, op(B) k x n.
void Gemm(bool trans_a, bool trans_b, int m, int n, int k, float alpha, const float* a, int lda,
          const float* b, int ldb, float beta, float* c, int ldc);
void Gemm(bool trans_a, bool trans_b, int m, int n, int k, double alpha, const double* a, int lda,
          const double* b, int ldb, double beta, double* c, int ldc);

// White-box test probe: when set, every float product calls it after computing
// C, on the thread that computed it, with its operands and result as given to
// Gemm (tests count the subnormal values there and check the thread's
// floating-point modes). Unset: one relaxed atomic load per product.
struct GemmCall {
  bool trans_a, trans_b;
  int m, n, k;
  const float* a;
  int lda;
  const float* b;
  int ldb;
  const float* c;
  int ldc;
};
using GemmProbe = void (*)(const GemmCall& call);
void SetGemmProbe(GemmProbe probe);  // nullptr: none

}  // namespace sltune::core::internal
