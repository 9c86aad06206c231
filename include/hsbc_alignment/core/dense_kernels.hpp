#pragma once
// Kernels for the reward networks' 64-wide layers (the MPPI reward evaluation and the trainer's passes).
//
// Each computes a 64 x n product with its epilogue (bias and ReLU, the ReLU derivative's mask, or the addition to a
// gradient) in one pass over the output, reading both operands as they are stored (no packing) and writing every
// column once, where Eigen's product zero-fills the output, packs both operands, multiplies, and a second pass adds
// the bias and clamps.
//
// Bitwise equal to the Eigen expressions they replace (Eigen 3.4, float, AVX-512): every output element is summed
// in the order Eigen's block-panel kernel sums it (one fused multiply-add chain over k; for rows 48-63 of the
// columns that fill whole groups of 4, the even and the odd k in two chains added at the end, as its one-packet
// micro-kernel does). test_reward_ensemble checks the equality over many column counts, so a session gives the same
// results, bit for bit, with or without them. Built only where Eigen 3.4 vectorises with AVX-512 (HSBC_NATIVE on a
// CPU that has it); available() says so, and callers otherwise use Eigen.
namespace hsbc {
namespace kernels {

/// Rows of every kernel's output (the reward networks' hidden width they serve).
constexpr int kRows = 64;

/// True when this build has the kernels.
bool available();

/// out = max(0, W x + b) (Eigen: `out.noalias() = W * x; out = (out.colwise() + b).cwiseMax(0.f);`).
/// W: 64 x k column-major; b: 64; x: k x n, column j at x + j * ldx; out: 64 x n, contiguous columns. n >= 2 (a single
/// column is a matrix-vector product in Eigen, summed in another order). Only when available().
void relu_layer(const float* W, const float* b, int k, const float* x, int ldx, int n, float* out);

/// out = (mask > 0) ? Wt x : 0 (Eigen: `out.noalias() = W.transpose() * x; out = (mask.array() > 0.f).select(out,
/// 0.f);` with Wt = W transposed, 64 x 64 column-major). x, mask, out: 64 x n, contiguous columns; n >= 2.
/// Only when available().
void masked_layer(const float* Wt, const float* x, const float* mask, int n, float* out);

/// C += A B^T (Eigen: `C.noalias() += A * B.transpose();`), a gradient's sum over states: C: 64 x cols, contiguous
/// columns; A: 64 x depth, contiguous columns; B: cols x depth, B(j, i) at B[j + ldb * i]. The depth is summed in the
/// blocks Eigen's product uses for these sizes on this machine's caches, each block's sum added to C as Eigen adds it.
/// Returns false, leaving C alone, where that blocking would not keep the 64 rows together, for a single column
/// (Eigen's matrix-vector path) and in a build without the kernels: then use Eigen.
bool add_product_bt(const float* A, const float* B, int ldb, int cols, int depth, float* C);

}  // namespace kernels
}  // namespace hsbc
