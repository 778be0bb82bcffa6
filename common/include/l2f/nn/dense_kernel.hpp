// Float products of the dense layers (l2f::nn::Mlp<float>), written for their shapes: a layer
// of 64 outputs holds its whole output column in four AVX-512 registers, so each column of the
// product is one chain of fused multiply-adds over the inner dimension, with the weights read
// straight from their column-major storage and no packing of either operand. At the paper's
// shapes (hidden width 64, batch 128-256) this runs at 1.4-1.8x Eigen's GEMM
// (bench/bench_learner.cpp reports both; README "Performance").
//
// Every coefficient of the result is computed by the same chain whatever the column count, the
// column's position or the row's position in its register block: a column's bits depend only on
// that column's operands. That is what lets the TD3 update split a minibatch into shares
// (learner/include/l2f/learner/td3.hpp) and still get the bits of the whole.
//
// Without AVX-512 (a build for another CPU) kAvailable is false and Mlp uses Eigen's products.
#pragma once

#include <cstddef>

namespace l2f::nn::dense {

#if defined(__AVX512F__)
inline constexpr bool kAvailable = true;
#else
inline constexpr bool kAvailable = false;
#endif

// Below this many rows of the result, the kernel's registers would be mostly empty (the critic's
// one output, the actor's four): Mlp keeps Eigen's product there.
inline constexpr int kMinimumRows = 16;

// What is applied to each coefficient before it is stored: nothing, or tanh as Eigen's
// coefficient-wise tanh computes it over whole packets (the hidden layers' activation fused into
// the product, which saves a pass over the layer's output).
enum class Epilogue { kNone, kTanh };

// C = init + A B, all column-major: C (m x n, leading dimension ldc), A (m x k, lda), and B
// (k x n) whose element (i, j) is b[i * b_row_stride + j * b_column_stride]: (1, ldb) for a
// column-major B, (ldb, 1) for the transpose of a column-major (n x k) matrix. init is bias[r]
// in row r when `bias` is not null, else zero. Each C(r, j) is
// fma(A(r, k-1), B(k-1, j), ... fma(A(r, 0), B(0, j), init)), then the epilogue's function of
// it. Requires kAvailable, m, n, k >= 1.
void multiply(int m, int n, int k, const float* a, std::ptrdiff_t lda, const float* b,
              std::ptrdiff_t b_row_stride, std::ptrdiff_t b_column_stride, const float* bias, float* c,
              std::ptrdiff_t ldc, Epilogue epilogue = Epilogue::kNone);

}  // namespace l2f::nn::dense
