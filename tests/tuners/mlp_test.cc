#include "tuners/mlp.h"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

namespace hrsg::tuners {
namespace {

nlohmann::json LoadFixture() {
  const std::string path = std::string(HRSG_SOURCE_DIR) + "/tests/data/fixtures/mlp/reference.json";
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  return nlohmann::json::parse(in);
}

// Copies the fixture's state_dict ("0.weight", "0.bias", "2.weight", ...) into the network.
void LoadParams(const nlohmann::json& params, Mlp& net) {
  for (int l = 0; l < net.num_layers(); ++l) {
    const std::string key = std::to_string(2 * l);
    const auto& w = params.at(key + ".weight");
    const auto& b = params.at(key + ".bias");
    auto W = net.weight(l);
    ASSERT_EQ(w.at("shape")[0].get<int>(), W.rows());
    ASSERT_EQ(w.at("shape")[1].get<int>(), W.cols());
    const auto& wd = w.at("data");
    for (Eigen::Index i = 0; i < W.rows(); ++i)
      for (Eigen::Index j = 0; j < W.cols(); ++j) W(i, j) = wd[static_cast<std::size_t>(i * W.cols() + j)].get<double>();
    auto B = net.bias(l);
    const auto& bd = b.at("data");
    ASSERT_EQ(static_cast<Eigen::Index>(bd.size()), B.size());
    for (Eigen::Index i = 0; i < B.size(); ++i) B(i) = bd[static_cast<std::size_t>(i)].get<double>();
  }
}

Mlp::Vector Row(const nlohmann::json& rows, std::size_t i) {
  const auto& r = rows[i];
  Mlp::Vector v(static_cast<Eigen::Index>(r.size()));
  for (std::size_t j = 0; j < r.size(); ++j) v(static_cast<Eigen::Index>(j)) = r[j].get<double>();
  return v;
}

TEST(Mlp, ForwardAndBackwardMatchPyTorchFixture) {
  const auto fx = LoadFixture();
  Mlp net(PinnLayerSizes());
  LoadParams(fx.at("params"), net);
  const auto& inputs = fx.at("inputs");
  Mlp::Vector grad = Mlp::Vector::Zero(net.num_params());
  for (std::size_t s = 0; s < inputs.size(); ++s) {
    const Mlp::Vector out = net.Forward(Row(inputs, s));
    const Mlp::Vector ref = Row(fx.at("outputs"), s);
    for (Eigen::Index j = 0; j < out.size(); ++j)
      EXPECT_NEAR(out(j), ref(j), 1e-9 * std::max(1.0, std::abs(ref(j)))) << "sample " << s << " output " << j;
    net.Backward(Row(fx.at("upstream"), s));
    net.AddGradientTo(grad);
    const Mlp::Vector gin_ref = Row(fx.at("input_grad"), s);
    for (Eigen::Index j = 0; j < gin_ref.size(); ++j)
      EXPECT_NEAR(net.input_grad()(j), gin_ref(j), 1e-6 * std::abs(gin_ref(j)) + 1e-12) << "sample " << s;
  }
  // Parameter gradients of sum over samples of outputs * upstream.
  const auto& grads = fx.at("grads");
  for (int l = 0; l < net.num_layers(); ++l) {
    const std::string key = std::to_string(2 * l);
    const auto& wd = grads.at(key + ".weight").at("data");
    const auto& bd = grads.at(key + ".bias").at("data");
    double worst = 0.0;
    for (std::size_t i = 0; i < wd.size(); ++i) {
      const double ref = wd[i].get<double>(), got = grad(net.weight_offset(l) + static_cast<Eigen::Index>(i));
      worst = std::max(worst, std::abs(got - ref) / (std::abs(ref) + 1e-12));
    }
    for (std::size_t i = 0; i < bd.size(); ++i) {
      const double ref = bd[i].get<double>(), got = grad(net.bias_offset(l) + static_cast<Eigen::Index>(i));
      worst = std::max(worst, std::abs(got - ref) / (std::abs(ref) + 1e-12));
    }
    EXPECT_LT(worst, 1e-6) << "layer " << key;
  }
}

TEST(Mlp, GradientMatchesFiniteDifferences) {
  Mlp net(PinnLayerSizes());
  net.InitializeUniform(7, 1.0);
  Mlp::Vector x(3), up(3);
  x << 0.4, -0.7, 0.2;
  up << 0.3, -1.1, 0.8;
  auto loss = [&](Mlp& m) { return m.Forward(x).dot(up); };
  loss(net);
  net.Backward(up);
  Mlp::Vector grad = Mlp::Vector::Zero(net.num_params());
  net.AddGradientTo(grad);
  std::mt19937_64 rng(3);
  const double h = 1e-6;
  for (int l = 0; l < net.num_layers(); ++l) {
    const Eigen::Index begin = net.weight_offset(l);
    const Eigen::Index end = l + 1 < net.num_layers() ? net.weight_offset(l + 1) : net.num_params();
    std::uniform_int_distribution<Eigen::Index> pick(begin, end - 1);
    for (int t = 0; t < 8; ++t) {
      const Eigen::Index i = pick(rng);
      Mlp p = net;
      p.params()(i) += h;
      const double lp = loss(p);
      p.params()(i) -= 2 * h;
      const double lm = loss(p);
      const double fd = (lp - lm) / (2 * h);
      EXPECT_NEAR(grad(i), fd, 1e-7 + 1e-5 * std::abs(fd)) << "param " << i << " layer " << l;
    }
  }
  // Input gradient.
  for (int j = 0; j < 3; ++j) {
    Mlp p = net;
    Mlp::Vector xp = x, xm = x;
    xp(j) += h;
    xm(j) -= h;
    const double fd = (p.Forward(xp).dot(up) - p.Forward(xm).dot(up)) / (2 * h);
    EXPECT_NEAR(net.input_grad()(j), fd, 1e-7 + 1e-5 * std::abs(fd));
  }
}

TEST(Mlp, ImplicitGradientNormAndSgdAgreeWithExplicitGradient) {
  Mlp net(PinnLayerSizes());
  net.InitializeUniform(11, 0.5);
  Mlp::Vector x(3), up(3);
  x << -0.2, 0.9, -1.3;
  up << 1.0, 0.5, -2.0;
  net.Forward(x);
  net.Backward(up);
  Mlp::Vector grad = Mlp::Vector::Zero(net.num_params());
  net.AddGradientTo(grad);
  EXPECT_NEAR(net.GradNormSquared(), grad.squaredNorm(), 1e-12 * grad.squaredNorm());
  const Mlp::Vector expected = net.params() - 1e-3 * grad;
  net.ApplySgd(1e-3);
  EXPECT_LT((net.params() - expected).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Mlp, TanhKernelAgreesWithStdTanhAndPropagatesNaN) {
  double worst = 0.0;
  std::vector<double> v;
  for (double x = -30.0; x <= 30.0; x += 1.37e-3) v.push_back(x);
  for (double x : {0.0, -0.0, 1e-300, -1e-12, 5e-8, 19.999, 20.0, 25.0, 700.0, -1e300}) v.push_back(x);
  std::vector<double> out = v;
  TanhInPlace(out.data(), static_cast<Eigen::Index>(out.size()));
  for (std::size_t i = 0; i < v.size(); ++i) {
    const double ref = std::tanh(v[i]);
    const double err = ref == 0.0 ? std::abs(out[i]) : std::abs(out[i] - ref) / std::abs(ref);
    worst = std::max(worst, err);
  }
  EXPECT_LT(worst, 4.0 * std::numeric_limits<double>::epsilon());
  double bad[2] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()};
  TanhInPlace(bad, 2);
  EXPECT_TRUE(std::isnan(bad[0]));
  EXPECT_FALSE(std::isfinite(bad[1]));  // documented: Inf gives NaN, so the fault checks see it
}

TEST(Mlp, SinglePrecisionMatchesDouble) {
  Mlp net(PinnLayerSizes());
  net.InitializeUniform(5, 1.0);
  MlpF netf(PinnLayerSizes());
  netf.params() = net.params().cast<float>();
  Mlp::Vector x(3);
  x << 0.3, -0.4, 0.9;
  const Mlp::Vector out = net.Forward(x);
  const MlpF::Vector outf = netf.Forward(x.cast<float>());
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(outf(j), out(j), 1e-5);
}

TEST(Mlp, InitialisationIsSeededAndZeroOutputScaleGivesZeroOutput) {
  Mlp a(PinnLayerSizes()), b(PinnLayerSizes()), c(PinnLayerSizes());
  a.InitializeUniform(42, 0.0);
  b.InitializeUniform(42, 0.0);
  c.InitializeUniform(43, 0.0);
  EXPECT_EQ(a.params(), b.params());
  EXPECT_NE(a.params(), c.params());
  Mlp::Vector x(3);
  x << 1.0, -2.0, 3.0;
  EXPECT_EQ(a.Forward(x), Mlp::Vector::Zero(3));
  EXPECT_EQ(a.num_params(), 3 * 256 + 256 + 256 * 128 + 128 + 128 * 64 + 64 + 64 * 32 + 32 + 32 * 3 + 3);
  // PyTorch bound 1/sqrt(fan_in) on the first layer.
  EXPECT_LE(a.weight(0).cwiseAbs().maxCoeff(), 1.0 / std::sqrt(3.0));
  EXPECT_GT(a.weight(0).cwiseAbs().maxCoeff(), 0.5 / std::sqrt(3.0));
}

// ApplySgd is deferred into the next Forward (one pass over W for the update
// and W a). Reading the parameters in between, or not, must give the same bits.
TEST(Mlp, DeferredUpdateMatchesUpdateAppliedAtOnceBitForBit) {
  Mlp fused(PinnLayerSizes());
  fused.InitializeUniform(21, 0.5);
  Mlp flushed = fused;
  Mlp::Vector x(3), up(3);
  for (int k = 0; k < 6; ++k) {
    x << 0.3 * k - 0.5, 0.2 - 0.1 * k, 0.05 * k * k;
    up << 1.0 - 0.3 * k, 0.5, 0.1 * k - 0.7;
    const Mlp::Vector out_fused = fused.Forward(x);
    const Mlp::Vector out_flushed = flushed.Forward(x);
    ASSERT_EQ(out_fused, out_flushed) << "step " << k;
    fused.Backward(up);
    flushed.Backward(up);
    ASSERT_EQ(fused.input_grad(), flushed.input_grad()) << "step " << k;
    const Mlp::Vector before = flushed.params();
    fused.ApplySgd(1e-2);
    flushed.ApplySgd(1e-2);
    EXPECT_TRUE(fused.has_pending_update());
    // Every accessor applies the pending update first.
    EXPECT_NE(flushed.weight(1)(2, 3), before(flushed.weight_offset(1) + 2 * 256 + 3));
    EXPECT_FALSE(flushed.has_pending_update());
  }
  fused.Forward(x);
  flushed.Forward(x);
  EXPECT_FALSE(fused.has_pending_update());
  EXPECT_EQ(fused.params(), flushed.params());
  // A copy carries the pending update, and const access sees it.
  fused.Backward(up);
  fused.ApplySgd(1e-2);
  const Mlp copy = fused;
  flushed.Backward(up);
  flushed.ApplySgd(1e-2);
  EXPECT_EQ(copy.params(), flushed.params());
  EXPECT_TRUE(copy.ParamsFinite());
  // The storage is on a 64-byte boundary, in copies too.
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(copy.params().data()) % 64, 0u);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(fused.params().data()) % 64, 0u);
}

// Every kernel path the CPU has gives the bits of the baseline (SSE2) path:
// forward, input gradient, gradient norm and parameters after online steps,
// in double and in float.
template <typename Scalar>
void RunSteps(MlpKernelPath path, std::vector<Scalar>* trace, typename MlpT<Scalar>::Vector* params) {
  ASSERT_TRUE(SetMlpKernelPath(path));
  MlpT<Scalar> net(PinnLayerSizes());
  net.InitializeUniform(13, Scalar(0.7));
  typename MlpT<Scalar>::Vector x(3), up(3);
  trace->clear();
  for (int k = 0; k < 8; ++k) {
    x << Scalar(0.9 - 0.2 * k), Scalar(0.1 * k), Scalar(-0.4 + 0.15 * k);
    up << Scalar(0.5), Scalar(-1.0 + 0.25 * k), Scalar(0.3);
    const auto& out = net.Forward(x);
    trace->insert(trace->end(), out.data(), out.data() + out.size());
    net.Backward(up);
    trace->insert(trace->end(), net.input_grad().data(), net.input_grad().data() + 3);
    trace->push_back(net.GradNormSquared());
    net.ApplySgd(Scalar(0.05));
  }
  *params = net.params();
}

template <typename Scalar>
int CheckPathsAgree() {
  std::vector<Scalar> ref_trace, trace;
  typename MlpT<Scalar>::Vector ref_params, params;
  RunSteps<Scalar>(MlpKernelPath::kBaseline, &ref_trace, &ref_params);
  using Bits = std::conditional_t<sizeof(Scalar) == 8, std::uint64_t, std::uint32_t>;
  int compared = 0;
  for (MlpKernelPath p : {MlpKernelPath::kAvx2, MlpKernelPath::kAvx512}) {
    if (!SetMlpKernelPath(p)) continue;
    RunSteps<Scalar>(p, &trace, &params);
    EXPECT_EQ(trace.size(), ref_trace.size());
    for (std::size_t i = 0; i < std::min(trace.size(), ref_trace.size()); ++i)
      EXPECT_EQ(std::bit_cast<Bits>(trace[i]), std::bit_cast<Bits>(ref_trace[i]))
          << "path " << static_cast<int>(p) << " value " << i;
    EXPECT_EQ(params, ref_params) << "path " << static_cast<int>(p);
    ++compared;
  }
  return compared;
}

TEST(Mlp, EveryKernelPathGivesTheSameBits) {
  const MlpKernelPath active = ActiveMlpKernelPath();
  const int compared = CheckPathsAgree<double>();
  CheckPathsAgree<float>();
  ASSERT_TRUE(SetMlpKernelPath(MlpKernelPath::kAuto));
  EXPECT_EQ(ActiveMlpKernelPath(), active);
  EXPECT_NE(active, MlpKernelPath::kAuto);
  if (compared == 0) GTEST_SKIP() << "only the baseline path is available on this CPU";
  RecordProperty("paths_compared_with_baseline", compared);
}

TEST(Mlp, RejectsBadSizes) {
  EXPECT_THROW(Mlp({3}), std::invalid_argument);
  EXPECT_THROW(Mlp({3, 0, 3}), std::invalid_argument);
}

}  // namespace
}  // namespace hrsg::tuners
