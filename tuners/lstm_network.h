#pragma once
/// @file The paper's LSTM gain-scheduler network (Section 3.1), in double
/// precision with Eigen, forward and backpropagation through time.
///
///   h1_t = LSTM1(x_t, h1_{t-1}),  d1_t = Dropout(h1_t),
///   h2_t = LSTM2(d1_t, h2_{t-1}), d2_T = Dropout(h2_T),
///   y    = W_d d2_T + b_d          (linear, last time step only)
///
/// each LSTM cell (PyTorch's nn.LSTM, gate order i, f, g, o):
///   z = W_ih x_t + b_ih + W_hh h_{t-1} + b_hh            [4H]
///   i = sigma(z_i), f = sigma(z_f), g = tanh(z_g), o = sigma(z_o)
///   c_t = f * c_{t-1} + i * g,   h_t = o * tanh(c_t),    h_0 = c_0 = 0.
///
/// Parameters live in one flat vector (for Adam and gradient checks); each
/// tensor is a column-major Eigen view with PyTorch's logical shape
/// (`lstm1.weight_ih_l0` is [4 H1, inputs]), so a state_dict copies in
/// element by element. Dropout is inverted (kept units scaled by 1/(1-p)),
/// drawn from a caller-seeded generator, and only active in training mode.
///
/// Batches of windows are stored time-major: a batch of B windows of T steps
/// is a [features, T B] matrix whose column t B + b is step t of window b
/// (t = 0 the oldest). Every buffer is sized by Reserve() or on the first call
/// with a new (T, B) and then reused: repeated calls with the same sizes
/// allocate nothing.

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace hrsg::tuners {

/// Sizes and regularisation of the network. Defaults are the paper's.
struct LstmNetworkConfig {
  int inputs{4};     ///< features per time step (e, y, T_gt, u), >= 1
  int hidden1{50};   ///< units of the first LSTM layer, >= 1
  int hidden2{25};   ///< units of the second LSTM layer, >= 1
  int outputs{3};    ///< dense outputs (Kp, Ki, Kff), >= 1
  /// Drop probability of each dropout layer in training, in [0, 1). The paper
  /// gives none; 0.2 is the usual choice for recurrent layers of this size.
  double dropout{0.2};
  std::string Validate() const;  ///< empty if valid, else "field: value (expected ...)"
};

/// Name, offset into the flat parameter vector and logical shape of one tensor.
struct LstmTensorInfo {
  std::string name;        ///< PyTorch state_dict name, e.g. "lstm1.weight_ih_l0"
  Eigen::Index offset{0};  ///< first element in params()
  Eigen::Index rows{0};    ///< first dimension
  Eigen::Index cols{1};    ///< second dimension (1 for a bias vector)
  bool is_vector{false};   ///< true for 1-D tensors (shape [rows])
};

/// Whether Forward applies dropout.
enum class LstmMode {
  kInference,  ///< dropout off (PyTorch eval()); deterministic
  kTraining,   ///< dropout on, masks drawn from the generator passed in
};

/// One LSTM layer's activations over a batch, kept for BPTT. Internal to
/// LstmNetwork, exposed for tests and benchmarks only.
struct LstmLayerCache {
  Eigen::MatrixXd gates;   ///< [4H, T B] activated gates i, f, g, o
  Eigen::MatrixXd cell;    ///< [H, T B] c_t
  Eigen::MatrixXd tanh_c;  ///< [H, T B] tanh(c_t)
  Eigen::MatrixXd hidden;  ///< [H, T B] h_t
  Eigen::MatrixXd d_gates; ///< [4H, T B] dL/dz (backward)
  Eigen::MatrixXd d_h;     ///< [H, B] dL/dh_t carried back through time
  Eigen::MatrixXd d_c;     ///< [H, B] dL/dc_t carried back through time
  Eigen::VectorXd bias;    ///< [4H] b_ih + b_hh
  Eigen::MatrixXd w_ih_t;  ///< [in, 4H] W_ih^T (backward)
  Eigen::MatrixXd w_hh_t;  ///< [H, 4H] W_hh^T (backward)
};

class LstmNetwork {
 public:
  /// Builds the network with every parameter zero (use InitializePyTorch or
  /// copy weights in).
  /// @throws std::invalid_argument naming the field if config is invalid.
  explicit LstmNetwork(LstmNetworkConfig config = {});

  /// PyTorch's default initialisation: every LSTM tensor U(-1/sqrt(H), 1/sqrt(H)),
  /// the dense weight and bias U(-1/sqrt(H2), 1/sqrt(H2)), from std::mt19937_64(seed)
  /// through a portable uniform mapping (bit-identical across standard libraries).
  void InitializePyTorch(std::uint64_t seed);

  const LstmNetworkConfig& config() const { return config_; }
  /// All tensors in state_dict order: lstm1.{weight_ih,weight_hh,bias_ih,bias_hh}_l0,
  /// lstm2.(same), dense.weight, dense.bias.
  const std::vector<LstmTensorInfo>& tensors() const { return tensors_; }
  /// Index of the tensor named `name` in tensors(), or -1.
  int FindTensor(const std::string& name) const;
  Eigen::Index num_params() const { return params_.size(); }
  Eigen::VectorXd& params() { return params_; }
  const Eigen::VectorXd& params() const { return params_; }
  /// View of tensor `index` (tensors()[index].rows x cols) into params().
  Eigen::Map<Eigen::MatrixXd> Tensor(int index);
  Eigen::Map<const Eigen::MatrixXd> Tensor(int index) const;

  /// Sizes every buffer for windows of `steps` steps in batches of `batch`.
  void Reserve(int steps, int batch);

  /// Forward pass of a batch: x is [inputs, steps * batch], time-major (see
  /// file comment). Returns the outputs [outputs, batch], a reference to an
  /// internal buffer valid until the next call. In kTraining mode `rng` must
  /// be non-null and draws the dropout masks (a fixed number of draws per
  /// call, so a seeded run is reproducible). Caches what Backward needs.
  /// Does not throw for valid sizes (checked by assertions only).
  const Eigen::MatrixXd& Forward(const Eigen::Ref<const Eigen::MatrixXd>& x, int batch, LstmMode mode,
                                 std::mt19937_64* rng = nullptr);

  /// Batch-1 inference of one window [inputs, steps] (column t = step t,
  /// oldest first), dropout off. Returns the [outputs] vector in an internal
  /// buffer; allocation-free once the buffers match `steps`.
  const Eigen::MatrixXd& Infer(const Eigen::Ref<const Eigen::MatrixXd>& window) {
    return Forward(window, 1, LstmMode::kInference);
  }

  /// Streaming batch-1 inference of every sliding window of `steps` samples:
  /// the gain scheduler's use, one window per control step, each the last
  /// `steps` samples. StreamReset(steps) starts a stream (no window open).
  /// StreamPush(x) takes the next sample x [inputs]: it opens a window at x,
  /// advances every open window (one per sample of the last `steps`) by one
  /// time step, the windows side by side as the columns of one product per
  /// layer, and returns the output [outputs, 1] of the window that ends at x
  /// (in an internal buffer valid until the next push), or nullptr while
  /// fewer than `steps` samples were pushed since the reset. Each window sees
  /// exactly the operations Infer() performs on it (every element's sums in
  /// the same order, the same cell kernel, the same dense product), so the
  /// output is Infer's bit for bit; W_hh is read once per sample for all the
  /// windows instead of once per window step. The parameters must not change
  /// during a stream (the open windows would mix them; StreamReset after
  /// changing them). Allocation-free after StreamReset; independent of
  /// Forward's buffers.
  void StreamReset(int steps);
  const Eigen::MatrixXd* StreamPush(const double* x);

  /// Backpropagation through time of the last Forward. `d_out` = dL/dy
  /// [outputs, batch]. Adds dL/dtheta to `grad` (size num_params(), same
  /// layout as params()); if `d_input` is non-null it receives dL/dx with the
  /// shape of the last Forward's x.
  void Backward(const Eigen::Ref<const Eigen::MatrixXd>& d_out, Eigen::VectorXd* grad,
                Eigen::MatrixXd* d_input = nullptr);

  /// Caches of the last Forward (tests and diagnostics).
  const LstmLayerCache& layer1() const { return l1_; }
  const LstmLayerCache& layer2() const { return l2_; }

 private:
  struct LayerLayout {
    int in{0}, hidden{0};
    Eigen::Index w_ih{0}, w_hh{0}, b_ih{0}, b_hh{0};  // offsets into params_
  };
  void LayerForward(const LayerLayout& lay, const Eigen::Ref<const Eigen::MatrixXd>& x, int steps, int batch,
                    LstmLayerCache& cache);
  /// d_hidden_seq: dL/dh_t for every step [H, T B] or null; d_hidden_last:
  /// dL/dh_T [H, B] or null. Writes dL/dx to d_x when non-null.
  void LayerBackward(const LayerLayout& lay, const Eigen::Ref<const Eigen::MatrixXd>& x, int steps, int batch,
                     const Eigen::MatrixXd* d_hidden_seq, const Eigen::MatrixXd* d_hidden_last,
                     LstmLayerCache& cache, Eigen::VectorXd& grad, Eigen::MatrixXd* d_x);
  void DrawMask(Eigen::MatrixXd& mask, std::mt19937_64& rng) const;
  /// One layer of the stream (see StreamPush).
  struct StreamLayer {
    Eigen::MatrixXd gates;            // [4H, T] the windows' gates at this step
    Eigen::MatrixXd cell, cell_next;  // [H, T] c at the last step, c at this one
    Eigen::MatrixXd hidden;           // [H, T]
    Eigen::VectorXd bias;             // [4H] b_ih + b_hh
  };
  /// Advances the open windows [0, active) of one layer; `slot` is the window
  /// opened at this sample. `in` is the one input of every window
  /// (in_stride 0, layer 1) or a [in, T] matrix of per-window inputs.
  void StreamLayerStep(const LayerLayout& lay, StreamLayer& s, const double* in, Eigen::Index in_stride, int slot,
                       int active);

  LstmNetworkConfig config_;
  std::vector<LstmTensorInfo> tensors_;
  LayerLayout lay1_, lay2_;
  Eigen::Index dense_w_{0}, dense_b_{0};
  Eigen::VectorXd params_;

  // Buffers of the last Forward.
  int steps_{0}, batch_{0};
  bool training_{false};
  Eigen::MatrixXd x_;        // [inputs, T B] copy of the last input
  LstmLayerCache l1_, l2_;
  Eigen::MatrixXd mask1_;     // [H1, T B] dropout scale (0 or 1/(1-p))
  Eigen::MatrixXd mask2_;     // [H2, B]
  Eigen::MatrixXd dropped1_;  // [H1, T B] layer-2 input
  Eigen::MatrixXd last2_;     // [H2, B] dense input
  Eigen::MatrixXd out_;       // [outputs, B]
  // Backward buffers.
  Eigen::MatrixXd d_last2_;   // [H2, B]
  Eigen::MatrixXd d_seq1_;    // [H1, T B]
  // Stream state (StreamReset, StreamPush).
  int stream_steps_{0};
  long stream_count_{0};      // samples pushed since the reset
  StreamLayer s1_, s2_;
  Eigen::MatrixXd stream_last_;  // [H2, 1] dense input of the completed window
  Eigen::MatrixXd stream_out_;   // [outputs, 1]
};

/// Portable uniform double in [0, 1) with 53 random bits from one draw.
inline double UniformUnit(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

}  // namespace hrsg::tuners
