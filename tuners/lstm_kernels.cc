#include "tuners/lstm_kernels.h"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>

// Vectors of 8 doubles (GCC/Clang vector extensions): one AVX-512 register,
// two AVX2 registers or four SSE2 registers, depending on the clone. Every
// operation on them is elementwise IEEE arithmetic, so all clones agree bit
// for bit.
#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
#define HRSG_LSTM_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define HRSG_LSTM_CLONES
#endif
// Vector arguments of inlined helpers never cross an ABI boundary.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace hrsg::tuners::lstm_kernels {
namespace {

constexpr int kW = 8;
typedef double Vd __attribute__((vector_size(kW * sizeof(double))));
typedef std::int64_t Vl __attribute__((vector_size(kW * sizeof(double))));

#define HRSG_INLINE inline __attribute__((always_inline))

HRSG_INLINE Vd Splat(double s) { return Vd{} + s; }  // (-0 becomes +0; only constants are splat)

HRSG_INLINE Vd Load(const double* p) {
  Vd v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
HRSG_INLINE void Store(double* p, Vd v) { std::memcpy(p, &v, sizeof v); }
// The first n < kW elements; the rest zero (lane loops, no library call).
HRSG_INLINE Vd LoadPartial(const double* p, std::ptrdiff_t n) {
  Vd v = Splat(0.0);
  for (std::ptrdiff_t l = 0; l < n; ++l) v[l] = p[l];
  return v;
}
HRSG_INLINE void StorePartial(double* p, Vd v, std::ptrdiff_t n) {
  for (std::ptrdiff_t l = 0; l < n; ++l) p[l] = v[l];
}

// exp(v): clamp to [-708, 709] (NaN passes through), v = n ln2 + r with n
// rounded to nearest by the 1.5 * 2^52 trick, |r| <= ln2 / 2 in two parts
// (Cody-Waite), degree-12 Taylor polynomial (truncation < 2e-16 relative),
// 2^n from the exponent bits. Max relative error ~3e-16 over the range.
HRSG_INLINE Vd VExp(Vd v) {
  const Vd lo = Splat(-708.0), hi = Splat(709.0);
  v = v < lo ? lo : v;
  v = v > hi ? hi : v;
  const Vd magic = Splat(0x1.8p52);
  const Vd t = v * 1.4426950408889634 + magic;
  const Vd n = t - magic;
  const Vd r = (v - n * 0.693145751953125) - n * 1.42860682030941723212e-6;
  Vd p = Splat(1.0 / 479001600.0);
  p = p * r + 1.0 / 39916800.0;
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  const Vl k = std::bit_cast<Vl>(t) - std::bit_cast<Vl>(magic);
  return p * std::bit_cast<Vd>((k + 1023) << 52);
}

HRSG_INLINE Vd VSigmoid(Vd x) { return 1.0 / (1.0 + VExp(-x)); }
HRSG_INLINE Vd VTanh(Vd x) { return 1.0 - 2.0 / (1.0 + VExp(2.0 * x)); }

// One chunk of CellForward (n <= kW elements at offset j).
HRSG_INLINE void CellChunk(std::ptrdiff_t hidden, std::ptrdiff_t j, std::ptrdiff_t n, double* z,
                           const double* c_prev, double* c, double* tanh_c, double* h) {
  double* zi = z + j;
  double* zf = z + hidden + j;
  double* zg = z + 2 * hidden + j;
  double* zo = z + 3 * hidden + j;
  const bool full = n == kW;
  const Vd i = VSigmoid(full ? Load(zi) : LoadPartial(zi, n));
  const Vd f = VSigmoid(full ? Load(zf) : LoadPartial(zf, n));
  const Vd g = VTanh(full ? Load(zg) : LoadPartial(zg, n));
  const Vd o = VSigmoid(full ? Load(zo) : LoadPartial(zo, n));
  Vd cell = i * g;
  if (c_prev != nullptr) cell = f * (full ? Load(c_prev + j) : LoadPartial(c_prev + j, n)) + cell;
  const Vd tc = VTanh(cell);
  const Vd hid = o * tc;
  if (full) {
    Store(zi, i), Store(zf, f), Store(zg, g), Store(zo, o);
    Store(c + j, cell), Store(tanh_c + j, tc), Store(h + j, hid);
  } else {
    StorePartial(zi, i, n), StorePartial(zf, f, n), StorePartial(zg, g, n), StorePartial(zo, o, n);
    StorePartial(c + j, cell, n), StorePartial(tanh_c + j, tc, n), StorePartial(h + j, hid, n);
  }
}

HRSG_INLINE void CellBackwardChunk(std::ptrdiff_t hidden, std::ptrdiff_t j, std::ptrdiff_t n, const double* a,
                                   const double* tanh_c, const double* c_prev, const double* dh, double* dc,
                                   double* dz) {
  const bool full = n == kW;
  auto load = [&](const double* p) { return full ? Load(p) : LoadPartial(p, n); };
  auto store = [&](double* p, Vd v) { full ? Store(p, v) : StorePartial(p, v, n); };
  const Vd i = load(a + j), f = load(a + hidden + j), g = load(a + 2 * hidden + j), o = load(a + 3 * hidden + j);
  const Vd tc = load(tanh_c + j);
  const Vd d_h = load(dh + j);
  Vd d_c = load(dc + j);
  d_c = d_c + d_h * o * (1.0 - tc * tc);
  store(dz + 3 * hidden + j, d_h * tc * o * (1.0 - o));
  store(dz + j, d_c * g * i * (1.0 - i));
  store(dz + 2 * hidden + j, d_c * i * (1.0 - g * g));
  if (c_prev != nullptr) {
    store(dz + hidden + j, d_c * load(c_prev + j) * f * (1.0 - f));
  } else {
    store(dz + hidden + j, Splat(0.0));
  }
  store(dc + j, d_c * f);
}

// C[r * 8 .. r * 8 + 8, 0 .. Cols) += A B for an (8 Rows) x Cols block, p ascending:
// Rows * Cols independent accumulator chains in registers.
template <int Rows, int Cols>
HRSG_INLINE void GemmBlock(std::ptrdiff_t k, const double* a, std::ptrdiff_t lda, const double* b,
                           std::ptrdiff_t b_row, std::ptrdiff_t b_col, double* c, std::ptrdiff_t ldc) {
  Vd acc[Rows][Cols];
#pragma GCC unroll 8
  for (int q = 0; q < Cols; ++q) {
#pragma GCC unroll 8
    for (int r = 0; r < Rows; ++r) acc[r][q] = Load(c + q * ldc + r * kW);
  }
  for (std::ptrdiff_t p = 0; p < k; ++p) {
    const double* ap = a + p * lda;
    const double* bp = b + p * b_row;
    Vd av[Rows];
#pragma GCC unroll 8
    for (int r = 0; r < Rows; ++r) av[r] = Load(ap + r * kW);
#pragma GCC unroll 8
    for (int q = 0; q < Cols; ++q) {
      const double bv = bp[q * b_col];
#pragma GCC unroll 8
      for (int r = 0; r < Rows; ++r) acc[r][q] = acc[r][q] + av[r] * bv;
    }
  }
#pragma GCC unroll 8
  for (int q = 0; q < Cols; ++q) {
#pragma GCC unroll 8
    for (int r = 0; r < Rows; ++r) Store(c + q * ldc + r * kW, acc[r][q]);
  }
}

// The same for rows [i0, m) (fewer than 8) and Cols columns, in scalars.
template <int Cols>
HRSG_INLINE void GemmTailRows(std::ptrdiff_t i0, std::ptrdiff_t m, std::ptrdiff_t k, const double* a,
                              std::ptrdiff_t lda, const double* b, std::ptrdiff_t b_row, std::ptrdiff_t b_col,
                              double* c, std::ptrdiff_t ldc) {
  double acc[kW][Cols];
  const std::ptrdiff_t rows = m - i0;
  for (std::ptrdiff_t r = 0; r < rows; ++r) {
    for (int q = 0; q < Cols; ++q) acc[r][q] = c[q * ldc + i0 + r];
  }
  for (std::ptrdiff_t p = 0; p < k; ++p) {
    const double* ap = a + p * lda + i0;
    const double* bp = b + p * b_row;
    for (std::ptrdiff_t r = 0; r < rows; ++r) {
#pragma GCC unroll 8
      for (int q = 0; q < Cols; ++q) acc[r][q] = acc[r][q] + ap[r] * bp[q * b_col];
    }
  }
  for (std::ptrdiff_t r = 0; r < rows; ++r) {
    for (int q = 0; q < Cols; ++q) c[q * ldc + i0 + r] = acc[r][q];
  }
}

}  // namespace

HRSG_LSTM_CLONES
void GemmAccumulate(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const double* a, std::ptrdiff_t lda,
                    const double* b, std::ptrdiff_t b_row, std::ptrdiff_t b_col, double* c, std::ptrdiff_t ldc) {
  std::ptrdiff_t j = 0;
  // Four columns at a time: each load of A feeds four accumulators.
  for (; j + 4 <= n; j += 4) {
    const double* bj = b + j * b_col;
    double* cj = c + j * ldc;
    std::ptrdiff_t i = 0;
    for (; i + 2 * kW <= m; i += 2 * kW) GemmBlock<2, 4>(k, a + i, lda, bj, b_row, b_col, cj + i, ldc);
    for (; i + kW <= m; i += kW) GemmBlock<1, 4>(k, a + i, lda, bj, b_row, b_col, cj + i, ldc);
    if (i < m) GemmTailRows<4>(i, m, k, a, lda, bj, b_row, b_col, cj, ldc);
  }
  // Remaining columns (all of a matrix-vector product): 32 rows at a time,
  // four independent chains.
  for (; j < n; ++j) {
    const double* bj = b + j * b_col;
    double* cj = c + j * ldc;
    std::ptrdiff_t i = 0;
    for (; i + 4 * kW <= m; i += 4 * kW) GemmBlock<4, 1>(k, a + i, lda, bj, b_row, b_col, cj + i, ldc);
    for (; i + kW <= m; i += kW) GemmBlock<1, 1>(k, a + i, lda, bj, b_row, b_col, cj + i, ldc);
    if (i < m) GemmTailRows<1>(i, m, k, a, lda, bj, b_row, b_col, cj, ldc);
  }
}

HRSG_LSTM_CLONES
void GemvAccumulate(std::ptrdiff_t m, std::ptrdiff_t k, const double* a, std::ptrdiff_t lda, const double* x,
                    double* c, bool descending) {
  // The row blocks of GemmAccumulate's matrix-vector path (32 rows, then 8,
  // then the scalar tail), visited first to last or last to first.
  const std::ptrdiff_t n32 = m / (4 * kW);
  const std::ptrdiff_t n8 = (m - n32 * 4 * kW) / kW;
  const std::ptrdiff_t tail = n32 * 4 * kW + n8 * kW;
  auto block32 = [&](std::ptrdiff_t q) {
    const std::ptrdiff_t i = q * 4 * kW;
    GemmBlock<4, 1>(k, a + i, lda, x, 1, 0, c + i, m);
  };
  auto block8 = [&](std::ptrdiff_t q) {
    const std::ptrdiff_t i = n32 * 4 * kW + q * kW;
    GemmBlock<1, 1>(k, a + i, lda, x, 1, 0, c + i, m);
  };
  if (!descending) {
    for (std::ptrdiff_t q = 0; q < n32; ++q) block32(q);
    for (std::ptrdiff_t q = 0; q < n8; ++q) block8(q);
    if (tail < m) GemmTailRows<1>(tail, m, k, a, lda, x, 1, 0, c, m);
  } else {
    if (tail < m) GemmTailRows<1>(tail, m, k, a, lda, x, 1, 0, c, m);
    for (std::ptrdiff_t q = n8 - 1; q >= 0; --q) block8(q);
    for (std::ptrdiff_t q = n32 - 1; q >= 0; --q) block32(q);
  }
}

HRSG_LSTM_CLONES
void CellForward(std::ptrdiff_t hidden, double* z, const double* c_prev, double* c, double* tanh_c, double* h) {
  std::ptrdiff_t j = 0;
  for (; j + kW <= hidden; j += kW) CellChunk(hidden, j, kW, z, c_prev, c, tanh_c, h);
  if (j < hidden) CellChunk(hidden, j, hidden - j, z, c_prev, c, tanh_c, h);
}

HRSG_LSTM_CLONES
void CellBackward(std::ptrdiff_t hidden, const double* a, const double* tanh_c, const double* c_prev,
                  const double* dh, double* dc, double* dz) {
  std::ptrdiff_t j = 0;
  for (; j + kW <= hidden; j += kW) CellBackwardChunk(hidden, j, kW, a, tanh_c, c_prev, dh, dc, dz);
  if (j < hidden) CellBackwardChunk(hidden, j, hidden - j, a, tanh_c, c_prev, dh, dc, dz);
}

void Exp(std::ptrdiff_t n, const double* x, double* y) {
  for (std::ptrdiff_t j = 0; j < n; j += kW) {
    const std::ptrdiff_t cnt = std::min<std::ptrdiff_t>(kW, n - j);
    StorePartial(y + j, VExp(LoadPartial(x + j, cnt)), cnt);
  }
}

}  // namespace hrsg::tuners::lstm_kernels
