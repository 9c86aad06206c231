#include "hsbc_alignment/core/dense_kernels.hpp"

#include <Eigen/Core>
#include <cstddef>
#include <stdexcept>
#include <string>

// The kernels reproduce the summation order of Eigen 3.4's AVX-512 float kernel: built only where Eigen itself
// vectorises with AVX-512 and is that version (elsewhere Eigen's own products run, and give Eigen's bits).
#if defined(EIGEN_VECTORIZE_AVX512) && EIGEN_WORLD_VERSION == 3 && EIGEN_MAJOR_VERSION == 4
#define HSBC_FUSED_KERNELS 1
#endif

#if HSBC_FUSED_KERNELS
#include <algorithm>
#include <immintrin.h>
// GCC 12's _mm512_max_ps passes _mm512_undefined_ps() as its unused merge source, which -Wmaybe-uninitialized
// reports wherever it is inlined (a known false positive)
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#endif

namespace hsbc {
namespace kernels {

#if HSBC_FUSED_KERNELS

bool available() { return true; }

namespace {

// One step of depth i for the 4 columns j..j+3 of a tile: c[q][p] += A(16p.., i) X(i, j+q); rows 48-63 go to d[q]
// instead when kOdd (the odd-k chain).
template <bool kOdd, class X>
inline __attribute__((always_inline)) void tile_step(const float* a, const X& x, int j, int i, __m512 (&c)[4][4],
                                                     __m512 (&d)[4]) {
  const __m512 w0 = _mm512_loadu_ps(a), w1 = _mm512_loadu_ps(a + 16), w2 = _mm512_loadu_ps(a + 32),
               w3 = _mm512_loadu_ps(a + 48);
  for (int q = 0; q < 4; ++q) {
    const __m512 xb = _mm512_set1_ps(x(j + q, i));
    c[q][0] = _mm512_fmadd_ps(w0, xb, c[q][0]);
    c[q][1] = _mm512_fmadd_ps(w1, xb, c[q][1]);
    c[q][2] = _mm512_fmadd_ps(w2, xb, c[q][2]);
    if constexpr (kOdd)
      d[q] = _mm512_fmadd_ps(w3, xb, d[q]);
    else
      c[q][3] = _mm512_fmadd_ps(w3, xb, c[q][3]);
  }
}

// The 64 x n product A X over depth k (A: 64 x k, column i at A + 64 i; X(i, j) = x(j, i), j the output column),
// handed column by column to store(j, acc) as four 16-row packets. Summation order: see the header.
template <class X, class Store>
inline void product64(const float* A, int k, int n, X&& x, Store&& store) {
  const int peeled = k & ~7;  // Eigen's peeled depth (pk = 8)
  const int n4 = n / 4 * 4;   // columns in whole groups of 4 (Eigen's nr)
  const __m512 z = _mm512_setzero_ps();
  int j = 0;
  for (; j < n4; j += 4) {
    __m512 c[4][4], d[4];  // c[column][row packet]; d: the odd-k chain of rows 48-63
    for (int q = 0; q < 4; ++q) {
      for (int p = 0; p < 4; ++p) c[q][p] = z;
      d[q] = z;
    }
    int i = 0;
    for (; i < peeled; i += 2) {
      tile_step<false>(A + static_cast<size_t>(i) * kRows, x, j, i, c, d);
      tile_step<true>(A + static_cast<size_t>(i + 1) * kRows, x, j, i + 1, c, d);
    }
    if (peeled > 0)
      for (int q = 0; q < 4; ++q) c[q][3] = _mm512_add_ps(c[q][3], d[q]);
    for (; i < k; ++i) tile_step<false>(A + static_cast<size_t>(i) * kRows, x, j, i, c, d);
    for (int q = 0; q < 4; ++q) store(j + q, c[q]);
  }
  for (; j < n; ++j) {  // the remaining columns: one chain per element
    __m512 c[4] = {z, z, z, z};
    for (int i = 0; i < k; ++i) {
      const float* a = A + static_cast<size_t>(i) * kRows;
      const __m512 xb = _mm512_set1_ps(x(j, i));
      c[0] = _mm512_fmadd_ps(_mm512_loadu_ps(a), xb, c[0]);
      c[1] = _mm512_fmadd_ps(_mm512_loadu_ps(a + 16), xb, c[1]);
      c[2] = _mm512_fmadd_ps(_mm512_loadu_ps(a + 32), xb, c[2]);
      c[3] = _mm512_fmadd_ps(_mm512_loadu_ps(a + 48), xb, c[3]);
    }
    store(j, c);
  }
}

void check_args(int k, int ldx, int n, const char* who) {
  if (k < 1 || ldx < k || n < 2) throw std::invalid_argument(std::string(who) + ": needs k >= 1, ldx >= k and n >= 2");
}

}  // namespace

void relu_layer(const float* W, const float* b, int k, const float* x, int ldx, int n, float* out) {
  check_args(k, ldx, n, "kernels::relu_layer");
  const __m512 z = _mm512_setzero_ps();
  const __m512 bias[4] = {_mm512_loadu_ps(b), _mm512_loadu_ps(b + 16), _mm512_loadu_ps(b + 32), _mm512_loadu_ps(b + 48)};
  const auto col = [x, ldx](int j, int i) { return x[static_cast<size_t>(j) * ldx + i]; };
  product64(W, k, n, col, [&](int j, const __m512* c) {
    float* o = out + static_cast<size_t>(j) * kRows;
    // Eigen's cwiseMax(0) is _mm512_max_ps(0, v): v when v is NaN, as here
    for (int p = 0; p < 4; ++p) _mm512_storeu_ps(o + 16 * p, _mm512_max_ps(z, _mm512_add_ps(c[p], bias[p])));
  });
}

void masked_layer(const float* Wt, const float* x, const float* mask, int n, float* out) {
  check_args(kRows, kRows, n, "kernels::masked_layer");
  const __m512 z = _mm512_setzero_ps();
  const auto col = [x](int j, int i) { return x[static_cast<size_t>(j) * kRows + i]; };
  product64(Wt, kRows, n, col, [&](int j, const __m512* c) {
    const size_t off = static_cast<size_t>(j) * kRows;
    for (int p = 0; p < 4; ++p) {
      const __mmask16 keep = _mm512_cmp_ps_mask(_mm512_loadu_ps(mask + off + 16 * p), z, _CMP_GT_OQ);
      _mm512_storeu_ps(out + off + 16 * p, _mm512_maskz_mov_ps(keep, c[p]));
    }
  });
}

bool add_product_bt(const float* A, const float* B, int ldb, int cols, int depth, float* C) {
  if (cols < 2 || depth < 1 || ldb < cols) return false;
  // Eigen's blocking of this product (GeneralMatrixMatrix.h: one thread, l3 blocking): the depth is summed in blocks
  // of kc, each block's sum added to C; rows are processed whole only if mc covers all 64 of them.
  Eigen::Index kc = depth, mc = kRows, nc = cols;
  Eigen::internal::computeProductBlockingSizes<float, float, 1, Eigen::Index>(kc, mc, nc, 1);
  if (mc < kRows || kc < 1) return false;
  for (int k0 = 0; k0 < depth; k0 += static_cast<int>(kc)) {
    const int kb = std::min(static_cast<int>(kc), depth - k0);
    const float* Bb = B + static_cast<size_t>(k0) * ldb;
    const auto col = [Bb, ldb](int j, int i) { return Bb[j + static_cast<size_t>(ldb) * i]; };
    product64(A + static_cast<size_t>(k0) * kRows, kb, cols, col, [&](int j, const __m512* c) {
      float* o = C + static_cast<size_t>(j) * kRows;
      // Eigen adds a block as fma(sum, 1, C): the same single rounding as C + sum
      for (int p = 0; p < 4; ++p) _mm512_storeu_ps(o + 16 * p, _mm512_add_ps(_mm512_loadu_ps(o + 16 * p), c[p]));
    });
  }
  return true;
}

#else  // no AVX-512 (or another Eigen): callers use Eigen

bool available() { return false; }

void relu_layer(const float*, const float*, int, const float*, int, int, float*) {
  throw std::logic_error("kernels::relu_layer: not built (no AVX-512 or not Eigen 3.4); check kernels::available()");
}

void masked_layer(const float*, const float*, const float*, int, float*) {
  throw std::logic_error("kernels::masked_layer: not built (no AVX-512 or not Eigen 3.4); check kernels::available()");
}

bool add_product_bt(const float*, const float*, int, int, int, float*) { return false; }

#endif

}  // namespace kernels
}  // namespace hsbc
