// Eigen's own OpenMP GEMM would make blocking depend on the thread count;
// the network is single-threaded so that a seeded run is bit-identical.
#define EIGEN_DONT_PARALLELIZE
#include "tuners/lstm_network.h"

#include "tuners/lstm_kernels.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/Dense>

namespace hrsg::tuners {
namespace {

using Eigen::Index;
using Eigen::Map;
using Eigen::MatrixXd;
using Eigen::VectorXd;

}  // namespace

std::string LstmNetworkConfig::Validate() const {
  std::ostringstream err;
  if (inputs < 1) err << "inputs: " << inputs << " (expected >= 1); ";
  if (hidden1 < 1) err << "hidden1: " << hidden1 << " (expected >= 1); ";
  if (hidden2 < 1) err << "hidden2: " << hidden2 << " (expected >= 1); ";
  if (outputs < 1) err << "outputs: " << outputs << " (expected >= 1); ";
  if (!(dropout >= 0.0 && dropout < 1.0)) err << "dropout: " << dropout << " (expected in [0, 1)); ";
  std::string s = err.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

LstmNetwork::LstmNetwork(LstmNetworkConfig config) : config_(config) {
  if (const std::string err = config_.Validate(); !err.empty()) {
    throw std::invalid_argument("LstmNetworkConfig: " + err);
  }
  Index offset = 0;
  auto add = [&](const std::string& name, Index rows, Index cols, bool is_vector) {
    tensors_.push_back({name, offset, rows, cols, is_vector});
    offset += rows * cols;
    return tensors_.back().offset;
  };
  auto add_layer = [&](const std::string& prefix, int in, int hidden, LayerLayout& lay) {
    lay.in = in;
    lay.hidden = hidden;
    lay.w_ih = add(prefix + ".weight_ih_l0", 4 * hidden, in, false);
    lay.w_hh = add(prefix + ".weight_hh_l0", 4 * hidden, hidden, false);
    lay.b_ih = add(prefix + ".bias_ih_l0", 4 * hidden, 1, true);
    lay.b_hh = add(prefix + ".bias_hh_l0", 4 * hidden, 1, true);
  };
  add_layer("lstm1", config_.inputs, config_.hidden1, lay1_);
  add_layer("lstm2", config_.hidden1, config_.hidden2, lay2_);
  dense_w_ = add("dense.weight", config_.outputs, config_.hidden2, false);
  dense_b_ = add("dense.bias", config_.outputs, 1, true);
  params_ = VectorXd::Zero(offset);
}

void LstmNetwork::InitializePyTorch(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  for (const LstmTensorInfo& t : tensors_) {
    // nn.LSTM: 1/sqrt(hidden size); nn.Linear(H2, outputs): 1/sqrt(fan_in = H2).
    const int fan = t.name.rfind("lstm1.", 0) == 0 ? config_.hidden1 : config_.hidden2;
    const double bound = 1.0 / std::sqrt(static_cast<double>(fan));
    for (Index k = 0; k < t.rows * t.cols; ++k) {
      params_[t.offset + k] = bound * (2.0 * UniformUnit(rng) - 1.0);
    }
  }
}

int LstmNetwork::FindTensor(const std::string& name) const {
  for (std::size_t k = 0; k < tensors_.size(); ++k) {
    if (tensors_[k].name == name) return static_cast<int>(k);
  }
  return -1;
}

Eigen::Map<Eigen::MatrixXd> LstmNetwork::Tensor(int index) {
  const LstmTensorInfo& t = tensors_.at(static_cast<std::size_t>(index));
  return {params_.data() + t.offset, t.rows, t.cols};
}

Eigen::Map<const Eigen::MatrixXd> LstmNetwork::Tensor(int index) const {
  const LstmTensorInfo& t = tensors_.at(static_cast<std::size_t>(index));
  return {params_.data() + t.offset, t.rows, t.cols};
}

void LstmNetwork::Reserve(int steps, int batch) {
  const Index n = static_cast<Index>(steps) * batch;
  auto size_cache = [&](LstmLayerCache& c, int hidden) {
    c.gates.resize(4 * hidden, n);
    c.cell.resize(hidden, n);
    c.tanh_c.resize(hidden, n);
    c.hidden.resize(hidden, n);
    c.d_gates.resize(4 * hidden, n);
    c.d_h.resize(hidden, batch);
    c.d_c.resize(hidden, batch);
    c.bias.resize(4 * hidden);
  };
  size_cache(l1_, config_.hidden1);
  l1_.w_ih_t.resize(config_.inputs, 4 * config_.hidden1);
  l1_.w_hh_t.resize(config_.hidden1, 4 * config_.hidden1);
  l2_.w_ih_t.resize(config_.hidden1, 4 * config_.hidden2);
  l2_.w_hh_t.resize(config_.hidden2, 4 * config_.hidden2);
  size_cache(l2_, config_.hidden2);
  x_.resize(config_.inputs, n);
  mask1_.resize(config_.hidden1, n);
  mask2_.resize(config_.hidden2, batch);
  dropped1_.resize(config_.hidden1, n);
  last2_.resize(config_.hidden2, batch);
  out_.resize(config_.outputs, batch);
  d_last2_.resize(config_.hidden2, batch);
  d_seq1_.resize(config_.hidden1, n);
  steps_ = steps;
  batch_ = batch;
}

void LstmNetwork::DrawMask(Eigen::MatrixXd& mask, std::mt19937_64& rng) const {
  const double p = config_.dropout;
  const double keep_scale = 1.0 / (1.0 - p);
  double* m = mask.data();
  for (Index k = 0; k < mask.size(); ++k) m[k] = UniformUnit(rng) < p ? 0.0 : keep_scale;
}

void LstmNetwork::LayerForward(const LayerLayout& lay, const Eigen::Ref<const Eigen::MatrixXd>& x, int steps,
                               int batch, LstmLayerCache& c) {
  const Index h = lay.hidden;
  const Index g4 = 4 * h;
  const Index b = batch;
  const Index n = static_cast<Index>(steps) * b;
  const double* p = params_.data();
  c.bias = Map<const VectorXd>(p + lay.b_ih, g4) + Map<const VectorXd>(p + lay.b_hh, g4);

  // Input projection of every step at once: Z = (b_ih + b_hh) + W_ih X.
  c.gates.colwise() = c.bias;
  lstm_kernels::GemmAccumulate(g4, n, lay.in, p + lay.w_ih, g4, x.data(), 1, x.outerStride(), c.gates.data(), g4);
  for (int t = 0; t < steps; ++t) {
    double* z = c.gates.data() + t * b * g4;
    if (t > 0 && b == 1) {
      // Batch-1 inference (the tuner's window): the same sums, with the row
      // blocks visited in alternate directions so that the part of W_hh the
      // last step touched is still in L1 (W_hh of layer 1 is 80 kB).
      lstm_kernels::GemvAccumulate(g4, h, p + lay.w_hh, g4, c.hidden.data() + (t - 1) * h, z, t % 2 == 0);
    } else if (t > 0) {
      lstm_kernels::GemmAccumulate(g4, b, h, p + lay.w_hh, g4, c.hidden.data() + (t - 1) * b * h, 1, h, z, g4);
    }
    for (Index k = 0; k < b; ++k) {
      const Index col = t * b + k;
      lstm_kernels::CellForward(h, z + k * g4, t > 0 ? c.cell.data() + (col - b) * h : nullptr,
                                c.cell.data() + col * h, c.tanh_c.data() + col * h, c.hidden.data() + col * h);
    }
  }
}

const Eigen::MatrixXd& LstmNetwork::Forward(const Eigen::Ref<const Eigen::MatrixXd>& x, int batch, LstmMode mode,
                                            std::mt19937_64* rng) {
  eigen_assert(batch >= 1 && x.rows() == config_.inputs && x.cols() % batch == 0);
  const int steps = static_cast<int>(x.cols() / batch);
  if (steps != steps_ || batch != batch_) Reserve(steps, batch);
  training_ = mode == LstmMode::kTraining && config_.dropout > 0.0;
  eigen_assert(!training_ || rng != nullptr);
  x_ = x;

  LayerForward(lay1_, x_, steps, batch, l1_);
  if (training_) {
    DrawMask(mask1_, *rng);
    dropped1_.array() = l1_.hidden.array() * mask1_.array();
    LayerForward(lay2_, dropped1_, steps, batch, l2_);
  } else {
    LayerForward(lay2_, l1_.hidden, steps, batch, l2_);
  }
  last2_ = l2_.hidden.rightCols(batch);
  if (training_) {
    DrawMask(mask2_, *rng);
    last2_.array() *= mask2_.array();
  }
  const double* p = params_.data();
  const Map<const MatrixXd> w_d(p + dense_w_, config_.outputs, config_.hidden2);
  const Map<const VectorXd> b_d(p + dense_b_, config_.outputs);
  out_.noalias() = w_d * last2_;
  out_.colwise() += b_d;
  return out_;
}

void LstmNetwork::StreamReset(int steps) {
  eigen_assert(steps >= 1);
  auto size = [&](StreamLayer& s, const LayerLayout& lay) {
    const Index h = lay.hidden;
    s.gates.resize(4 * h, steps);
    s.cell.setZero(h, steps);
    s.cell_next.setZero(h, steps);
    s.hidden.setZero(h, steps);
    s.bias.resize(4 * h);
  };
  size(s1_, lay1_);
  size(s2_, lay2_);
  stream_last_.resize(config_.hidden2, 1);
  stream_out_.resize(config_.outputs, 1);
  stream_steps_ = steps;
  stream_count_ = 0;
}

void LstmNetwork::StreamLayerStep(const LayerLayout& lay, StreamLayer& s, const double* in, Index in_stride,
                                  int slot, int active) {
  const Index h = lay.hidden;
  const Index g4 = 4 * h;
  const double* p = params_.data();
  double* gates = s.gates.data();
  s.bias = Map<const VectorXd>(p + lay.b_ih, g4) + Map<const VectorXd>(p + lay.b_hh, g4);
  const double* w_hh = p + lay.w_hh;
  const Index late = active - slot - 1;  // open windows in the slots after the new one
  // As LayerForward: Z = (b_ih + b_hh) + W_ih x + W_hh h_prev, each element
  // summed over the inputs, then over the hidden units, in ascending order;
  // the window opened at this sample has no W_hh term (h_0 = 0).
  if (in_stride == 0) {
    // One input for every window: its projection once, in the new window's
    // column, and every other window's recurrence starts from it.
    double* z = gates + slot * g4;
    Map<VectorXd>(z, g4) = s.bias;
    lstm_kernels::GemmAccumulate(g4, 1, lay.in, p + lay.w_ih, g4, in, 1, lay.in, z, g4);
    if (slot > 0) lstm_kernels::GemmFrom(g4, slot, h, z, w_hh, g4, s.hidden.data(), 1, h, gates, g4);
    if (late > 0) {
      lstm_kernels::GemmFrom(g4, late, h, z, w_hh, g4, s.hidden.data() + (slot + 1) * h, 1, h,
                             gates + (slot + 1) * g4, g4);
    }
  } else {
    lstm_kernels::GemmFrom(g4, active, lay.in, s.bias.data(), p + lay.w_ih, g4, in, 1, in_stride, gates, g4);
    if (slot > 0) lstm_kernels::GemmAccumulate(g4, slot, h, w_hh, g4, s.hidden.data(), 1, h, gates, g4);
    if (late > 0) {
      lstm_kernels::GemmAccumulate(g4, late, h, w_hh, g4, s.hidden.data() + (slot + 1) * h, 1, h,
                                   gates + (slot + 1) * g4, g4);
    }
  }
  // The cells: the windows before the new one, the new one (no c_prev), those after.
  double* c_next = s.cell_next.data();
  const double* c_last = s.cell.data();
  double* hid = s.hidden.data();
  lstm_kernels::CellForwardInfer(h, slot, gates, g4, c_last, c_next, hid);
  lstm_kernels::CellForwardInfer(h, 1, gates + slot * g4, g4, nullptr, c_next + slot * h, hid + slot * h);
  lstm_kernels::CellForwardInfer(h, late, gates + (slot + 1) * g4, g4, c_last + (slot + 1) * h,
                                 c_next + (slot + 1) * h, hid + (slot + 1) * h);
  s.cell.swap(s.cell_next);
}

const Eigen::MatrixXd* LstmNetwork::StreamPush(const double* x) {
  eigen_assert(stream_steps_ >= 1);
  const int steps = stream_steps_;
  // The window opened at sample n uses slot n mod steps; the one opened
  // steps - 1 samples ago completes at this sample.
  const int slot = static_cast<int>(stream_count_ % steps);
  const int active = static_cast<int>(std::min<long>(stream_count_ + 1, steps));
  StreamLayerStep(lay1_, s1_, x, 0, slot, active);
  StreamLayerStep(lay2_, s2_, s1_.hidden.data(), config_.hidden1, slot, active);
  ++stream_count_;
  if (stream_count_ < steps) return nullptr;
  const int done = static_cast<int>(stream_count_ % steps);
  // The dense layer exactly as Forward's (same Eigen product on an [H2, 1] matrix).
  stream_last_ = s2_.hidden.col(done);
  const double* p = params_.data();
  const Map<const MatrixXd> w_d(p + dense_w_, config_.outputs, config_.hidden2);
  const Map<const VectorXd> b_d(p + dense_b_, config_.outputs);
  stream_out_.noalias() = w_d * stream_last_;
  stream_out_.colwise() += b_d;
  return &stream_out_;
}

void LstmNetwork::LayerBackward(const LayerLayout& lay, const Eigen::Ref<const Eigen::MatrixXd>& x, int steps,
                                int batch, const Eigen::MatrixXd* d_hidden_seq,
                                const Eigen::MatrixXd* d_hidden_last, LstmLayerCache& c, Eigen::VectorXd& grad,
                                Eigen::MatrixXd* d_x) {
  const Index h = lay.hidden;
  const Index g4 = 4 * h;
  const Index b = batch;
  const Index n = static_cast<Index>(steps) * b;
  const double* p = params_.data();
  c.w_hh_t = Map<const MatrixXd>(p + lay.w_hh, g4, h).transpose();

  c.d_h.setZero();
  c.d_c.setZero();
  for (int t = steps - 1; t >= 0; --t) {
    if (d_hidden_seq != nullptr) c.d_h += d_hidden_seq->middleCols(t * b, b);
    if (d_hidden_last != nullptr && t == steps - 1) c.d_h += *d_hidden_last;
    double* dz = c.d_gates.data() + t * b * g4;
    for (Index k = 0; k < b; ++k) {
      const Index col = t * b + k;
      lstm_kernels::CellBackward(h, c.gates.data() + col * g4, c.tanh_c.data() + col * h,
                                 t > 0 ? c.cell.data() + (col - b) * h : nullptr, c.d_h.data() + k * h,
                                 c.d_c.data() + k * h, dz + k * g4);
    }
    if (t > 0) {
      // dL/dh_{t-1} = W_hh^T dz_t
      c.d_h.setZero();
      lstm_kernels::GemmAccumulate(h, b, g4, c.w_hh_t.data(), h, dz, 1, g4, c.d_h.data(), h);
    }
  }

  // dW_ih += dZ X^T, dW_hh += dZ_{1..T-1} H_{0..T-2}^T, db += dZ 1.
  lstm_kernels::GemmAccumulate(g4, lay.in, n, c.d_gates.data(), g4, x.data(), x.outerStride(), 1,
                               grad.data() + lay.w_ih, g4);
  if (steps > 1) {
    lstm_kernels::GemmAccumulate(g4, h, n - b, c.d_gates.data() + b * g4, g4, c.hidden.data(), h, 1,
                                 grad.data() + lay.w_hh, g4);
  }
  c.bias.noalias() = c.d_gates.rowwise().sum();  // reuse the bias buffer as a temporary
  Map<VectorXd>(grad.data() + lay.b_ih, g4) += c.bias;
  Map<VectorXd>(grad.data() + lay.b_hh, g4) += c.bias;
  if (d_x != nullptr) {
    c.w_ih_t = Map<const MatrixXd>(p + lay.w_ih, g4, lay.in).transpose();
    d_x->setZero();
    lstm_kernels::GemmAccumulate(lay.in, n, g4, c.w_ih_t.data(), lay.in, c.d_gates.data(), 1, g4, d_x->data(),
                                 lay.in);
  }
}

void LstmNetwork::Backward(const Eigen::Ref<const Eigen::MatrixXd>& d_out, Eigen::VectorXd* grad,
                           Eigen::MatrixXd* d_input) {
  eigen_assert(grad != nullptr && grad->size() == num_params());
  eigen_assert(d_out.rows() == config_.outputs && d_out.cols() == batch_);
  const double* p = params_.data();
  const Map<const MatrixXd> w_d(p + dense_w_, config_.outputs, config_.hidden2);
  Map<MatrixXd> g_wd(grad->data() + dense_w_, config_.outputs, config_.hidden2);
  Map<VectorXd> g_bd(grad->data() + dense_b_, config_.outputs);
  g_wd.noalias() += d_out * last2_.transpose();
  g_bd += d_out.rowwise().sum();
  d_last2_.noalias() = w_d.transpose() * d_out;
  if (training_) d_last2_.array() *= mask2_.array();

  const MatrixXd& in2 = training_ ? dropped1_ : l1_.hidden;
  LayerBackward(lay2_, in2, steps_, batch_, nullptr, &d_last2_, l2_, *grad, &d_seq1_);
  if (training_) d_seq1_.array() *= mask1_.array();
  if (d_input != nullptr) d_input->resize(config_.inputs, x_.cols());
  LayerBackward(lay1_, x_, steps_, batch_, &d_seq1_, nullptr, l1_, *grad, d_input);
}

}  // namespace hrsg::tuners
