// Tests of the LSTM network, its model file and its trainer: parity with
// PyTorch 1.13 (tests/data/fixtures/lstm/reference.json), finite differences,
// refusal of bad files, and a small seeded training run.
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tuners/lstm_kernels.h"
#include "tuners/lstm_model.h"
#include "tuners/lstm_network.h"
#include "tuners/lstm_trainer.h"
#include "tests/support/files.h"
#include "tests/support/fixtures.h"

namespace hrsg::tuners {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using nlohmann::json;

const std::string kFixturePath = (test_support::FixturesDir() / "lstm" / "reference.json").string();


const json& Fixture() {
  static const json j = json::parse(test_support::Slurp(kFixturePath));
  return j;
}

// inputs [B][T][F] (batch_first) -> time-major [F, T B].
MatrixXd FixtureInputs(int* batch) {
  const json& in = Fixture().at("inputs");
  const int b_count = static_cast<int>(in.size());
  const int steps = static_cast<int>(in[0].size());
  const int feats = static_cast<int>(in[0][0].size());
  MatrixXd x(feats, steps * b_count);
  for (int b = 0; b < b_count; ++b) {
    for (int t = 0; t < steps; ++t) {
      for (int f = 0; f < feats; ++f) x(f, t * b_count + b) = in[b][t][f].get<double>();
    }
  }
  *batch = b_count;
  return x;
}

MatrixXd FixtureMatrix(const char* key) {  // [B][3] -> [3, B]
  const json& a = Fixture().at(key);
  MatrixXd m(a[0].size(), a.size());
  for (std::size_t b = 0; b < a.size(); ++b) {
    for (std::size_t k = 0; k < a[b].size(); ++k) m(static_cast<Index>(k), static_cast<Index>(b)) = a[b][k].get<double>();
  }
  return m;
}

// max_k |a_k - b_k| / max(|b_k|, floor * max|b|): relative error with a floor
// so that near-zero reference entries are compared at the tensor's scale.
double RelError(const MatrixXd& a, const MatrixXd& b, double floor = 1e-3) {
  const double scale = b.cwiseAbs().maxCoeff();
  double worst = 0.0;
  for (Index k = 0; k < a.size(); ++k) {
    const double den = std::max(std::abs(b.data()[k]), floor * scale);
    worst = std::max(worst, std::abs(a.data()[k] - b.data()[k]) / den);
  }
  return worst;
}

TEST(LstmModel, FixtureLoadsAsModelWithPaperShapes) {
  LstmModel model = LoadLstmModel(kFixturePath);
  const LstmNetworkConfig& c = model.network().config();
  EXPECT_EQ(c.inputs, 4);
  EXPECT_EQ(c.hidden1, 50);
  EXPECT_EQ(c.hidden2, 25);
  EXPECT_EQ(c.outputs, 3);
  EXPECT_EQ(model.window(), 30);  // absent: default
  EXPECT_EQ(model.network().num_params(), 200 * 4 + 200 * 50 + 400 + 100 * 50 + 100 * 25 + 200 + 75 + 3);
  // Absent normalisation is the identity.
  EXPECT_EQ(model.normalization().input_std, VectorXd::Ones(4));
  EXPECT_EQ(model.normalization().target_mean, VectorXd::Zero(3));
  // Row-major data lands at (row, col): lstm1.weight_ih_l0[1][2] is data[1 * 4 + 2].
  const int k = model.network().FindTensor("lstm1.weight_ih_l0");
  ASSERT_GE(k, 0);
  EXPECT_EQ(model.network().Tensor(k)(1, 2),
            Fixture()["params"]["lstm1.weight_ih_l0"]["data"][6].get<double>());
}

TEST(LstmNetwork, ForwardMatchesPyTorchFixture) {
  LstmModel model = LoadLstmModel(kFixturePath);
  int batch = 0;
  const MatrixXd x = FixtureInputs(&batch);
  const MatrixXd expected = FixtureMatrix("outputs");
  const MatrixXd out = model.network().Forward(x, batch, LstmMode::kInference);
  EXPECT_LT(RelError(out, expected, 0.0), 1e-9);

  // Batch-1 inference of each window gives the same outputs.
  const int steps = static_cast<int>(x.cols() / batch);
  MatrixXd window(4, steps);
  for (int b = 0; b < batch; ++b) {
    for (int t = 0; t < steps; ++t) window.col(t) = x.col(t * batch + b);
    const MatrixXd y = model.network().Infer(window);
    EXPECT_LT(RelError(y, expected.col(b), 0.0), 1e-9) << "window " << b;
  }
  // Through the model (identity normalisation) as gains.
  for (int t = 0; t < steps; ++t) window.col(t) = x.col(t * batch + 0);
  const Gains g = model.Predict(window);
  EXPECT_NEAR(g.kp, expected(0, 0), 1e-9 * std::abs(expected(0, 0)));
  EXPECT_NEAR(g.ki, expected(1, 0), 1e-9 * std::abs(expected(1, 0)));
  EXPECT_NEAR(g.kff, expected(2, 0), 1e-9 * std::abs(expected(2, 0)));
}

// The kernels' contract (tuners/lstm_kernels.h): every output element is one
// fixed sequence of IEEE operations, whatever the blocking, the clone or the
// direction. Each kernel is checked bit for bit against the plain scalar loop
// of that sequence, for sizes that give every block width, overlapping last
// vectors and scalar tails (the shipped network's 200 x 50 and 100 x 25
// included). Any blocking change that reorders a sum fails here.
double KernelExp(double x) {
  double y = 0.0;
  lstm_kernels::Exp(1, &x, &y);
  return y;
}

TEST(LstmKernels, GemmAndGemvComputeThePlainAscendingSumsBitForBit) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  const std::pair<int, int> shapes[] = {{200, 50}, {100, 25}, {200, 5}, {13, 7}, {40, 3}, {5, 9}, {64, 4}, {72, 2}, {8, 1}};
  for (const auto& [m, k] : shapes) {
    for (const int n : {1, 2, 3, 4, 5, 6, 7, 11, 12, 13, 30}) {
      // B(p, j) = b[p * b_row + j * b_col], both layouts the network uses.
      for (const bool b_transposed : {false, true}) {
        MatrixXd a(m, k), c0(m, n);
        VectorXd b(k * n);
        for (Index i = 0; i < a.size(); ++i) a.data()[i] = normal(rng);
        for (Index i = 0; i < b.size(); ++i) b[i] = normal(rng);
        for (Index i = 0; i < c0.size(); ++i) c0.data()[i] = normal(rng);
        const Index b_row = b_transposed ? n : 1, b_col = b_transposed ? 1 : k;
        MatrixXd ref = c0, got = c0;
        for (Index j = 0; j < n; ++j) {
          for (Index i = 0; i < m; ++i) {
            double acc = c0(i, j);
            for (Index p = 0; p < k; ++p) acc = acc + a(i, p) * b[p * b_row + j * b_col];
            ref(i, j) = acc;
          }
        }
        lstm_kernels::GemmAccumulate(m, n, k, a.data(), m, b.data(), b_row, b_col, got.data(), m);
        for (Index i = 0; i < ref.size(); ++i) {
          ASSERT_EQ(got.data()[i], ref.data()[i]) << m << " x " << n << " x " << k << " element " << i;
        }
        // GemmFrom: every column from one initial column, C's contents ignored.
        MatrixXd from = MatrixXd::Constant(m, n, 1e300), ref_from(m, n);
        for (Index j = 0; j < n; ++j) {
          for (Index i = 0; i < m; ++i) {
            double acc = c0(i, 0);
            for (Index p = 0; p < k; ++p) acc = acc + a(i, p) * b[p * b_row + j * b_col];
            ref_from(i, j) = acc;
          }
        }
        lstm_kernels::GemmFrom(m, n, k, c0.data(), a.data(), m, b.data(), b_row, b_col, from.data(), m);
        for (Index i = 0; i < ref_from.size(); ++i) {
          ASSERT_EQ(from.data()[i], ref_from.data()[i]) << "from: " << m << " x " << n << " x " << k << " element " << i;
        }
        if (n == 1 && !b_transposed) {
          for (const bool descending : {false, true}) {
            VectorXd gv = c0.col(0);
            lstm_kernels::GemvAccumulate(m, k, a.data(), m, b.data(), gv.data(), descending);
            for (Index i = 0; i < m; ++i) ASSERT_EQ(gv[i], ref(i, 0)) << m << " x " << k << " row " << i;
          }
        }
        EXPECT_GT((ref - c0).norm(), 1e-3);  // the product did change C (the test can fail)
      }
    }
  }
}

TEST(LstmKernels, CellForwardAndItsInferenceFormAreThePlainGateAndCellFormulasBitForBit) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0.0, 3.0);
  for (int hidden = 1; hidden <= 70; hidden += (hidden < 20 ? 1 : 5)) {
    for (const bool first_step : {true, false}) {
      std::vector<double> z(4 * hidden), c_prev(hidden);
      for (double& v : z) v = normal(rng);
      for (double& v : c_prev) v = normal(rng);
      z[0] = 800.0;  // beyond the exponential's clamp at both ends
      if (hidden > 1) z[1] = -800.0;
      std::vector<double> zk = z, c(hidden), tanh_c(hidden), h(hidden);
      lstm_kernels::CellForward(hidden, zk.data(), first_step ? nullptr : c_prev.data(), c.data(), tanh_c.data(),
                                h.data());
      auto sigma = [](double x) { return 1.0 / (1.0 + KernelExp(-x)); };
      auto tanh = [](double x) { return 1.0 - 2.0 / (1.0 + KernelExp(2.0 * x)); };
      for (int j = 0; j < hidden; ++j) {
        const double i = sigma(z[j]), f = sigma(z[hidden + j]), g = tanh(z[2 * hidden + j]),
                     o = sigma(z[3 * hidden + j]);
        double cell = i * g;
        if (!first_step) cell = f * c_prev[j] + cell;
        ASSERT_EQ(zk[j], i) << "H " << hidden << " unit " << j;
        ASSERT_EQ(zk[hidden + j], f) << "H " << hidden << " unit " << j;
        ASSERT_EQ(zk[2 * hidden + j], g) << "H " << hidden << " unit " << j;
        ASSERT_EQ(zk[3 * hidden + j], o) << "H " << hidden << " unit " << j;
        ASSERT_EQ(c[j], cell) << "H " << hidden << " unit " << j;
        ASSERT_EQ(tanh_c[j], tanh(cell)) << "H " << hidden << " unit " << j;
        ASSERT_EQ(h[j], o * tanh(cell)) << "H " << hidden << " unit " << j;
      }
      // The inference form, three columns at once: the same c and h, z untouched.
      std::vector<double> z3, c_prev3, c3(3 * hidden), h3(3 * hidden);
      for (int q = 0; q < 3; ++q) {
        z3.insert(z3.end(), z.begin(), z.end());
        c_prev3.insert(c_prev3.end(), c_prev.begin(), c_prev.end());
      }
      for (int j = 0; j < 4 * hidden; ++j) z3[4 * hidden + j] = 0.5 * z[j];  // a different middle column
      const std::vector<double> z3_in = z3;
      lstm_kernels::CellForwardInfer(hidden, 3, z3.data(), 4 * hidden, first_step ? nullptr : c_prev3.data(),
                                     c3.data(), h3.data());
      EXPECT_EQ(z3, z3_in);
      for (int q = 0; q < 3; ++q) {
        std::vector<double> zq(z3_in.begin() + q * 4 * hidden, z3_in.begin() + (q + 1) * 4 * hidden);
        std::vector<double> cq(hidden), tq(hidden), hq(hidden);
        lstm_kernels::CellForward(hidden, zq.data(), first_step ? nullptr : c_prev.data(), cq.data(), tq.data(),
                                  hq.data());
        for (int j = 0; j < hidden; ++j) {
          ASSERT_EQ(c3[q * hidden + j], cq[j]) << "H " << hidden << " column " << q << " unit " << j;
          ASSERT_EQ(h3[q * hidden + j], hq[j]) << "H " << hidden << " column " << q << " unit " << j;
        }
      }
      // The exponential: ~1 ulp of libm's over the gates' range.
      for (double x = -30.0; x <= 30.0; x += 0.37) EXPECT_NEAR(KernelExp(x), std::exp(x), 4e-16 * std::exp(x));
    }
  }
}

// The streaming inference (every open window one column of the layer's
// product) gives each window's Infer() output bit for bit: the shipped
// network's sizes and odd ones, windows of 30, 1, 2 and 7 samples, a reset in
// mid-stream, and Forward calls in between (the stream has its own buffers).
TEST(LstmNetwork, StreamPushIsInferOfEveryWindowBitForBit) {
  const LstmNetworkConfig configs[] = {{5, 50, 25, 3, 0.2}, {3, 13, 7, 3, 0.2}, {4, 9, 17, 2, 0.0}};
  long windows = 0;
  for (const LstmNetworkConfig& c : configs) {
    LstmNetwork net(c);
    net.InitializePyTorch(17);
    for (const int steps : {30, 1, 2, 7}) {
      std::mt19937_64 rng(3);
      std::normal_distribution<double> normal(0.0, 2.0);
      MatrixXd xs(c.inputs, 150);
      for (Index i = 0; i < xs.size(); ++i) xs.data()[i] = normal(rng);
      net.StreamReset(steps);
      int since_reset = 0;
      for (Index k = 0; k < xs.cols(); ++k) {
        if (k == 90) {
          net.StreamReset(steps);
          since_reset = 0;
        }
        const MatrixXd* y = net.StreamPush(xs.col(k).data());
        ++since_reset;
        if (since_reset < steps) {
          ASSERT_EQ(y, nullptr) << "steps " << steps << " sample " << k;
          continue;
        }
        ASSERT_NE(y, nullptr) << "steps " << steps << " sample " << k;
        const MatrixXd streamed = *y;
        const MatrixXd& inferred = net.Infer(xs.middleCols(k - steps + 1, steps));
        ASSERT_EQ(streamed.rows(), c.outputs);
        for (Index i = 0; i < inferred.size(); ++i) {
          ASSERT_EQ(streamed.data()[i], inferred.data()[i])
              << "H " << c.hidden1 << "/" << c.hidden2 << " steps " << steps << " sample " << k << " output " << i;
        }
        ++windows;
      }
    }
  }
  EXPECT_EQ(windows, 3 * ((150 - 29 - 29) + 150 + (150 - 2) + (150 - 12)));
}

TEST(LstmNetwork, BpttGradientsMatchPyTorchFixture) {
  LstmModel model = LoadLstmModel(kFixturePath);
  LstmNetwork& net = model.network();
  int batch = 0;
  const MatrixXd x = FixtureInputs(&batch);
  const MatrixXd targets = FixtureMatrix("targets");
  const MatrixXd out = net.Forward(x, batch, LstmMode::kInference);
  const double n = static_cast<double>(out.size());
  const double loss = (out - targets).squaredNorm() / n;
  EXPECT_NEAR(loss, Fixture()["loss"].get<double>(), 1e-12 * loss);

  VectorXd grad = VectorXd::Zero(net.num_params());
  net.Backward(2.0 / n * (out - targets), &grad);
  for (const LstmTensorInfo& info : net.tensors()) {
    const json& ref = Fixture()["grads"][info.name];
    MatrixXd expected(info.rows, info.cols);
    for (Index k = 0; k < info.rows * info.cols; ++k) {
      expected(k / info.cols, k % info.cols) = ref["data"][static_cast<std::size_t>(k)].get<double>();
    }
    const MatrixXd got = Eigen::Map<const MatrixXd>(grad.data() + info.offset, info.rows, info.cols);
    EXPECT_LT(RelError(got, expected), 1e-6) << info.name;
    EXPECT_LT((got - expected).norm(), 1e-9 * expected.norm()) << info.name;
  }
}

// Central differences of L = sum(w .* net(x)) against Backward, in training
// mode (the same dropout masks for every evaluation: the generator is
// re-seeded), over random parameters of every tensor and over the inputs.
TEST(LstmNetwork, FiniteDifferenceGradientOfWholeNetwork) {
  LstmNetworkConfig config;  // the paper's sizes
  config.dropout = 0.3;
  LstmNetwork net(config);
  net.InitializePyTorch(7);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0.0, 1.0);
  const int batch = 3, steps = 8;
  MatrixXd x(4, steps * batch), w(3, batch);
  for (Index k = 0; k < x.size(); ++k) x.data()[k] = normal(rng);
  for (Index k = 0; k < w.size(); ++k) w.data()[k] = normal(rng);

  auto loss = [&](const MatrixXd& input) {
    std::mt19937_64 mask_rng(99);
    return net.Forward(input, batch, LstmMode::kTraining, &mask_rng).cwiseProduct(w).sum();
  };
  loss(x);
  VectorXd grad = VectorXd::Zero(net.num_params());
  MatrixXd d_x;
  {
    std::mt19937_64 mask_rng(99);
    net.Forward(x, batch, LstmMode::kTraining, &mask_rng);
    net.Backward(w, &grad, &d_x);
  }
  const double h = 1e-6;
  int checked = 0;
  for (const LstmTensorInfo& info : net.tensors()) {
    for (int sample = 0; sample < 6; ++sample) {
      const Index k = info.offset + static_cast<Index>(UniformUnit(rng) * static_cast<double>(info.rows * info.cols));
      const double saved = net.params()[k];
      net.params()[k] = saved + h;
      const double up = loss(x);
      net.params()[k] = saved - h;
      const double down = loss(x);
      net.params()[k] = saved;
      const double fd = (up - down) / (2.0 * h);
      EXPECT_NEAR(grad[k], fd, 1e-6 * std::max(std::abs(fd), 1e-2)) << info.name << " element " << k - info.offset;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 60);
  ASSERT_EQ(d_x.rows(), 4);
  ASSERT_EQ(d_x.cols(), steps * batch);
  for (Index k : {Index{0}, Index{5}, Index{13}, Index{50}, Index{95}}) {
    MatrixXd xp = x, xm = x;
    xp.data()[k] += h;
    xm.data()[k] -= h;
    const double fd = (loss(xp) - loss(xm)) / (2.0 * h);
    EXPECT_NEAR(d_x.data()[k], fd, 1e-6 * std::max(std::abs(fd), 1e-2)) << "input element " << k;
  }
}

TEST(LstmNetwork, DropoutIsInvertedSeededAndOffInInference) {
  LstmNetworkConfig config;
  config.dropout = 0.5;
  LstmNetwork net(config);
  net.InitializePyTorch(3);
  const int batch = 64, steps = 10;
  MatrixXd x = MatrixXd::Constant(4, steps * batch, 0.5);
  std::mt19937_64 a(5), b(5);
  const MatrixXd train1 = net.Forward(x, batch, LstmMode::kTraining, &a);
  const MatrixXd train2 = net.Forward(x, batch, LstmMode::kTraining, &b);
  EXPECT_EQ(train1, train2);  // same seed, same masks
  const MatrixXd infer = net.Forward(x, batch, LstmMode::kInference);
  // Identical windows: inference gives one output for all, dropout spreads them.
  for (int k = 1; k < batch; ++k) EXPECT_EQ(infer.col(k), infer.col(0));
  EXPECT_GT((train1.colwise() - train1.col(0)).norm(), 1e-3);

  // Without dropout, training mode is inference mode and draws nothing.
  LstmNetworkConfig no_drop = config;
  no_drop.dropout = 0.0;
  LstmNetwork plain(no_drop);
  plain.params() = net.params();
  std::mt19937_64 c(5);
  const std::mt19937_64 c_before = c;
  EXPECT_EQ(plain.Forward(x, batch, LstmMode::kTraining, &c), infer);
  EXPECT_TRUE(c == c_before);
}

LstmModel RandomModel(std::uint64_t seed) {
  LstmNetwork net;
  net.InitializePyTorch(seed);
  LstmNormalization norm;
  norm.input_mean = (VectorXd(4) << 0.1, 515.0, 545.0, 0.9).finished();
  norm.input_std = (VectorXd(4) << 1.5, 1.7, 12.0, 0.3).finished();
  norm.target_mean = (VectorXd(3) << 0.12, 1.1e-3, 0.02).finished();
  norm.target_std = (VectorXd(3) << 0.03, 2e-4, 0.005).finished();
  return LstmModel(std::move(net), norm, 20);
}

TEST(LstmModel, SaveLoadRoundTripIsExact) {
  LstmModel model = RandomModel(21);
  model.set_training_report_json(R"({"epochs": 3, "test_mse": 0.25})");
  const std::string text = SerializeLstmModel(model);
  LstmModel back = ParseLstmModel(text, "memory");
  EXPECT_EQ(back.window(), 20);
  EXPECT_EQ(back.network().params(), model.network().params());  // bit for bit
  EXPECT_EQ(back.normalization().input_std, model.normalization().input_std);
  EXPECT_EQ(back.normalization().target_mean, model.normalization().target_mean);
  EXPECT_EQ(json::parse(back.training_report_json())["epochs"], 3);

  MatrixXd window(4, 20);
  for (int t = 0; t < 20; ++t) window.col(t) << 0.1 * t, 515.0 + 0.05 * t, 545.0, 0.8;
  EXPECT_EQ(back.Predict(window), model.Predict(window));

  const std::string path = ::testing::TempDir() + "lstm_round_trip.json";
  SaveLstmModel(model, path);
  EXPECT_EQ(LoadLstmModel(path).network().params(), model.network().params());
}

// Expects ParseLstmModel(text) to throw a message containing every `needle`.
void ExpectRefused(const std::string& text, std::initializer_list<std::string> needles) {
  try {
    ParseLstmModel(text, "bad_model.json");
    ADD_FAILURE() << "accepted a bad model; expected a message with " << *needles.begin();
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad_model.json"), std::string::npos) << what;
    for (const std::string& n : needles) EXPECT_NE(what.find(n), std::string::npos) << what;
  }
}

TEST(LstmModel, RefusesBadFilesNamingTheTensor) {
  const json good = json::parse(SerializeLstmModel(RandomModel(1)));
  {  // wrong shape
    json j = good;
    j["params"]["lstm1.weight_hh_l0"]["shape"] = {200, 49};
    ExpectRefused(j.dump(), {"lstm1.weight_hh_l0", "[200, 49]"});
  }
  {  // wrong shape with consistent data elsewhere: the dense layer for 24 hidden units
    json j = good;
    j["params"]["dense.weight"]["shape"] = {3, 24};
    ExpectRefused(j.dump(), {"dense.weight", "[3, 24]", "[3, 25]"});
  }
  {  // data length does not match the shape
    json j = good;
    j["params"]["lstm2.bias_hh_l0"]["data"].erase(0);
    ExpectRefused(j.dump(), {"lstm2.bias_hh_l0", "100"});
  }
  {  // missing tensor
    json j = good;
    j["params"].erase("dense.bias");
    ExpectRefused(j.dump(), {"dense.bias", "missing"});
  }
  {  // unexpected tensor (a two-layer nn.LSTM, say)
    json j = good;
    j["params"]["lstm1.weight_ih_l1"] = good["params"]["lstm1.weight_ih_l0"];
    ExpectRefused(j.dump(), {"lstm1.weight_ih_l1", "unexpected"});
  }
  {  // NaN as nlohmann writes it (null)
    json j = good;
    j["params"]["lstm2.weight_ih_l0"]["data"][17] = std::nan("");
    ExpectRefused(j.dump(), {"lstm2.weight_ih_l0", "element 17"});
  }
  {  // NaN and Infinity as Python's json module writes them
    json j = good;
    j["params"]["lstm1.bias_ih_l0"]["data"][3] = 12345.5;
    std::string text = j.dump();
    const std::size_t at = text.find("12345.5");
    ASSERT_NE(at, std::string::npos);
    ExpectRefused(text.replace(at, 7, "NaN"), {"lstm1.bias_ih_l0", "NaN"});
    ExpectRefused(text.replace(at, 3, "Infinity"), {"lstm1.bias_ih_l0"});
  }
  {  // overflowing literal
    json j = good;
    j["params"]["dense.bias"]["data"][1] = 12345.5;
    std::string text = j.dump();
    text.replace(text.find("12345.5"), 7, "1e999");
    ExpectRefused(text, {"dense.bias"});
  }
  {  // bad normalisation
    json j = good;
    j["normalization"]["input_std"][2] = 0.0;
    ExpectRefused(j.dump(), {"input_std[2]"});
  }
  {  // bad window
    json j = good;
    j["window"] = 0;
    ExpectRefused(j.dump(), {"window"});
  }
  ExpectRefused(good.dump().substr(0, 1000), {"not valid JSON"});  // truncated
  ExpectRefused("[1, 2]", {"object"});
  ExpectRefused("{\"window\": 30}", {"params"});
  // The file name is in the message when loading from disk.
  try {
    LoadLstmModel("/nonexistent/dir/model.json");
    ADD_FAILURE() << "loaded a missing file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/model.json"), std::string::npos);
  }
}

TEST(AdamOptimizer, MatchesTorchUpdateForTwoSteps) {
  // torch.optim.Adam, lr 0.1: step 1 moves by lr * g / (|g| + eps) exactly;
  // step 2 by the bias-corrected moments.
  AdamOptimizer adam(2, 0.1, 0.9, 0.999, 1e-8);
  VectorXd p = (VectorXd(2) << 1.0, -2.0).finished();
  const VectorXd g1 = (VectorXd(2) << 0.5, -4.0).finished();
  adam.Step(p, g1);
  EXPECT_NEAR(p[0], 1.0 - 0.1 * 0.5 / (0.5 + 1e-8), 1e-15);
  EXPECT_NEAR(p[1], -2.0 + 0.1 * 4.0 / (4.0 + 1e-8), 1e-15);
  const VectorXd g2 = (VectorXd(2) << -1.0, 2.0).finished();
  adam.Step(p, g2);
  const double m0 = 0.9 * 0.1 * 0.5 + 0.1 * -1.0, v0 = 0.999 * 0.001 * 0.25 + 0.001 * 1.0;
  const double expected0 = (1.0 - 0.1 * 0.5 / (0.5 + 1e-8)) -
                           0.1 / (1.0 - 0.81) * m0 / (std::sqrt(v0) / std::sqrt(1.0 - 0.999 * 0.999) + 1e-8);
  EXPECT_NEAR(p[0], expected0, 1e-14);
  EXPECT_EQ(adam.steps(), 2);
}

// A learnable synthetic task: windows of a smooth random series, targets
// smooth functions of the window (its mean, its last trend, a nonlinearity).
LstmWindowSet SyntheticSet(std::uint64_t seed, Index length, int window) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  LstmWindowSet set;
  set.window = window;
  set.features.resize(4, length);
  VectorXd state = VectorXd::Zero(4);
  for (Index c = 0; c < length; ++c) {
    for (int f = 0; f < 4; ++f) state[f] = 0.95 * state[f] + 0.3 * normal(rng);
    set.features.col(c) = state;
  }
  set.features.row(1).array() += 515.0;  // a raw offset the normalisation must remove
  for (Index e = window - 1; e < length; e += 2) set.ends.push_back(e);
  set.targets.resize(3, set.size());
  for (Index k = 0; k < set.size(); ++k) {
    const auto w = set.features.middleCols(set.ends[static_cast<std::size_t>(k)] - window + 1, window);
    set.targets(0, k) = 0.1 + 0.02 * w.row(0).mean();
    set.targets(1, k) = 1e-3 * (1.0 + 0.2 * std::tanh(w(2, window - 1) - w(2, 0)));
    set.targets(2, k) = 0.02 + 0.005 * std::sin(w.row(3).mean());
  }
  return set;
}

TEST(LstmTrainer, LowersValidationLossAndIsBitIdenticalForOneSeed) {
  const LstmWindowSet train = SyntheticSet(1, 2400, 12);
  const LstmWindowSet val = SyntheticSet(2, 600, 12);
  LstmTrainerConfig config;
  config.max_epochs = 4;
  config.patience = 3;
  config.batch_size = 32;
  config.seed = 42;
  LstmNetworkConfig net_config;  // the paper's network, dropout on

  // Validation loss of the untrained (seeded) network, on the same scaling.
  const LstmNormalization norm = FitNormalization(train);
  LstmNetwork untrained(net_config);
  untrained.InitializePyTorch(config.seed);
  const double initial = EvaluateLstm(untrained, NormalizeWindows(val, norm));

  int callbacks = 0;
  LstmTrainingResult r1;
  LstmModel m1 = TrainLstmModel(net_config, train, val, config, &r1, [&](const LstmEpochReport& e) {
    ++callbacks;
    EXPECT_EQ(e.epoch, callbacks);
    EXPECT_TRUE(std::isfinite(e.train_loss));
    EXPECT_GT(e.samples_per_s, 0.0);
  });
  EXPECT_EQ(callbacks, static_cast<int>(r1.history.size()));
  EXPECT_GE(r1.best_epoch, 1);
  EXPECT_LT(r1.best_val_loss, 0.5 * initial) << "initial " << initial;
  // The restored weights are the best epoch's.
  EXPECT_DOUBLE_EQ(EvaluateLstm(m1.network(), NormalizeWindows(val, m1.normalization())), r1.best_val_loss);

  LstmTrainingResult r2;
  LstmModel m2 = TrainLstmModel(net_config, train, val, config, &r2);
  EXPECT_EQ(m1.network().params(), m2.network().params());  // bit-identical
  ASSERT_EQ(r1.history.size(), r2.history.size());
  for (std::size_t k = 0; k < r1.history.size(); ++k) {
    EXPECT_EQ(r1.history[k].train_loss, r2.history[k].train_loss);
    EXPECT_EQ(r1.history[k].val_loss, r2.history[k].val_loss);
  }
  config.seed = 43;
  config.max_epochs = 1;
  LstmModel m3 = TrainLstmModel(net_config, train, val, config);
  EXPECT_NE(m3.network().params(), m1.network().params());
}

TEST(LstmTrainer, EarlyStoppingRestoresBestEpoch) {
  const LstmWindowSet train = SyntheticSet(3, 600, 8);
  const LstmWindowSet val = SyntheticSet(4, 300, 8);
  LstmTrainerConfig config;
  config.max_epochs = 50;
  config.patience = 1;
  config.learning_rate = 0.05;  // large steps: validation soon stops improving
  LstmTrainingResult r;
  LstmModel m = TrainLstmModel(LstmNetworkConfig{}, train, val, config, &r);
  EXPECT_TRUE(r.stopped_early);
  EXPECT_LT(static_cast<int>(r.history.size()), config.max_epochs);
  EXPECT_EQ(r.history.size(), static_cast<std::size_t>(r.best_epoch + config.patience));
  EXPECT_FALSE(r.history.back().improved);
  EXPECT_DOUBLE_EQ(EvaluateLstm(m.network(), NormalizeWindows(val, m.normalization())), r.best_val_loss);
}

TEST(LstmTrainer, RejectsInvalidConfigAndSets) {
  LstmTrainerConfig bad;
  bad.batch_size = 0;
  EXPECT_NE(bad.Validate().find("batch_size"), std::string::npos);
  LstmWindowSet set = SyntheticSet(5, 100, 10);
  set.ends.push_back(5);  // window would start before the series
  EXPECT_NE(set.Validate().find("ends["), std::string::npos);
  LstmNetwork net;
  EXPECT_THROW(TrainLstmNetwork(net, set, set, LstmTrainerConfig{}), std::invalid_argument);
  LstmNetworkConfig nc;
  nc.dropout = 1.0;
  EXPECT_THROW(LstmNetwork{nc}, std::invalid_argument);
}

// A set whose targets depend on a fifth feature (a scheduling variable)
// that the first four do not carry.
LstmWindowSet ScheduledSet(std::uint64_t seed, Index length, int window) {
  LstmWindowSet four = SyntheticSet(seed, length, window);
  LstmWindowSet set = four;
  set.features.conservativeResize(5, length);
  std::mt19937_64 rng(seed + 100);
  std::uniform_real_distribution<double> flow(30.0, 65.0);
  double m = 50.0;
  for (Index c = 0; c < length; ++c) {
    if (c % 40 == 0) m = flow(rng);
    set.features(4, c) = m;
  }
  for (Index k = 0; k < set.size(); ++k) set.targets(1, k) = 2e-5 * set.features(4, set.ends[static_cast<std::size_t>(k)]);
  return set;
}

TEST(LstmModel, FiveInputModelRoundTripsAndItsFeaturesAreChecked) {
  LstmNetworkConfig nc;
  nc.inputs = 5;
  nc.hidden1 = 6;
  nc.hidden2 = 4;
  LstmNetwork net(nc);
  net.InitializePyTorch(3);
  LstmNormalization norm = LstmNormalization::Identity(5, 3);
  LstmModel model(std::move(net), norm, 10);
  EXPECT_EQ(model.inputs(), 5);
  const std::string text = SerializeLstmModel(model);
  const json j = json::parse(text);
  EXPECT_EQ(j["features"], json({"e_c", "y_c", "tgt_c", "u_kg_s", "flow_kg_s"}));
  LstmModel back = ParseLstmModel(text, "memory");
  EXPECT_EQ(back.inputs(), 5);
  MatrixXd window(5, 10);
  for (int t = 0; t < 10; ++t) window.col(t) << 0.1 * t, 515.0, 545.0, 0.8, 40.0 + t;
  EXPECT_EQ(back.Predict(window), model.Predict(window));
  // A features list that does not match the network is refused.
  json bad = j;
  bad["features"] = json({"e_c", "y_c", "tgt_c", "u_kg_s"});
  ExpectRefused(bad.dump(), {"features", "5 inputs"});
  bad["features"] = json({"e_c", "y_c", "tgt_c", "u_kg_s", "load_mw"});
  ExpectRefused(bad.dump(), {"flow_kg_s"});
  // Neither 4 nor 5 inputs: refused at the tensor.
  LstmNetworkConfig six = nc;
  six.inputs = 6;
  LstmNetwork n6(six);
  EXPECT_THROW(LstmModel(std::move(n6), LstmNormalization::Identity(6, 3), 10), std::invalid_argument);
}

TEST(LstmTrainer, R2MeasuresAgainstTheTrainMeanAndRefusalNamesTheReason) {
  const LstmWindowSet train = ScheduledSet(11, 3000, 10);
  const LstmWindowSet val = ScheduledSet(12, 800, 10);
  // A network whose output is exactly 0 (dense layer zeroed) predicts the
  // train mean: R^2 is 1 - sum y^2 / sum y^2 = 0 on any set.
  LstmNetworkConfig nc;
  nc.inputs = 5;
  nc.hidden1 = 12;
  nc.hidden2 = 6;
  LstmNetwork zero(nc);
  zero.InitializePyTorch(1);
  for (const LstmTensorInfo& t : zero.tensors()) {
    if (t.name.rfind("dense.", 0) == 0) zero.params().segment(t.offset, t.rows * t.cols).setZero();
  }
  LstmModel mean_model(std::move(zero), FitNormalization(train), 10);
  Eigen::Vector3d per_gain;
  EXPECT_NEAR(LstmR2(mean_model, val, &per_gain), 0.0, 1e-15);
  EXPECT_NEAR(per_gain.maxCoeff(), 0.0, 1e-15);

  // Trained on the five inputs it learns the scheduled gain; the refusal is empty.
  LstmTrainerConfig config;
  config.max_epochs = 6;
  config.patience = 3;
  config.batch_size = 32;
  config.learning_rate = 5e-3;
  LstmTrainingResult r;
  LstmModel m = TrainLstmModel(nc, train, val, config, &r);
  EXPECT_EQ(m.inputs(), 5);
  const double val_r2 = LstmR2(m, val, &per_gain);
  EXPECT_GE(r.best_epoch, 1);
  EXPECT_GT(per_gain[1], 0.8) << "the ki target is a function of the fifth input";
  EXPECT_EQ(LstmRefusal(r, val_r2, val_r2), "");

  // The refusals: initial weights restored, or no better than the mean.
  LstmTrainingResult none = r;
  none.best_epoch = 0;
  EXPECT_NE(LstmRefusal(none, 0.9, 0.9).find("best_epoch 0"), std::string::npos);
  EXPECT_NE(LstmRefusal(r, -0.1, 0.9).find("validation R^2"), std::string::npos);
  EXPECT_NE(LstmRefusal(r, 0.9, 0.0).find("test R^2"), std::string::npos);
}

}  // namespace
}  // namespace hrsg::tuners
