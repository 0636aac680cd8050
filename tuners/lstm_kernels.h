#pragma once
/// @file Inner kernels of the LSTM network (internal to tuners/lstm_network.cc).
///
/// Each kernel is compiled for AVX-512F, AVX2 and baseline x86-64, picked once
/// at load time (GCC target_clones); other compilers/targets get the portable
/// version only. The results do not depend on the version picked: every
/// kernel is a fixed sequence of IEEE additions, multiplications and divisions
/// per output element (vectorised across independent elements, never across a
/// sum), FMA contraction is off project-wide, and the exponential is our own
/// polynomial, not libm's.

#include <cstddef>

namespace hrsg::tuners::lstm_kernels {

/// C[:, j] += sum_{p = 0..k-1} A[:, p] * B(p, j)  (p ascending, for every element),
/// A column-major m x k with leading dimension lda, B(p, j) = b[p * b_row + j * b_col],
/// C column-major m x n with leading dimension ldc.
void GemmAccumulate(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const double* a, std::ptrdiff_t lda,
                    const double* b, std::ptrdiff_t b_row, std::ptrdiff_t b_col, double* c, std::ptrdiff_t ldc);

/// C[:, j] = init + sum_{p = 0..k-1} A[:, p] * B(p, j) for every column j: GemmAccumulate
/// with every column of C starting from the one column `init` [m] (the same
/// sums as copying init into each column first, without the copies).
void GemmFrom(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const double* init, const double* a,
              std::ptrdiff_t lda, const double* b, std::ptrdiff_t b_row, std::ptrdiff_t b_col, double* c,
              std::ptrdiff_t ldc);

/// c += A x for one column (GemmAccumulate with n = 1, b_row = 1, ldc = m: the
/// same sums, p ascending for every element), A column-major m x k with
/// leading dimension lda. `descending` visits the row blocks last to first:
/// a recurrence that alternates the direction from one step to the next finds
/// the part of A it touched last still in L1 when A is larger than L1
/// (LRU keeps the most recent lines; a repeated sweep in one direction evicts
/// every line before its reuse).
void GemvAccumulate(std::ptrdiff_t m, std::ptrdiff_t k, const double* a, std::ptrdiff_t lda, const double* x,
                    double* c, bool descending);

/// One LSTM cell step for one column: z [4H] holds the pre-activations
/// (i, f, g, o) on entry and the activated gates on exit;
///   c = f * c_prev + i * g  (c_prev null: c = i * g),  tanh_c = tanh(c),  h = o * tanh_c.
/// sigma(x) = 1 / (1 + exp(-x)), tanh(x) = 1 - 2 / (1 + exp(2 x)), exp to ~1 ulp.
void CellForward(std::ptrdiff_t hidden, double* z, const double* c_prev, double* c, double* tanh_c, double* h);

/// CellForward's c and h, bit for bit, for `columns` columns (column q's
/// pre-activations at z + q ldz, its states at c_prev, c and h + q hidden;
/// c_prev null: every column's first step), for inference: the activated
/// gates and tanh(c), which only backpropagation needs, are not written and
/// z is left as it was.
void CellForwardInfer(std::ptrdiff_t hidden, std::ptrdiff_t columns, const double* z, std::ptrdiff_t ldz,
                      const double* c_prev, double* c, double* h);

/// Backward of CellForward for one column, given the activated gates `a` [4H],
/// tanh_c, c_prev (null at the first step), dL/dh (dh) and the carried dL/dc
/// (dc, in/out). Writes dL/dz to dz [4H] and leaves dc = dL/dc_prev:
///   dc += dh o (1 - tanh_c^2),  dz_o = dh tanh_c o (1 - o),  dz_i = dc g i (1 - i),
///   dz_g = dc i (1 - g^2),  dz_f = dc c_prev f (1 - f),  dc *= f.
void CellBackward(std::ptrdiff_t hidden, const double* a, const double* tanh_c, const double* c_prev,
                  const double* dh, double* dc, double* dz);

/// y[k] = exp(x[k]) with the kernels' exponential (for tests).
void Exp(std::ptrdiff_t n, const double* x, double* y);

}  // namespace hrsg::tuners::lstm_kernels
