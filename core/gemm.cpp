#include "core/gemm.h"

#include <Eigen/Core>
#include <algorithm>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace tailsafe::core {

#if defined(__AVX512F__)
namespace {

constexpr int kPacket = 16;  // floats per AVX-512 register: Eigen's LhsProgress

struct Operands {
  const float* a;
  int lda;
  const float* b;
  int b_row, b_col;
  float* c;
  int ldc;
  bool add;                      // C += block sum (later depth blocks, or accumulate)
  const GemmEpilogue* epilogue;  // after the last depth block, else nullptr
  int row, col;                  // of the tile's first element in C, for the epilogue
};

// Rows [0, 16 P) by columns [0, NC) over depths [0, depth): one register tile (the loops over
// the tile are unrolled so that its accumulators stay in registers). With kEvenOdd, the
// first depth & ~7 depths alternate between two accumulators summed at the end, as Eigen's
// single-packet gebp kernel does; the rest are sequential fused multiply-adds.
template <int P, int NC, bool kEvenOdd>
inline void Tile(const Operands& o, int depth) {
  __m512 acc[P][NC];
#pragma GCC unroll 8
  for (auto& row : acc)
#pragma GCC unroll 8
    for (__m512& x : row) x = _mm512_setzero_ps();
  int k = 0;
  if constexpr (kEvenOdd) {
    __m512 odd[P][NC];
#pragma GCC unroll 8
    for (auto& row : odd)
#pragma GCC unroll 8
      for (__m512& x : row) x = _mm512_setzero_ps();
    for (const int peeled = depth & ~7; k < peeled; k += 2) {
      __m512 a0[P], a1[P];
#pragma GCC unroll 8
      for (int p = 0; p < P; ++p) {
        a0[p] = _mm512_loadu_ps(o.a + k * o.lda + kPacket * p);
        a1[p] = _mm512_loadu_ps(o.a + (k + 1) * o.lda + kPacket * p);
      }
#pragma GCC unroll 8
      for (int j = 0; j < NC; ++j) {
        const __m512 b0 = _mm512_set1_ps(o.b[k * o.b_row + j * o.b_col]);
        const __m512 b1 = _mm512_set1_ps(o.b[(k + 1) * o.b_row + j * o.b_col]);
#pragma GCC unroll 8
        for (int p = 0; p < P; ++p) {
          acc[p][j] = _mm512_fmadd_ps(a0[p], b0, acc[p][j]);
          odd[p][j] = _mm512_fmadd_ps(a1[p], b1, odd[p][j]);
        }
      }
    }
#pragma GCC unroll 8
    for (int p = 0; p < P; ++p)
#pragma GCC unroll 8
      for (int j = 0; j < NC; ++j) acc[p][j] = _mm512_add_ps(acc[p][j], odd[p][j]);
  }
  for (; k < depth; ++k) {
    __m512 a0[P];
#pragma GCC unroll 8
    for (int p = 0; p < P; ++p) a0[p] = _mm512_loadu_ps(o.a + k * o.lda + kPacket * p);
#pragma GCC unroll 8
    for (int j = 0; j < NC; ++j) {
      const __m512 b0 = _mm512_set1_ps(o.b[k * o.b_row + j * o.b_col]);
#pragma GCC unroll 8
      for (int p = 0; p < P; ++p) acc[p][j] = _mm512_fmadd_ps(a0[p], b0, acc[p][j]);
    }
  }
  // Eigen adds each block's sum to the (zeroed, for an assignment) result: 0 + x, so a -0 sum
  // is stored as +0 there too.
  const GemmEpilogue* e = o.epilogue;
#pragma GCC unroll 8
  for (int j = 0; j < NC; ++j)
#pragma GCC unroll 8
    for (int p = 0; p < P; ++p) {
      float* cp = o.c + j * o.ldc + kPacket * p;
      const __m512 r = o.add ? _mm512_loadu_ps(cp) : _mm512_setzero_ps();
      __m512 v = _mm512_add_ps(acc[p][j], r);
      if (e != nullptr) {
        if (e->bias != nullptr)
          v = _mm512_add_ps(v, _mm512_loadu_ps(e->bias + o.row + kPacket * p));
        // max(0, v) returns v for -0 and NaN, as std::max(v, 0) and Eigen's pmax do.
        if (e->relu) v = _mm512_max_ps(_mm512_setzero_ps(), v);
        if (e->tanh) v = Eigen::internal::ptanh(v);
        if (e->mask != nullptr) {
          const float* y_col = e->mask + static_cast<long>(o.col + j) * e->ld_mask;
          const __m512 y = _mm512_loadu_ps(y_col + o.row + kPacket * p);
          v = _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(y, _mm512_setzero_ps(), _CMP_GT_OQ), v);
        }
        if (e->tanh_of != nullptr) {  // Eigen's x * (1 - y.square())
          namespace ei = Eigen::internal;
          const float* y_col = e->tanh_of + static_cast<long>(o.col + j) * e->ld_mask;
          const __m512 y = _mm512_loadu_ps(y_col + o.row + kPacket * p);
          v = ei::pmul(v, ei::psub(ei::pset1<__m512>(1.0f), ei::pmul(y, y)));
        }
      }
      _mm512_storeu_ps(cp, v);
    }
}

// Columns [0, n) of a panel of 16 P rows, in tiles of 8, 4 and 1 columns.
template <int P, bool kEvenOdd>
void Panel(Operands o, int n, int depth) {
  int j = 0;
  const auto at = [&](int col) {
    Operands t = o;
    t.b += col * o.b_col;
    t.c += col * o.ldc;
    t.col += col;
    return t;
  };
  for (; j + 8 <= n; j += 8) Tile<P, 8, kEvenOdd>(at(j), depth);
  if (j + 4 <= n) {
    Tile<P, 4, kEvenOdd>(at(j), depth);
    j += 4;
  }
  for (; j < n; ++j) Tile<P, 1, kEvenOdd>(at(j), depth);
}

// Eigen's blocking of the product (kc, mc, nc) for these sizes on this machine.
struct Blocking {
  int kc, mc, nc;
};
Blocking EigenBlocking(int m, int n, int k) {
  Eigen::Index kc = k, mc = m, nc = n;
  Eigen::internal::computeProductBlockingSizes<float, float, 1>(kc, mc, nc, Eigen::Index(1));
  return {static_cast<int>(kc), static_cast<int>(std::min<Eigen::Index>(mc, m)),
          static_cast<int>(std::min<Eigen::Index>(nc, n))};
}

// Eigen evaluates products with k + m + n below EIGEN_GEMM_TO_COEFFBASED_THRESHOLD (20)
// coefficient-wise, and a single column or row as a matrix-vector product.
bool ShapeApplies(int m, int n, int k) {
  return m > 0 && n >= 2 && k > 0 && m % kPacket == 0 && k + m + n >= 20;
}

// EigenBlocking costs about as much as a 64 x 64 x 4 product (a rollout step's layer): the last
// shapes of each thread are kept.
Blocking CachedBlocking(int m, int n, int k) {
  struct Entry {
    int m = 0, n = 0, k = 0;
    Blocking blocking{};
  };
  constexpr int kEntries = 8;
  thread_local Entry cache[kEntries];
  thread_local int next = 0;
  for (const Entry& e : cache)
    if (e.m == m && e.n == n && e.k == k) return e.blocking;
  Entry& e = cache[next];
  next = (next + 1) % kEntries;
  e = {m, n, k, EigenBlocking(m, n, k)};
  return e.blocking;
}

}  // namespace

bool GemmF32Applies(int m, int n, int k) {
  // Row blocks that are not whole packets would reach Eigen's half-packet kernels.
  return ShapeApplies(m, n, k) && CachedBlocking(m, n, k).mc % kPacket == 0;
}

bool GemmF32(int m, int n, int k, const float* a, int lda, const float* b, int b_row, int b_col,
             float* c, int ldc, bool accumulate, const GemmEpilogue& epilogue) {
  if (!ShapeApplies(m, n, k)) return false;
  const Blocking blocking = CachedBlocking(m, n, k);
  if (blocking.mc % kPacket != 0) return false;
  // Eigen's loop nest: row blocks, depth blocks, column blocks; inside, gebp's row panels of
  // 3, 2 and 1 packets, and the single-packet rows' columns in groups of 4 then one by one.
  for (int i2 = 0; i2 < m; i2 += blocking.mc) {
    const int rows = std::min(blocking.mc, m - i2);
    const int m3 = rows / (3 * kPacket) * (3 * kPacket);
    const int m2 = m3 + (rows - m3) / (2 * kPacket) * (2 * kPacket);
    for (int k2 = 0; k2 < k; k2 += blocking.kc) {
      const int depth = std::min(blocking.kc, k - k2);
      const bool last_depth_block = k2 + depth == k;
      for (int j2 = 0; j2 < n; j2 += blocking.nc) {
        const int cols = std::min(blocking.nc, n - j2);
        const int cols4 = cols / 4 * 4;
        const auto at = [&](int i, int j) {
          return Operands{a + static_cast<long>(k2) * lda + i2 + i,
                          lda,
                          b + static_cast<long>(k2) * b_row + static_cast<long>(j2 + j) * b_col,
                          b_row,
                          b_col,
                          c + static_cast<long>(j2 + j) * ldc + i2 + i,
                          ldc,
                          accumulate || k2 > 0,
                          last_depth_block ? &epilogue : nullptr,
                          i2 + i,
                          j2 + j};
        };
        for (int i = 0; i < m3; i += 3 * kPacket) Panel<3, false>(at(i, 0), cols, depth);
        for (int i = m3; i < m2; i += 2 * kPacket) Panel<2, false>(at(i, 0), cols, depth);
        for (int i = m2; i < rows; i += kPacket) {
          Panel<1, true>(at(i, 0), cols4, depth);
          Panel<1, false>(at(i, cols4), cols - cols4, depth);
        }
      }
    }
  }
  return true;
}

#else  // no AVX-512: Eigen computes every product

bool GemmF32Applies(int, int, int) { return false; }
bool GemmF32(int, int, int, const float*, int, const float*, int, int, float*, int, bool,
             const GemmEpilogue&) {
  return false;
}

#endif

}  // namespace tailsafe::core
