// Single-precision matrix products for the network layers' shapes, without Eigen's packing.
//
// C = A B (or C += A B), A column-major, B read in place through two strides, so the three
// products of a layer (W x, delta x^T, W^T delta) need no copies but one of W for the last.
// Each result is bit-identical to Eigen 3.4's own product of the same operands on the same
// machine: the kernel takes Eigen's blocking (computeProductBlockingSizes) and repeats the order
// in which Eigen's gebp micro-kernels sum (sequential fused multiply-adds per depth block for
// panels of 3 and 2 packets of rows; even and odd depths in two accumulators for single-packet
// rows in groups of 4 columns; each block's sum added once to the result). Shapes it does not
// take (rows not a multiple of 16, one column, Eigen's small-product sizes, a machine without
// AVX-512) are left to Eigen: GemmF32Applies says which.
#ifndef TAILSAFE_CORE_GEMM_H_
#define TAILSAFE_CORE_GEMM_H_

namespace tailsafe::core {

// Elementwise steps applied to C in registers after the whole product, each computed with the
// same packet operations as the separate Eigen expression it replaces (which, on these whole,
// aligned packets, Eigen evaluates without scalar head or tail).
struct GemmEpilogue {
  const float* bias = nullptr;  // C(i, j) += bias[i]
  bool relu = false;            // then C = max(C, 0)
  bool tanh = false;            // or C = tanh(C), Eigen's vectorised tanh
  // then C(i, j) = 0 where !(mask[i + j * ld_mask] > 0): the ReLU derivative from its output
  const float* mask = nullptr;
  // or C(i, j) *= 1 - y(i, j)^2 with y = tanh_of[i + j * ld_mask]: the tanh derivative
  const float* tanh_of = nullptr;
  int ld_mask = 0;
};

// Whether GemmF32 computes an (m x k) by (k x n) product (otherwise it returns false).
bool GemmF32Applies(int m, int n, int k);

// C (m x n, column-major, leading dimension ldc) = A B, or += with accumulate, where A is m x k
// column-major (leading dimension lda) and B(p, j) = b[p * b_row + j * b_col]. Returns false
// without touching C where !GemmF32Applies(m, n, k). Does not allocate.
bool GemmF32(int m, int n, int k, const float* a, int lda, const float* b, int b_row, int b_col,
             float* c, int ldc, bool accumulate, const GemmEpilogue& epilogue = {});

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_GEMM_H_
