// AVX-512 products of the dense layers (common/include/l2f/nn/dense_kernel.hpp).
#include "l2f/nn/dense_kernel.hpp"

#include <stdexcept>

#if defined(__AVX512F__)
#include <immintrin.h>

#include <Eigen/Core>

// Eigen's packet tanh builds its comparison masks on _mm512_undefined_ps(), which GCC 12 reports
// as used uninitialized once inlined here; every lane of the result is defined.
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace l2f::nn::dense {

#if defined(__AVX512F__)
namespace {

constexpr int kLanes = 16;
// Rows of C per register block: four registers of 16, the hidden width of the paper's networks.
constexpr int kBlockRows = 4 * kLanes;
// Columns of C per register block: 4 x 6 accumulators, 4 for a column of A and one broadcast
// fill 29 of the 32 registers.
constexpr int kBlockColumns = 6;

// One block of C: R registers of rows (the last masked by `last_mask`) x NR columns; with Tanh,
// each accumulator goes through Eigen's own packet tanh before it is stored (the function, and so
// the bits, of Eigen's coefficient-wise tanh over whole packets).
template <bool Tanh, int R, int NR>
inline void block(int k, const float* a, std::ptrdiff_t lda, const float* b, std::ptrdiff_t b_row_stride,
                  std::ptrdiff_t b_column_stride, const float* bias, float* c, std::ptrdiff_t ldc,
                  __mmask16 last_mask) {
  __mmask16 mask[R];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) mask[r] = r == R - 1 ? last_mask : __mmask16(0xFFFF);
  __m512 accumulator[R][NR];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
    const __m512 init = bias != nullptr ? _mm512_maskz_loadu_ps(mask[r], bias + r * kLanes) : _mm512_setzero_ps();
#pragma GCC unroll 8
    for (int j = 0; j < NR; ++j) accumulator[r][j] = init;
  }
  for (int i = 0; i < k; ++i) {
    __m512 column[R];
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) column[r] = _mm512_maskz_loadu_ps(mask[r], a + i * lda + r * kLanes);
    const float* b_row = b + i * b_row_stride;
#pragma GCC unroll 8
    for (int j = 0; j < NR; ++j) {
      const __m512 coefficient = _mm512_set1_ps(b_row[j * b_column_stride]);
#pragma GCC unroll 8
      for (int r = 0; r < R; ++r) accumulator[r][j] = _mm512_fmadd_ps(column[r], coefficient, accumulator[r][j]);
    }
  }
#pragma GCC unroll 8
  for (int j = 0; j < NR; ++j)
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      if constexpr (Tanh) accumulator[r][j] = Eigen::internal::ptanh<Eigen::internal::Packet16f>(accumulator[r][j]);
      _mm512_mask_storeu_ps(c + j * ldc + r * kLanes, mask[r], accumulator[r][j]);
    }
}

// All columns of one panel of up to 64 rows.
template <bool Tanh, int R>
void panel(int n, int k, const float* a, std::ptrdiff_t lda, const float* b, std::ptrdiff_t b_row_stride,
           std::ptrdiff_t b_column_stride, const float* bias, float* c, std::ptrdiff_t ldc, __mmask16 last_mask) {
  int j = 0;
  for (; j + kBlockColumns <= n; j += kBlockColumns)
    block<Tanh, R, kBlockColumns>(k, a, lda, b + j * b_column_stride, b_row_stride, b_column_stride, bias,
                                  c + j * ldc, ldc, last_mask);
  const float* bj = b + j * b_column_stride;
  float* cj = c + j * ldc;
  switch (n - j) {
    case 5: block<Tanh, R, 5>(k, a, lda, bj, b_row_stride, b_column_stride, bias, cj, ldc, last_mask); break;
    case 4: block<Tanh, R, 4>(k, a, lda, bj, b_row_stride, b_column_stride, bias, cj, ldc, last_mask); break;
    case 3: block<Tanh, R, 3>(k, a, lda, bj, b_row_stride, b_column_stride, bias, cj, ldc, last_mask); break;
    case 2: block<Tanh, R, 2>(k, a, lda, bj, b_row_stride, b_column_stride, bias, cj, ldc, last_mask); break;
    case 1: block<Tanh, R, 1>(k, a, lda, bj, b_row_stride, b_column_stride, bias, cj, ldc, last_mask); break;
    default: break;
  }
}

// The panel of 1-4 registers of rows.
using Panel = void (*)(int, int, const float*, std::ptrdiff_t, const float*, std::ptrdiff_t, std::ptrdiff_t,
                       const float*, float*, std::ptrdiff_t, __mmask16);
constexpr Panel kPanels[2][4] = {{panel<false, 1>, panel<false, 2>, panel<false, 3>, panel<false, 4>},
                                  {panel<true, 1>, panel<true, 2>, panel<true, 3>, panel<true, 4>}};

}  // namespace

void multiply(int m, int n, int k, const float* a, std::ptrdiff_t lda, const float* b, std::ptrdiff_t b_row_stride,
              std::ptrdiff_t b_column_stride, const float* bias, float* c, std::ptrdiff_t ldc, Epilogue epilogue) {
  if (m < 1 || n < 1 || k < 1 || lda < m || ldc < m)
    throw std::invalid_argument("dense::multiply: empty operand or leading dimension below the rows");
  for (int first = 0; first < m; first += kBlockRows) {
    const int rows = m - first < kBlockRows ? m - first : kBlockRows;
    const int registers = (rows + kLanes - 1) / kLanes;
    const int last_rows = rows - (registers - 1) * kLanes;
    const auto last_mask = static_cast<__mmask16>((1u << last_rows) - 1u);
    const float* a_panel = a + first;
    const float* bias_panel = bias != nullptr ? bias + first : nullptr;
    float* c_panel = c + first;
    const Panel run_panel = kPanels[epilogue == Epilogue::kTanh ? 1 : 0][registers - 1];
    run_panel(n, k, a_panel, lda, b, b_row_stride, b_column_stride, bias_panel, c_panel, ldc, last_mask);
  }
}

#else

void multiply(int, int, int, const float*, std::ptrdiff_t, const float*, std::ptrdiff_t, std::ptrdiff_t, const float*,
              float*, std::ptrdiff_t, Epilogue) {
  throw std::logic_error("dense::multiply: built without AVX-512 (dense::kAvailable is false)");
}

#endif

}  // namespace l2f::nn::dense
