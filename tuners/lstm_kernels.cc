#include "tuners/lstm_kernels.h"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <vector>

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

// VExp of U vectors in place: the same operations on each, written in
// lockstep (operation by operation across the U vectors) so that the
// instruction stream interleaves U independent chains. Written one after the
// other, each chain of ~30 dependent operations fills the FP scheduler before
// the next one starts, and the units wait on latency.
template <int U>
HRSG_INLINE void VExpN(Vd (&v)[U]) {
  const Vd lo = Splat(-708.0), hi = Splat(709.0);
  const Vd magic = Splat(0x1.8p52);
  Vd t[U], r[U], p[U];
#pragma GCC unroll 8
  for (int u = 0; u < U; ++u) {
    Vd x = v[u] < lo ? lo : v[u];
    x = x > hi ? hi : x;
    t[u] = x * 1.4426950408889634 + magic;
    const Vd n = t[u] - magic;
    r[u] = (x - n * 0.693145751953125) - n * 1.42860682030941723212e-6;
    p[u] = Splat(1.0 / 479001600.0);
  }
  constexpr double kC[] = {1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0, 1.0 / 5040.0,
                           1.0 / 720.0,      1.0 / 120.0,     1.0 / 24.0,     1.0 / 6.0,     0.5,
                           1.0,              1.0};
#pragma GCC unroll 16
  for (double c : kC) {
#pragma GCC unroll 8
    for (int u = 0; u < U; ++u) p[u] = p[u] * r[u] + c;
  }
#pragma GCC unroll 8
  for (int u = 0; u < U; ++u) {
    const Vl k = std::bit_cast<Vl>(t[u]) - std::bit_cast<Vl>(magic);
    v[u] = p[u] * std::bit_cast<Vd>((k + 1023) << 52);
  }
}

// One vector of work: the kW elements (n < kW: the first n) at offset o.
// Where a range is at least kW long and kW does not divide it, its last job
// overlaps the one before it (ending exactly at the range's end), so no
// partial vector is loaded; the overlapping lanes are computed twice, from
// the same inputs with the same operations, and written twice with the same
// value (the kernels below never compute in place).
struct Job {
  std::ptrdiff_t o;
  std::ptrdiff_t n;
};

// Appends the jobs covering [a, b) to `jobs` (at index `count`).
HRSG_INLINE std::size_t CoverRange(std::ptrdiff_t a, std::ptrdiff_t b, Job* jobs, std::size_t count) {
  if (b - a < kW) {
    if (b > a) jobs[count++] = {a, b - a};
    return count;
  }
  std::ptrdiff_t j = a;
  for (; j + kW <= b; j += kW) jobs[count++] = {j, kW};
  if (j < b) jobs[count++] = {b - kW, kW};
  return count;
}

HRSG_INLINE Vd LoadJob(const double* p, const Job& job) {
  return job.n == kW ? Load(p + job.o) : LoadPartial(p + job.o, job.n);
}
HRSG_INLINE void StoreJob(double* p, const Job& job, Vd v) {
  job.n == kW ? Store(p + job.o, v) : StorePartial(p + job.o, v, job.n);
}

// Per-call scratch of the cell kernel: the activated gates and the job lists.
struct CellScratch {
  std::vector<double> act;
  std::vector<Job> gate_jobs, cell_jobs;
  std::ptrdiff_t hidden{-1};
};

// Activated gates of U jobs, from z into act, the U exponentials in lockstep.
// sigma(x) = 1 / d with d = 1 + exp(-x) (lanes of the i, f and o blocks),
// tanh(x) = 1 - 2 / d with d = 1 + exp(2 x) (the g block [2H, 3H)). As one
// formula per job, exact in both cases: d = 1 + exp(s x) with s = -1 or 2,
// then a + b (m / d) with (a, b, m) = (0, 1, 1) or (1, -1, 2).
template <int U>
HRSG_INLINE void ActivateJobs(std::ptrdiff_t hidden, const Job* jobs, const double* z, double* act) {
  Vd x[U];
  double s[U], m[U], a[U], b[U];
#pragma GCC unroll 8
  for (int u = 0; u < U; ++u) {
    const bool tanh = jobs[u].o >= 2 * hidden && jobs[u].o < 3 * hidden;
    s[u] = tanh ? 2.0 : -1.0;
    m[u] = tanh ? 2.0 : 1.0;
    a[u] = tanh ? 1.0 : 0.0;
    b[u] = tanh ? -1.0 : 1.0;
    x[u] = LoadJob(z, jobs[u]) * s[u];
  }
  VExpN(x);
#pragma GCC unroll 8
  for (int u = 0; u < U; ++u) Store(act + jobs[u].o, a[u] + b[u] * (m[u] / (1.0 + x[u])));
}

// The cell update of U jobs of hidden units: c = f c_prev + i g (c_prev null:
// c = i g), tanh_c = tanh(c) = 1 - 2 / (1 + exp(2 c)), h = o tanh_c.
template <int U, bool StoreTanh>
HRSG_INLINE void UpdateJobs(std::ptrdiff_t hidden, const Job* jobs, const double* act, const double* c_prev,
                            double* c, double* tanh_c, double* h) {
  Vd cell[U], e[U];
#pragma GCC unroll 8
  for (int u = 0; u < U; ++u) {
    const std::ptrdiff_t o = jobs[u].o;
    cell[u] = Load(act + o) * Load(act + 2 * hidden + o);
    if (c_prev != nullptr) cell[u] = Load(act + hidden + o) * LoadJob(c_prev, jobs[u]) + cell[u];
    e[u] = 2.0 * cell[u];
  }
  VExpN(e);
#pragma GCC unroll 8
  for (int u = 0; u < U; ++u) {
    const Vd tc = 1.0 - 2.0 / (1.0 + e[u]);
    StoreJob(c, jobs[u], cell[u]);
    if (StoreTanh) StoreJob(tanh_c, jobs[u], tc);
    StoreJob(h, jobs[u], Load(act + 3 * hidden + jobs[u].o) * tc);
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
// Rows * Cols independent accumulator chains in registers. With `init`
// non-null every column starts from init (the block's rows of one column)
// instead of from C.
template <int Rows, int Cols>
HRSG_INLINE void GemmBlock(std::ptrdiff_t k, const double* a, std::ptrdiff_t lda, const double* b,
                           std::ptrdiff_t b_row, std::ptrdiff_t b_col, double* c, std::ptrdiff_t ldc,
                           const double* init) {
  Vd acc[Rows][Cols];
#pragma GCC unroll 8
  for (int q = 0; q < Cols; ++q) {
#pragma GCC unroll 8
    for (int r = 0; r < Rows; ++r) acc[r][q] = Load(init != nullptr ? init + r * kW : c + q * ldc + r * kW);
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
                              double* c, std::ptrdiff_t ldc, const double* init) {
  double acc[kW][Cols];
  const std::ptrdiff_t rows = m - i0;
  for (std::ptrdiff_t r = 0; r < rows; ++r) {
    for (int q = 0; q < Cols; ++q) acc[r][q] = init != nullptr ? init[i0 + r] : c[q * ldc + i0 + r];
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

// GemmBlock<Rows, 1> for a run-time Rows in [1, 8].
HRSG_INLINE void ColumnBlock(int rows, std::ptrdiff_t k, const double* a, std::ptrdiff_t lda, const double* b,
                             std::ptrdiff_t b_row, double* c, const double* init) {
  switch (rows) {
    case 1: return GemmBlock<1, 1>(k, a, lda, b, b_row, 0, c, 0, init);
    case 2: return GemmBlock<2, 1>(k, a, lda, b, b_row, 0, c, 0, init);
    case 3: return GemmBlock<3, 1>(k, a, lda, b, b_row, 0, c, 0, init);
    case 4: return GemmBlock<4, 1>(k, a, lda, b, b_row, 0, c, 0, init);
    case 5: return GemmBlock<5, 1>(k, a, lda, b, b_row, 0, c, 0, init);
    case 6: return GemmBlock<6, 1>(k, a, lda, b, b_row, 0, c, 0, init);
    case 7: return GemmBlock<7, 1>(k, a, lda, b, b_row, 0, c, 0, init);
    default: return GemmBlock<8, 1>(k, a, lda, b, b_row, 0, c, 0, init);
  }
}

// c += A b for one column: the m / 8 full vectors of rows in as few blocks of
// at most 8 vectors as there can be, of even width (200 rows: 6, 6, 6, 7), so
// that every block has ~6 or more independent accumulator chains (the adds'
// latency is hidden) and none is left with one; then the scalar tail of
// m % 8 rows. `descending` visits them last to first.
HRSG_INLINE void ColumnPanel(std::ptrdiff_t m, std::ptrdiff_t k, const double* a, std::ptrdiff_t lda,
                             const double* b, std::ptrdiff_t b_row, double* c, bool descending,
                             const double* init) {
  const std::ptrdiff_t nv = m / kW;
  const std::ptrdiff_t nb = (nv + 7) / 8;
  const std::ptrdiff_t tail = nv * kW;
  if (descending && tail < m) GemmTailRows<1>(tail, m, k, a, lda, b, b_row, 0, c, m, init);
  for (std::ptrdiff_t s = 0; s < nb; ++s) {
    // Block q covers vectors [q nv / nb, (q + 1) nv / nb).
    const std::ptrdiff_t q = descending ? nb - 1 - s : s;
    const std::ptrdiff_t v0 = q * nv / nb, v1 = (q + 1) * nv / nb;
    ColumnBlock(static_cast<int>(v1 - v0), k, a + v0 * kW, lda, b, b_row, c + v0 * kW,
                init != nullptr ? init + v0 * kW : nullptr);
  }
  if (!descending && tail < m) GemmTailRows<1>(tail, m, k, a, lda, b, b_row, 0, c, m, init);
}

// C += A B for Cols columns (Cols >= 2): 16 rows at a time (2 x Cols
// accumulator chains), then 8, then the scalar tail.
template <int Cols>
HRSG_INLINE void Panel(std::ptrdiff_t m, std::ptrdiff_t k, const double* a, std::ptrdiff_t lda, const double* b,
                       std::ptrdiff_t b_row, std::ptrdiff_t b_col, double* c, std::ptrdiff_t ldc, const double* init) {
  std::ptrdiff_t i = 0;
  for (; i + 2 * kW <= m; i += 2 * kW)
    GemmBlock<2, Cols>(k, a + i, lda, b, b_row, b_col, c + i, ldc, init != nullptr ? init + i : nullptr);
  for (; i + kW <= m; i += kW)
    GemmBlock<1, Cols>(k, a + i, lda, b, b_row, b_col, c + i, ldc, init != nullptr ? init + i : nullptr);
  if (i < m) GemmTailRows<Cols>(i, m, k, a, lda, b, b_row, b_col, c, ldc, init);
}

}  // namespace

namespace {

HRSG_INLINE void GemmImpl(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const double* a, std::ptrdiff_t lda,
                          const double* b, std::ptrdiff_t b_row, std::ptrdiff_t b_col, double* c, std::ptrdiff_t ldc,
                          const double* init) {
  // Six columns at a time (each load of A feeds six accumulators; a 30-step
  // window is five panels), then the 1 to 5 columns left as one panel.
  // (No lambdas in these functions: a lambda is not cloned with its
  // target_clones caller and would run the baseline code.)
  std::ptrdiff_t j = 0;
  for (; j + 6 <= n; j += 6) Panel<6>(m, k, a, lda, b + j * b_col, b_row, b_col, c + j * ldc, ldc, init);
  const double* bj = b + j * b_col;
  double* cj = c + j * ldc;
  switch (n - j) {
    case 5: Panel<5>(m, k, a, lda, bj, b_row, b_col, cj, ldc, init); break;
    case 4: Panel<4>(m, k, a, lda, bj, b_row, b_col, cj, ldc, init); break;
    case 3: Panel<3>(m, k, a, lda, bj, b_row, b_col, cj, ldc, init); break;
    case 2: Panel<2>(m, k, a, lda, bj, b_row, b_col, cj, ldc, init); break;
    case 1: ColumnPanel(m, k, a, lda, bj, b_row, cj, false, init); break;
    default: break;
  }
}

}  // namespace

HRSG_LSTM_CLONES
void GemmAccumulate(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const double* a, std::ptrdiff_t lda,
                    const double* b, std::ptrdiff_t b_row, std::ptrdiff_t b_col, double* c, std::ptrdiff_t ldc) {
  GemmImpl(m, n, k, a, lda, b, b_row, b_col, c, ldc, nullptr);
}

HRSG_LSTM_CLONES
void GemmFrom(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const double* init, const double* a,
              std::ptrdiff_t lda, const double* b, std::ptrdiff_t b_row, std::ptrdiff_t b_col, double* c,
              std::ptrdiff_t ldc) {
  GemmImpl(m, n, k, a, lda, b, b_row, b_col, c, ldc, init);
}

HRSG_LSTM_CLONES
void GemvAccumulate(std::ptrdiff_t m, std::ptrdiff_t k, const double* a, std::ptrdiff_t lda, const double* x,
                    double* c, bool descending) {
  ColumnPanel(m, k, a, lda, x, 1, c, descending, nullptr);
}

namespace {

// Four jobs at a time (four exponentials in flight); a short last group
// repeats its last job, which only writes the same values again.
constexpr int kJobsInFlight = 4;

thread_local CellScratch tls_cell_scratch;

HRSG_INLINE CellScratch& CellScratchFor(std::ptrdiff_t hidden) {
  constexpr int U = kJobsInFlight;
  CellScratch& scratch = tls_cell_scratch;
  if (scratch.hidden != hidden) {
    const std::size_t most = static_cast<std::size_t>(4 * hidden / kW + 4 + U);
    scratch.act.assign(static_cast<std::size_t>(4 * hidden + kW), 0.0);
    scratch.gate_jobs.resize(most);
    scratch.cell_jobs.resize(most);
    std::size_t n = CoverRange(0, 2 * hidden, scratch.gate_jobs.data(), 0);
    n = CoverRange(2 * hidden, 3 * hidden, scratch.gate_jobs.data(), n);
    n = CoverRange(3 * hidden, 4 * hidden, scratch.gate_jobs.data(), n);
    for (; n % U != 0; ++n) scratch.gate_jobs[n] = scratch.gate_jobs[n - 1];
    scratch.gate_jobs.resize(n);
    n = CoverRange(0, hidden, scratch.cell_jobs.data(), 0);
    for (; n % U != 0; ++n) scratch.cell_jobs[n] = scratch.cell_jobs[n - 1];
    scratch.cell_jobs.resize(n);
    scratch.hidden = hidden;
  }
  return scratch;
}

// One column: the gates from z into the scratch, then the cell update.
template <bool StoreTanh>
HRSG_INLINE void CellColumn(std::ptrdiff_t hidden, CellScratch& scratch, const double* z, const double* c_prev,
                            double* c, double* tanh_c, double* h) {
  constexpr int U = kJobsInFlight;
  double* act = scratch.act.data();
  for (std::size_t q = 0; q < scratch.gate_jobs.size(); q += U) ActivateJobs<U>(hidden, &scratch.gate_jobs[q], z, act);
  for (std::size_t q = 0; q < scratch.cell_jobs.size(); q += U)
    UpdateJobs<U, StoreTanh>(hidden, &scratch.cell_jobs[q], act, c_prev, c, tanh_c, h);
}

}  // namespace

HRSG_LSTM_CLONES
void CellForward(std::ptrdiff_t hidden, double* z, const double* c_prev, double* c, double* tanh_c, double* h) {
  CellScratch& scratch = CellScratchFor(hidden);
  CellColumn<true>(hidden, scratch, z, c_prev, c, tanh_c, h);
  std::memcpy(z, scratch.act.data(), static_cast<std::size_t>(4 * hidden) * sizeof(double));
}

HRSG_LSTM_CLONES
void CellForwardInfer(std::ptrdiff_t hidden, std::ptrdiff_t columns, const double* z, std::ptrdiff_t ldz,
                      const double* c_prev, double* c, double* h) {
  CellScratch& scratch = CellScratchFor(hidden);
  for (std::ptrdiff_t q = 0; q < columns; ++q) {
    CellColumn<false>(hidden, scratch, z + q * ldz, c_prev != nullptr ? c_prev + q * hidden : nullptr,
                      c + q * hidden, nullptr, h + q * hidden);
  }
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
