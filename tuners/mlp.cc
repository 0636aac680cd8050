#include "tuners/mlp.h"

#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <type_traits>

#include <Eigen/Dense>

namespace hrsg::tuners {

namespace {

// tanh(x) = sign(x) * (-t / (2 + t)),  t = expm1(-2|x|),
// expm1(a) = 2^n expm1(r) + (2^n - 1),  a = n ln2 + r,  |r| <= ln2 / 2.
// Branch-free so that the loop vectorises (a min() or a ternary on doubles
// blocks GCC's if-conversion under -ftrapping-math): |x| is capped at 20, where
// tanh is 1 to double precision, by an integer compare of the bit patterns
// (non-negative doubles order like their bits). The cap maps NaN and Inf to 20;
// adding (x - x), which is 0 for finite x and NaN otherwise, makes the result
// NaN for a NaN or an infinite input, so the network's fault checks see it.
[[gnu::always_inline]] inline double TanhOne(double x) {
  constexpr double kShift = 6755399441055744.0;  // 1.5 * 2^52: round-to-nearest trick
  constexpr double kLog2e = 1.4426950408889634074;
  constexpr double kLn2Hi = 6.93147180369123816490e-01;  // fdlibm split of ln 2
  constexpr double kLn2Lo = 1.90821492927058770002e-10;
  constexpr std::uint64_t kSign = 0x8000000000000000ull;
  const std::uint64_t cap = std::bit_cast<std::uint64_t>(20.0);
  const std::uint64_t xb = std::bit_cast<std::uint64_t>(x);
  const std::uint64_t ab = xb & ~kSign;
  const std::uint64_t below = std::uint64_t{0} - ((ab - cap) >> 63);  // all ones if |x| < 20
  const double ax = std::bit_cast<double>((ab & below) | (cap & ~below));
  const double a = -2.0 * ax;
  const double kd = a * kLog2e + kShift;
  const double nd = kd - kShift;
  const double r = (a - nd * kLn2Hi) - nd * kLn2Lo;
  // expm1(r), Taylor to r^13 (truncation < 1e-17 relative on |r| <= 0.347).
  double p = 1.0 / 6227020800.0;
  p = p * r + 1.0 / 479001600.0;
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
  p = p * r;
  const std::uint64_t n_bits = std::bit_cast<std::uint64_t>(kd) - std::bit_cast<std::uint64_t>(kShift);
  const double two_n = std::bit_cast<double>((n_bits + 1023u) << 52);
  const double t = two_n * p + (two_n - 1.0);
  const double th = -t / (2.0 + t) + (x - x);
  return std::bit_cast<double>(std::bit_cast<std::uint64_t>(th) | (xb & kSign));
}

// ---------------------------------------------------------------- kernels
//
// The matrix work of one step, on fixed-width vectors of 64 bytes (GCC vector
// extensions: 8 doubles or 16 floats; one AVX-512 register, two AVX2 or four
// SSE2 registers). Each kernel is compiled for AVX-512F, AVX2 and baseline
// x86-64; the best one the CPU supports is picked once (like the target_clones
// of tuners/lstm_kernels.cc, but through a table so that a test can run every
// path: SetMlpKernelPath). The paths agree bit for bit: every operation on a
// vector is elementwise IEEE arithmetic, the order of every sum is fixed by
// this source (lane partial sums over 8 (16) consecutive inputs, then a fixed
// pairwise tree, then the scalar tail), FMA contraction is off project-wide
// (and the attributes do not enable FMA), and tanh is our own kernel.

// (GCC only, as tuners/lstm_kernels.cc: other compilers get the baseline path.)
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define HRSG_MLP_X86 1
#else
#define HRSG_MLP_X86 0
#endif
#define HRSG_MLP_INLINE inline __attribute__((always_inline))
// Vector arguments of the inlined helpers never cross an ABI boundary.
#pragma GCC diagnostic ignored "-Wpsabi"

// A logical vector of 64 bytes (8 doubles, 16 floats) held as Parts native
// vectors H of the path (1 for AVX-512, 2 for AVX2, 4 for SSE2), so that each
// path keeps it in registers while the arithmetic, lane for lane, is the same.
typedef double D16 __attribute__((vector_size(16)));
typedef double D32 __attribute__((vector_size(32)));
typedef double D64 __attribute__((vector_size(64)));
typedef float F16 __attribute__((vector_size(16)));
typedef float F32 __attribute__((vector_size(32)));
typedef float F64 __attribute__((vector_size(64)));

template <typename S, typename H>
struct LVec {
  using Scalar = S;
  static constexpr Eigen::Index kN = 64 / sizeof(S);  // logical lanes
  static constexpr int kParts = 64 / sizeof(H);
  H p[kParts];
};

template <typename V>
HRSG_MLP_INLINE V Zero() {
  V v;
  std::memset(&v.p[0], 0, sizeof v.p);
  return v;
}
// One copy per native vector, which the compiler turns into one vector load (store).
template <typename V>
HRSG_MLP_INLINE V Load(const typename V::Scalar* p) {
  V v;
  constexpr int lanes = static_cast<int>(V::kN) / V::kParts;
  for (int k = 0; k < V::kParts; ++k) std::memcpy(&v.p[k], p + k * lanes, sizeof v.p[k]);
  return v;
}
template <typename V>
HRSG_MLP_INLINE void Store(typename V::Scalar* p, const V& v) {
  constexpr int lanes = static_cast<int>(V::kN) / V::kParts;
  for (int k = 0; k < V::kParts; ++k) std::memcpy(p + k * lanes, &v.p[k], sizeof v.p[k]);
}
template <typename V>
HRSG_MLP_INLINE V Add(const V& a, const V& b) {
  V r;
  for (int k = 0; k < V::kParts; ++k) r.p[k] = a.p[k] + b.p[k];
  return r;
}
template <typename V>
HRSG_MLP_INLINE V Sub(const V& a, const V& b) {
  V r;
  for (int k = 0; k < V::kParts; ++k) r.p[k] = a.p[k] - b.p[k];
  return r;
}
template <typename V>
HRSG_MLP_INLINE V Mul(const V& a, const V& b) {
  V r;
  for (int k = 0; k < V::kParts; ++k) r.p[k] = a.p[k] * b.p[k];
  return r;
}
template <typename V>
HRSG_MLP_INLINE V Mul(const V& a, typename V::Scalar b) {
  V r;
  for (int k = 0; k < V::kParts; ++k) r.p[k] = a.p[k] * b;
  return r;
}
// Sum of the logical lanes, pairwise: halves added lane by lane until one is left.
template <typename V>
HRSG_MLP_INLINE typename V::Scalar HorizontalSum(const V& v) {
  using S = typename V::Scalar;
  constexpr Eigen::Index n = V::kN;
  S t[n];
  std::memcpy(t, &v.p[0], sizeof t);
  for (Eigen::Index w = n / 2; w >= 1; w /= 2)
    for (Eigen::Index l = 0; l < w; ++l) t[l] = t[l] + t[l + w];
  return t[0];
}

// Row i of a dense layer: the dot product of w (length in) with x in the
// fixed order (lane sums, pairwise tree, tail). With Update, each weight is
// first replaced by w - s x_old (the pending rank-1 update, see ApplySgd) and
// the dot product uses the new value. Rows are processed Rows at a time:
// independent chains, the same arithmetic per row.
template <typename V, int Rows, bool Update>
HRSG_MLP_INLINE void DotRows(Eigen::Index in, typename V::Scalar* w, const typename V::Scalar* x,
                             const typename V::Scalar* s, const typename V::Scalar* x_old,
                             typename V::Scalar* out) {
  using S = typename V::Scalar;
  constexpr Eigen::Index n = V::kN;
  const Eigen::Index chunks = in / n;
  V acc[Rows];
  S sr[Rows];
#pragma GCC unroll 8
  for (int q = 0; q < Rows; ++q) {
    acc[q] = Zero<V>();
    sr[q] = Update ? s[q] : S(0);
  }
  for (Eigen::Index c = 0; c < chunks; ++c) {
    const V xv = Load<V>(x + c * n);
    V xo = Zero<V>();
    if constexpr (Update) xo = Load<V>(x_old + c * n);
#pragma GCC unroll 8
    for (int q = 0; q < Rows; ++q) {
      S* p = w + q * in + c * n;
      V wv = Load<V>(p);
      if constexpr (Update) {
        wv = Sub(wv, Mul(xo, sr[q]));
        Store(p, wv);
      }
      acc[q] = Add(acc[q], Mul(wv, xv));
    }
  }
#pragma GCC unroll 8
  for (int q = 0; q < Rows; ++q) {
    S sum = HorizontalSum(acc[q]);
    S* p = w + q * in;
    for (Eigen::Index j = chunks * n; j < in; ++j) {
      S wj = p[j];
      if constexpr (Update) {
        wj = wj - sr[q] * x_old[j];
        p[j] = wj;
      }
      sum = sum + wj * x[j];
    }
    out[q] = sum;
  }
}

// Narrow layers (in < one vector, the input layer): one row per lane, the same
// sum ((0 + w_i0 x_0) + w_i1 x_1) + ... as DotRows gives when there are no
// full chunks, so that a row's result does not depend on which code ran it.
template <typename V, bool Update>
HRSG_MLP_INLINE void DotRowsNarrow(Eigen::Index in, typename V::Scalar* w, const typename V::Scalar* x,
                                   const typename V::Scalar* s, const typename V::Scalar* x_old,
                                   typename V::Scalar* out) {
  using S = typename V::Scalar;
  constexpr Eigen::Index n = V::kN;
  V acc = Zero<V>();
  V sv = Zero<V>();
  if constexpr (Update) sv = Load<V>(s);
  S t[n];
  for (Eigen::Index j = 0; j < in; ++j) {
    for (Eigen::Index l = 0; l < n; ++l) t[l] = w[l * in + j];
    V wv = Load<V>(t);
    if constexpr (Update) {
      wv = Sub(wv, Mul(sv, x_old[j]));
      Store(t, wv);
      for (Eigen::Index l = 0; l < n; ++l) w[l * in + j] = t[l];
    }
    acc = Add(acc, Mul(wv, x[j]));
  }
  Store(out, acc);
}

// z = W x + b (W row-major [out, in]). With s non-null the pending update
// W -= s x_old^T, b -= s is applied in the same pass, first.
template <typename V, bool Update>
HRSG_MLP_INLINE void DenseForwardImpl(Eigen::Index out, Eigen::Index in, typename V::Scalar* w,
                                      typename V::Scalar* b, const typename V::Scalar* x, typename V::Scalar* z,
                                      const typename V::Scalar* s, const typename V::Scalar* x_old) {
  constexpr Eigen::Index n = V::kN;
  // Rows per block, as many as the path's registers hold (the result of a row does not depend on it).
  constexpr int kRows = V::kParts == 1 ? 4 : V::kParts == 2 ? 2 : 1;
  Eigen::Index i = 0;
  if (in < n)
    for (; i + n <= out; i += n) DotRowsNarrow<V, Update>(in, w + i * in, x, s + (Update ? i : 0), x_old, z + i);
  for (; i + kRows <= out; i += kRows)
    DotRows<V, kRows, Update>(in, w + i * in, x, s + (Update ? i : 0), x_old, z + i);
  for (; i < out; ++i) DotRows<V, 1, Update>(in, w + i * in, x, s + (Update ? i : 0), x_old, z + i);
  for (i = 0; i < out; ++i) {
    if constexpr (Update) b[i] = b[i] - s[i];
    z[i] = z[i] + b[i];
  }
}

// g = W^T delta, summed over rows i ascending for every column, then
// g .* (1 - a .* a) if a is non-null. The rows stream past in order, four at a
// time, into the partial sums g (in L1): g_j = (((g_j + w_ij d_i) + ...) in i order.
template <typename V>
HRSG_MLP_INLINE void DenseBackwardImpl(Eigen::Index out, Eigen::Index in, const typename V::Scalar* w,
                                       const typename V::Scalar* delta, const typename V::Scalar* a,
                                       typename V::Scalar* g) {
  using S = typename V::Scalar;
  constexpr Eigen::Index n = V::kN;
  const Eigen::Index chunks = in / n;
  for (Eigen::Index j = 0; j < in; ++j) g[j] = S(0);
  Eigen::Index i = 0;
  for (; i + 4 <= out; i += 4) {
    const S* r = w + i * in;
    const S d0 = delta[i], d1 = delta[i + 1], d2 = delta[i + 2], d3 = delta[i + 3];
    for (Eigen::Index c = 0; c < chunks; ++c) {
      const Eigen::Index o = c * n;
      V acc = Load<V>(g + o);
      acc = Add(acc, Mul(Load<V>(r + o), d0));
      acc = Add(acc, Mul(Load<V>(r + in + o), d1));
      acc = Add(acc, Mul(Load<V>(r + 2 * in + o), d2));
      acc = Add(acc, Mul(Load<V>(r + 3 * in + o), d3));
      Store(g + o, acc);
    }
    for (Eigen::Index j = chunks * n; j < in; ++j)
      g[j] = (((g[j] + r[j] * d0) + r[in + j] * d1) + r[2 * in + j] * d2) + r[3 * in + j] * d3;
  }
  for (; i < out; ++i) {
    const S* r = w + i * in;
    const S d = delta[i];
    for (Eigen::Index c = 0; c < chunks; ++c) Store(g + c * n, Add(Load<V>(g + c * n), Mul(Load<V>(r + c * n), d)));
    for (Eigen::Index j = chunks * n; j < in; ++j) g[j] = g[j] + r[j] * d;
  }
  if (a != nullptr)
    for (Eigen::Index j = 0; j < in; ++j) g[j] = g[j] * (S(1) - a[j] * a[j]);
}

// W -= s x^T, b -= s (every element once: w_ij - s_i x_j).
template <typename V>
HRSG_MLP_INLINE void RankOneUpdateImpl(Eigen::Index out, Eigen::Index in, typename V::Scalar* w,
                                       typename V::Scalar* b, const typename V::Scalar* s,
                                       const typename V::Scalar* x) {
  using S = typename V::Scalar;
  constexpr Eigen::Index n = V::kN;
  const Eigen::Index chunks = in / n;
  for (Eigen::Index i = 0; i < out; ++i) {
    S* p = w + i * in;
    const S si = s[i];
    for (Eigen::Index c = 0; c < chunks; ++c) Store(p + c * n, Sub(Load<V>(p + c * n), Mul(Load<V>(x + c * n), si)));
    for (Eigen::Index j = chunks * n; j < in; ++j) p[j] = p[j] - si * x[j];
    b[i] = b[i] - si;
  }
}

// One set of entry points per instruction set; the bodies are the same
// inlined templates, compiled with the attribute's vector instructions.
#define HRSG_MLP_DEFINE_PATH(SUFFIX, ATTR, HD, HF)                                                          \
  ATTR void Tanh_##SUFFIX(double* v, Eigen::Index n) {                                                          \
    for (Eigen::Index i = 0; i < n; ++i) v[i] = TanhOne(v[i]);                                                  \
  }                                                                                                             \
  ATTR void ForwardD_##SUFFIX(Eigen::Index out, Eigen::Index in, double* w, double* b, const double* x,         \
                              double* z, const double* s, const double* x_old, bool tanh) {                    \
    using V = LVec<double, HD>;                                                                                 \
    if (s != nullptr) DenseForwardImpl<V, true>(out, in, w, b, x, z, s, x_old);                                \
    else DenseForwardImpl<V, false>(out, in, w, b, x, z, s, x_old);                                            \
    if (tanh)                                                                                                   \
      for (Eigen::Index i = 0; i < out; ++i) z[i] = TanhOne(z[i]);                                              \
  }                                                                                                             \
  ATTR void ForwardF_##SUFFIX(Eigen::Index out, Eigen::Index in, float* w, float* b, const float* x, float* z, \
                              const float* s, const float* x_old, bool) {                                      \
    using V = LVec<float, HF>;                                                                                  \
    if (s != nullptr) DenseForwardImpl<V, true>(out, in, w, b, x, z, s, x_old);                                \
    else DenseForwardImpl<V, false>(out, in, w, b, x, z, s, x_old);                                            \
  }                                                                                                             \
  ATTR void BackwardD_##SUFFIX(Eigen::Index out, Eigen::Index in, const double* w, const double* delta,         \
                               const double* a, double* g) {                                                   \
    DenseBackwardImpl<LVec<double, HD>>(out, in, w, delta, a, g);                                               \
  }                                                                                                             \
  ATTR void BackwardF_##SUFFIX(Eigen::Index out, Eigen::Index in, const float* w, const float* delta,           \
                               const float* a, float* g) {                                                     \
    DenseBackwardImpl<LVec<float, HF>>(out, in, w, delta, a, g);                                                \
  }                                                                                                             \
  ATTR void UpdateD_##SUFFIX(Eigen::Index out, Eigen::Index in, double* w, double* b, const double* s,          \
                             const double* x) {                                                                \
    RankOneUpdateImpl<LVec<double, HD>>(out, in, w, b, s, x);                                                   \
  }                                                                                                             \
  ATTR void UpdateF_##SUFFIX(Eigen::Index out, Eigen::Index in, float* w, float* b, const float* s,             \
                             const float* x) {                                                                 \
    RankOneUpdateImpl<LVec<float, HF>>(out, in, w, b, s, x);                                                    \
  }

HRSG_MLP_DEFINE_PATH(base, , D16, F16)
#if HRSG_MLP_X86
HRSG_MLP_DEFINE_PATH(avx2, __attribute__((target("avx2,tune=haswell"))), D32, F32)
HRSG_MLP_DEFINE_PATH(avx512, __attribute__((target("avx512f"))), D64, F64)
#endif

struct KernelTable {
  void (*tanh)(double*, Eigen::Index);
  void (*forward_d)(Eigen::Index, Eigen::Index, double*, double*, const double*, double*, const double*,
                    const double*, bool);
  void (*forward_f)(Eigen::Index, Eigen::Index, float*, float*, const float*, float*, const float*, const float*,
                    bool);
  void (*backward_d)(Eigen::Index, Eigen::Index, const double*, const double*, const double*, double*);
  void (*backward_f)(Eigen::Index, Eigen::Index, const float*, const float*, const float*, float*);
  void (*update_d)(Eigen::Index, Eigen::Index, double*, double*, const double*, const double*);
  void (*update_f)(Eigen::Index, Eigen::Index, float*, float*, const float*, const float*);
};

#define HRSG_MLP_TABLE(SUFFIX)                                                                          \
  KernelTable {                                                                                         \
    &Tanh_##SUFFIX, &ForwardD_##SUFFIX, &ForwardF_##SUFFIX, &BackwardD_##SUFFIX, &BackwardF_##SUFFIX, \
        &UpdateD_##SUFFIX, &UpdateF_##SUFFIX                                                            \
  }

constexpr KernelTable kBase = HRSG_MLP_TABLE(base);
#if HRSG_MLP_X86
constexpr KernelTable kAvx2 = HRSG_MLP_TABLE(avx2);
constexpr KernelTable kAvx512 = HRSG_MLP_TABLE(avx512);
#endif

bool Supported(MlpKernelPath path) {
  switch (path) {
    case MlpKernelPath::kAuto:
    case MlpKernelPath::kBaseline:
      return true;
#if HRSG_MLP_X86
    case MlpKernelPath::kAvx2:
      return __builtin_cpu_supports("avx2");
    case MlpKernelPath::kAvx512:
      return __builtin_cpu_supports("avx512f");
#else
    default:
      return false;
#endif
  }
  return false;
}

MlpKernelPath BestPath() {
  if (Supported(MlpKernelPath::kAvx512)) return MlpKernelPath::kAvx512;
  if (Supported(MlpKernelPath::kAvx2)) return MlpKernelPath::kAvx2;
  return MlpKernelPath::kBaseline;
}

const KernelTable* TableFor(MlpKernelPath path) {
  switch (path) {
#if HRSG_MLP_X86
    case MlpKernelPath::kAvx2:
      return &kAvx2;
    case MlpKernelPath::kAvx512:
      return &kAvx512;
#endif
    default:
      return &kBase;
  }
}

struct ActivePath {
  std::atomic<const KernelTable*> table;
  std::atomic<MlpKernelPath> path;
  ActivePath() : table(TableFor(BestPath())), path(BestPath()) {}
};
ActivePath& Active() {
  static ActivePath active;
  return active;
}
const KernelTable& K() { return *Active().table.load(std::memory_order_relaxed); }

void DenseForward(Eigen::Index out, Eigen::Index in, double* w, double* b, const double* x, double* z,
                  const double* s, const double* x_old, bool tanh) {
  K().forward_d(out, in, w, b, x, z, s, x_old, tanh);
}
void DenseForward(Eigen::Index out, Eigen::Index in, float* w, float* b, const float* x, float* z, const float* s,
                  const float* x_old, bool tanh) {
  K().forward_f(out, in, w, b, x, z, s, x_old, tanh);
}
void DenseBackward(Eigen::Index out, Eigen::Index in, const double* w, const double* delta, const double* a,
                   double* g) {
  K().backward_d(out, in, w, delta, a, g);
}
void DenseBackward(Eigen::Index out, Eigen::Index in, const float* w, const float* delta, const float* a, float* g) {
  K().backward_f(out, in, w, delta, a, g);
}
void RankOneUpdate(Eigen::Index out, Eigen::Index in, double* w, double* b, const double* s, const double* x) {
  K().update_d(out, in, w, b, s, x);
}
void RankOneUpdate(Eigen::Index out, Eigen::Index in, float* w, float* b, const float* s, const float* x) {
  K().update_f(out, in, w, b, s, x);
}

}  // namespace

bool SetMlpKernelPath(MlpKernelPath path) {
  if (!Supported(path)) return false;
  const MlpKernelPath p = path == MlpKernelPath::kAuto ? BestPath() : path;
  Active().table.store(TableFor(p));
  Active().path.store(p);
  return true;
}

MlpKernelPath ActiveMlpKernelPath() { return Active().path.load(); }

template <>
void TanhInPlace<double>(double* v, Eigen::Index n) {
  K().tanh(v, n);
}

template <>
void TanhInPlace<float>(float* v, Eigen::Index n) {
  Eigen::Map<Eigen::ArrayXf> a(v, n);
  a = a.tanh();
}

template <typename Scalar>
MlpT<Scalar>::MlpT(std::vector<int> sizes) : sizes_(std::move(sizes)) {
  if (sizes_.size() < 2) throw std::invalid_argument("MlpT: at least an input and an output size are required");
  Eigen::Index offset = 0;
  for (std::size_t l = 0; l < sizes_.size(); ++l) {
    if (sizes_[l] < 1) throw std::invalid_argument("MlpT: sizes[" + std::to_string(l) + "] = " +
                                                   std::to_string(sizes_[l]) + " (expected >= 1)");
  }
  for (std::size_t l = 0; l + 1 < sizes_.size(); ++l) {
    w_offset_.push_back(offset);
    offset += static_cast<Eigen::Index>(sizes_[l]) * sizes_[l + 1];
    b_offset_.push_back(offset);
    offset += sizes_[l + 1];
  }
  params_ = AlignedStorage<Scalar>(offset);
  for (int s : sizes_) acts_.push_back(Vector::Zero(s));
  for (std::size_t l = 1; l < sizes_.size(); ++l) deltas_.push_back(Vector::Zero(sizes_[l]));
  scaled_ = deltas_;
  input_grad_ = Vector::Zero(sizes_.front());
  pending_acts_.assign(acts_.begin(), acts_.end() - 1);
}

template <typename Scalar>
void MlpT<Scalar>::InitializeUniform(std::uint64_t seed, Scalar output_weight_scale) {
  std::mt19937_64 rng(seed);
  for (int l = 0; l < num_layers(); ++l) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(sizes_[static_cast<std::size_t>(l)]));
    std::uniform_real_distribution<double> u(-bound, bound);
    auto w = weight(l);
    for (Eigen::Index i = 0; i < w.rows(); ++i)
      for (Eigen::Index j = 0; j < w.cols(); ++j) w(i, j) = static_cast<Scalar>(u(rng));
    auto b = bias(l);
    for (Eigen::Index i = 0; i < b.size(); ++i) b(i) = static_cast<Scalar>(u(rng));
  }
  weight(num_layers() - 1) *= output_weight_scale;
  bias(num_layers() - 1).setZero();
}

template <typename Scalar>
typename MlpT<Scalar>::WeightMap MlpT<Scalar>::weight(int l) {
  FlushPendingUpdate();
  const auto k = static_cast<std::size_t>(l);
  return WeightMap(params_.data() + w_offset_[k], sizes_[k + 1], sizes_[k]);
}
template <typename Scalar>
typename MlpT<Scalar>::ConstWeightMap MlpT<Scalar>::weight(int l) const {
  FlushPendingUpdate();
  const auto k = static_cast<std::size_t>(l);
  return ConstWeightMap(params_.data() + w_offset_[k], sizes_[k + 1], sizes_[k]);
}
template <typename Scalar>
typename MlpT<Scalar>::BiasMap MlpT<Scalar>::bias(int l) {
  FlushPendingUpdate();
  const auto k = static_cast<std::size_t>(l);
  return BiasMap(params_.data() + b_offset_[k], sizes_[k + 1]);
}
template <typename Scalar>
typename MlpT<Scalar>::ConstBiasMap MlpT<Scalar>::bias(int l) const {
  FlushPendingUpdate();
  const auto k = static_cast<std::size_t>(l);
  return ConstBiasMap(params_.data() + b_offset_[k], sizes_[k + 1]);
}

template <typename Scalar>
const typename MlpT<Scalar>::Vector& MlpT<Scalar>::Forward(const Eigen::Ref<const Vector>& x) {
  acts_[0] = x;
  const int layers = num_layers();
  for (int l = 0; l < layers; ++l) {
    const auto k = static_cast<std::size_t>(l);
    Scalar* p = params_.data();
    const bool hidden = l + 1 < layers;
    // With an update pending, each row is updated first and the product uses the new row.
    DenseForward(sizes_[k + 1], sizes_[k], p + w_offset_[k], p + b_offset_[k], acts_[k].data(), acts_[k + 1].data(),
                 pending_ ? scaled_[k].data() : nullptr, pending_ ? pending_acts_[k].data() : nullptr, hidden);
    if constexpr (!std::is_same_v<Scalar, double>)
      if (hidden) TanhInPlace(acts_[k + 1].data(), acts_[k + 1].size());
  }
  pending_ = false;
  return acts_.back();
}

template <typename Scalar>
void MlpT<Scalar>::Backward(const Eigen::Ref<const Vector>& upstream, bool with_input_grad) {
  FlushPendingUpdate();
  const int layers = num_layers();
  deltas_.back() = upstream;
  const Scalar* p = params_.data();
  for (int l = layers - 1; l >= 1; --l) {
    const auto k = static_cast<std::size_t>(l);
    DenseBackward(sizes_[k + 1], sizes_[k], p + w_offset_[k], deltas_[k].data(), acts_[k].data(),
                  deltas_[k - 1].data());
  }
  if (with_input_grad)
    DenseBackward(sizes_[1], sizes_[0], p + w_offset_[0], deltas_[0].data(), static_cast<const Scalar*>(nullptr),
                  input_grad_.data());
}

template <typename Scalar>
Scalar MlpT<Scalar>::GradNormSquared() const {
  Scalar s(0);
  for (std::size_t l = 0; l < deltas_.size(); ++l)
    s += deltas_[l].squaredNorm() * (acts_[l].squaredNorm() + Scalar(1));
  return s;
}

template <typename Scalar>
void MlpT<Scalar>::AddGradientTo(Eigen::Ref<Vector> grad, Scalar scale) const {
  FlushPendingUpdate();  // scaled_ is the scratch below
  for (int l = 0; l < num_layers(); ++l) {
    const auto k = static_cast<std::size_t>(l);
    Vector& d = scaled_[k];
    d.noalias() = scale * deltas_[k];
    Eigen::Map<RowMatrix> gw(grad.data() + w_offset_[k], sizes_[k + 1], sizes_[k]);
    gw.noalias() += d * acts_[k].transpose();
    grad.segment(b_offset_[k], sizes_[k + 1]) += d;
  }
}

template <typename Scalar>
void MlpT<Scalar>::ApplySgd(Scalar lr) {
  FlushPendingUpdate();
  for (std::size_t k = 0; k < scaled_.size(); ++k) {
    scaled_[k].noalias() = lr * deltas_[k];
    pending_acts_[k] = acts_[k];
  }
  pending_ = true;
}

template <typename Scalar>
void MlpT<Scalar>::FlushPendingUpdate() const {
  if (!pending_) return;
  Scalar* p = params_.data();
  for (std::size_t k = 0; k < scaled_.size(); ++k)
    RankOneUpdate(sizes_[k + 1], sizes_[k], p + w_offset_[k], p + b_offset_[k], scaled_[k].data(),
                  pending_acts_[k].data());
  pending_ = false;
}

template <typename Scalar>
bool MlpT<Scalar>::ParamsFinite() const {
  FlushPendingUpdate();
  return ConstParamsMap(params_.data(), params_.size()).allFinite();
}

template class MlpT<double>;
template class MlpT<float>;

}  // namespace hrsg::tuners
