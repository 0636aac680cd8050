#pragma once
/// @file A fully connected network with tanh hidden layers and a linear output
/// (the PINN of the paper, Section 3.2: 3 -> 256 -> 128 -> 64 -> 32 -> 3), with
/// a hand-written forward pass and reverse-mode backward pass on Eigen.
///
///   a_0 = x,   z_l = W_l a_{l-1} + b_l,   a_l = tanh(z_l) (l < L),   out = z_L
///   delta_L = dL/dout,   delta_{l-1} = (W_l^T delta_l) .* (1 - a_{l-1}^2)
///   dL/dW_l = delta_l a_{l-1}^T,   dL/db_l = delta_l,   dL/dx = W_1^T delta_1
///
/// Parameters live in one flat vector, layer by layer in PyTorch state_dict
/// order: W_1 (row-major, [out, in]), b_1, W_2, b_2, ... The parameter
/// gradient is never stored unless asked for: it is the outer products
/// delta_l a_{l-1}^T, so its norm comes from the deltas in O(neurons)
///   ||dL/dtheta||^2 = sum_l ||delta_l||^2 (||a_{l-1}||^2 + 1)
/// and plain SGD applies it as one rank-1 update per layer. All buffers are
/// allocated in the constructor; Forward, Backward and the updates allocate
/// nothing.
///
/// Fused update: ApplySgd records the update (lr delta_l and a_{l-1}, O(neurons))
/// and the next Forward applies it row by row in the same pass over W that
/// computes W a, so the weights are streamed twice per online step (forward +
/// update, backward) instead of three times. Every access to the parameters
/// (params(), weight(), bias(), ParamsFinite, Backward, AddGradientTo) applies a
/// pending update first, so callers always see theta after the last ApplySgd.
/// The result is bit for bit that of an update applied at once: each weight
/// becomes w - (lr delta_i) a_j either way. (The const accessors therefore may
/// write the parameters: a network must not be read from two threads at once.)
///
/// The matrix kernels run on 64-byte vectors with runtime dispatch (AVX-512F,
/// AVX2 or baseline x86-64, the same bits on every path; mlp.cc). tanh is
/// evaluated by a branch-free kernel (expm1 by range reduction and a degree-13
/// Taylor polynomial) that the compiler vectorises; it agrees with std::tanh to
/// a few ulp (tests/tuners/mlp_test.cc).

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace hrsg::tuners {

/// n scalars starting on a 64-byte boundary (a cache line and an AVX-512
/// vector: the kernels' loads then never straddle two lines). Eigen's own
/// allocations are only 16-byte aligned in the baseline build. Copies are
/// re-aligned; moves keep the buffer.
template <typename Scalar>
class AlignedStorage {
 public:
  AlignedStorage() = default;
  explicit AlignedStorage(Eigen::Index n) { Allocate(n); }
  AlignedStorage(const AlignedStorage& o) : AlignedStorage(o.n_) { std::copy(o.data(), o.data() + n_, data()); }
  AlignedStorage& operator=(const AlignedStorage& o) {
    if (this != &o) {
      Allocate(o.n_);
      std::copy(o.data(), o.data() + n_, data());
    }
    return *this;
  }
  AlignedStorage(AlignedStorage&&) noexcept = default;
  AlignedStorage& operator=(AlignedStorage&&) noexcept = default;
  Scalar* data() { return raw_.data() + off_; }
  const Scalar* data() const { return raw_.data() + off_; }
  Eigen::Index size() const { return n_; }

 private:
  void Allocate(Eigen::Index n) {
    constexpr std::size_t kAlign = 64;
    n_ = n;
    raw_.assign(static_cast<std::size_t>(n) + kAlign / sizeof(Scalar), Scalar(0));
    const auto addr = reinterpret_cast<std::uintptr_t>(raw_.data());
    off_ = ((kAlign - addr % kAlign) % kAlign) / sizeof(Scalar);
  }
  std::vector<Scalar> raw_;
  Eigen::Index n_{0};
  std::size_t off_{0};
};

template <typename Scalar>
class MlpT {
 public:
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using RowMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using WeightMap = Eigen::Map<RowMatrix>;
  using ConstWeightMap = Eigen::Map<const RowMatrix>;
  using BiasMap = Eigen::Map<Vector>;
  using ConstBiasMap = Eigen::Map<const Vector>;
  using ParamsMap = Eigen::Map<Vector>;
  using ConstParamsMap = Eigen::Map<const Vector>;

  /// `sizes` = {inputs, hidden..., outputs}, at least two entries, all >= 1.
  /// Parameters start at zero; call InitializeUniform or set them.
  /// @throws std::invalid_argument on fewer than two sizes or a size < 1.
  explicit MlpT(std::vector<int> sizes);

  /// PyTorch's nn.Linear default: every W_l and b_l ~ U(-1/sqrt(in_l), 1/sqrt(in_l)),
  /// drawn from std::mt19937_64(seed) layer by layer, W before b, row-major.
  /// The output layer's weights are then multiplied by `output_weight_scale`
  /// and its bias set to zero (0: the output is exactly zero for any input).
  void InitializeUniform(std::uint64_t seed, Scalar output_weight_scale = Scalar(1));

  int num_layers() const { return static_cast<int>(sizes_.size()) - 1; }
  int input_size() const { return sizes_.front(); }
  int output_size() const { return sizes_.back(); }
  const std::vector<int>& sizes() const { return sizes_; }
  Eigen::Index num_params() const { return params_.size(); }

  /// Flat parameter vector (layout in the file comment), a view of storage
  /// aligned to 64 bytes (valid until the network is assigned to or destroyed).
  ParamsMap params() {
    FlushPendingUpdate();
    return ParamsMap(params_.data(), params_.size());
  }
  ConstParamsMap params() const {
    FlushPendingUpdate();
    return ConstParamsMap(params_.data(), params_.size());
  }
  /// Views of layer l (0-based) inside params(): W_l [out, in] row-major, b_l [out].
  WeightMap weight(int l);
  ConstWeightMap weight(int l) const;
  BiasMap bias(int l);
  ConstBiasMap bias(int l) const;
  /// Offset of W_l (and of b_l) in params().
  Eigen::Index weight_offset(int l) const { return w_offset_[static_cast<std::size_t>(l)]; }
  Eigen::Index bias_offset(int l) const { return b_offset_[static_cast<std::size_t>(l)]; }

  /// Forward pass (writing a pending ApplySgd update first, in the same
  /// sweep); keeps the activations for Backward. Returns the output (valid
  /// until the next Forward).
  const Vector& Forward(const Eigen::Ref<const Vector>& x);
  const Vector& output() const { return acts_.back(); }

  /// Reverse pass for upstream = dL/dout at the last Forward: computes every
  /// delta_l and the input gradient dL/dx; the parameter gradient stays
  /// implicit (see GradNormSquared, AddGradientTo, ApplySgd).
  /// `with_input_grad = false` skips dL/dx (W_1^T delta_1), which the PINN
  /// tuner does not use; input_grad() then keeps its previous value.
  void Backward(const Eigen::Ref<const Vector>& upstream, bool with_input_grad = true);
  /// dL/dx from the last Backward that computed it.
  const Vector& input_grad() const { return input_grad_; }
  /// ||dL/dtheta||^2 from the last Backward, in O(neurons).
  Scalar GradNormSquared() const;
  /// grad += scale * dL/dtheta (flat, params() layout) from the last Backward.
  void AddGradientTo(Eigen::Ref<Vector> grad, Scalar scale = Scalar(1)) const;
  /// theta -= lr * dL/dtheta from the last Backward, as rank-1 updates
  /// (deferred into the next Forward, see the file comment).
  void ApplySgd(Scalar lr);
  /// True if an ApplySgd is recorded but not yet written to the parameters.
  bool has_pending_update() const { return pending_; }

  /// True if every parameter is finite.
  bool ParamsFinite() const;

 private:
  std::vector<int> sizes_;
  std::vector<Eigen::Index> w_offset_, b_offset_;
  mutable AlignedStorage<Scalar> params_;  // mutable for FlushPendingUpdate
  std::vector<Vector> acts_;    // a_0 .. a_L (a_L = output, linear)
  std::vector<Vector> deltas_;  // delta_1 .. delta_L at index l-1
  mutable std::vector<Vector> scaled_;  // scratch: scale * delta_l (the pending lr * delta_l)
  Vector input_grad_;
  // Pending SGD update: W_l -= scaled_[l] pending_acts_[l]^T, b_l -= scaled_[l].
  mutable bool pending_{false};
  std::vector<Vector> pending_acts_;  // a_0 .. a_{L-1} of the update
  /// Writes a pending update into params_ (logically const: the parameters
  /// are theta after the last ApplySgd either way).
  void FlushPendingUpdate() const;
};

/// Instruction set of MlpT's kernels. kAuto (the default) picks the widest the
/// CPU supports; every path gives the same result bits (mlp.cc), which
/// tests/tuners/mlp_test.cc checks on the paths the test machine has.
enum class MlpKernelPath { kAuto, kBaseline, kAvx2, kAvx512 };
/// Selects the kernels of every MlpT (process-wide; for tests and benchmarks).
/// Returns false, changing nothing, if the CPU or the build lacks the path.
bool SetMlpKernelPath(MlpKernelPath path);
/// The path in use (never kAuto).
MlpKernelPath ActiveMlpKernelPath();

/// Elementwise tanh kernel used by MlpT (exposed for its accuracy test).
template <typename Scalar>
void TanhInPlace(Scalar* v, Eigen::Index n);

using Mlp = MlpT<double>;
using MlpF = MlpT<float>;

/// The paper's PINN layer sizes: 3 -> 256 -> 128 -> 64 -> 32 -> 3.
inline std::vector<int> PinnLayerSizes() { return {3, 256, 128, 64, 32, 3}; }

}  // namespace hrsg::tuners
