#include "tuners/lstm_model.h"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace hrsg::tuners {
namespace {

using nlohmann::json;

[[noreturn]] void Fail(const std::string& source, const std::string& what) {
  throw std::runtime_error("lstm model '" + source + "': " + what);
}

[[noreturn]] void FailTensor(const std::string& source, const std::string& tensor, const std::string& what) {
  Fail(source, "tensor '" + tensor + "': " + what);
}

std::string ShapeString(const std::vector<long long>& shape) {
  std::string s = "[";
  for (std::size_t k = 0; k < shape.size(); ++k) s += (k ? ", " : "") + std::to_string(shape[k]);
  return s + "]";
}

const char* const kTensorNames[] = {
    "lstm1.weight_ih_l0", "lstm1.weight_hh_l0", "lstm1.bias_ih_l0", "lstm1.bias_hh_l0",
    "lstm2.weight_ih_l0", "lstm2.weight_hh_l0", "lstm2.bias_ih_l0", "lstm2.bias_hh_l0",
    "dense.weight",       "dense.bias"};

// Shape of params[name] after checking that it is {"shape": [ints], "data": [...]}.
std::vector<long long> TensorShape(const json& params, const std::string& name, const std::string& source) {
  if (!params.contains(name)) FailTensor(source, name, "missing");
  const json& t = params.at(name);
  if (!t.is_object() || !t.contains("shape") || !t.contains("data")) {
    FailTensor(source, name, "expected an object with \"shape\" and \"data\"");
  }
  const json& shape = t.at("shape");
  if (!shape.is_array() || shape.empty() || shape.size() > 2) {
    FailTensor(source, name, "\"shape\" must be an array of 1 or 2 sizes");
  }
  std::vector<long long> dims;
  for (const json& d : shape) {
    if (!d.is_number_integer() || d.get<long long>() < 1) FailTensor(source, name, "\"shape\" entries must be integers >= 1");
    dims.push_back(d.get<long long>());
  }
  return dims;
}

void ReadTensor(const json& params, const LstmTensorInfo& info, const std::string& source, double* dst) {
  const std::vector<long long> shape = TensorShape(params, info.name, source);
  const std::vector<long long> expected =
      info.is_vector ? std::vector<long long>{info.rows} : std::vector<long long>{info.rows, info.cols};
  if (shape != expected) {
    FailTensor(source, info.name, "shape " + ShapeString(shape) + ", expected " + ShapeString(expected));
  }
  const json& data = params.at(info.name).at("data");
  const long long n = info.rows * info.cols;
  if (!data.is_array() || static_cast<long long>(data.size()) != n) {
    FailTensor(source, info.name, "\"data\" must be an array of " + std::to_string(n) + " numbers (shape " +
                                      ShapeString(shape) + ")");
  }
  // Row-major [rows, cols] into the column-major view.
  for (long long k = 0; k < n; ++k) {
    const json& v = data[static_cast<std::size_t>(k)];
    if (!v.is_number()) FailTensor(source, info.name, "element " + std::to_string(k) + " is not a number");
    const double x = v.get<double>();
    if (!std::isfinite(x)) FailTensor(source, info.name, "element " + std::to_string(k) + " is not finite");
    const long long r = k / info.cols, c = k % info.cols;
    dst[r + c * info.rows] = x;
  }
}

Eigen::VectorXd ReadVector(const json& obj, const std::string& key, int size, const std::string& source) {
  if (!obj.contains(key)) Fail(source, "normalization: missing \"" + key + "\"");
  const json& a = obj.at(key);
  if (!a.is_array() || static_cast<int>(a.size()) != size) {
    Fail(source, "normalization: \"" + key + "\" must be an array of " + std::to_string(size) + " numbers");
  }
  Eigen::VectorXd v(size);
  for (int k = 0; k < size; ++k) {
    if (!a[static_cast<std::size_t>(k)].is_number()) {
      Fail(source, "normalization: \"" + key + "\"[" + std::to_string(k) + "] is not a number");
    }
    v[k] = a[static_cast<std::size_t>(k)].get<double>();
  }
  return v;
}

// The tensor whose key most closely precedes byte `pos` of the text, for
// parse errors inside a tensor (e.g. a NaN literal, which JSON does not have).
std::string TensorAt(const std::string& text, std::size_t pos) {
  std::string best;
  std::size_t best_at = 0;
  for (const char* name : kTensorNames) {
    const std::string key = std::string("\"") + name + "\"";
    const std::size_t at = text.rfind(key, pos);
    if (at != std::string::npos && at + 1 > best_at) {
      best_at = at + 1;
      best = name;
    }
  }
  return best;
}

json VectorJson(const Eigen::VectorXd& v) {
  json a = json::array();
  for (Eigen::Index k = 0; k < v.size(); ++k) a.push_back(v[k]);
  return a;
}

}  // namespace

LstmNormalization LstmNormalization::Identity(int inputs, int outputs) {
  return {Eigen::VectorXd::Zero(inputs), Eigen::VectorXd::Ones(inputs), Eigen::VectorXd::Zero(outputs),
          Eigen::VectorXd::Ones(outputs)};
}

std::string LstmNormalization::Validate(int inputs, int outputs) const {
  std::ostringstream err;
  auto check = [&](const char* name, const Eigen::VectorXd& v, int size, bool positive) {
    if (v.size() != size) {
      err << name << ": size " << v.size() << " (expected " << size << "); ";
      return;
    }
    for (Eigen::Index k = 0; k < v.size(); ++k) {
      if (!std::isfinite(v[k]) || (positive && !(v[k] > 0.0))) {
        err << name << "[" << k << "]: " << v[k] << (positive ? " (expected finite > 0); " : " (expected finite); ");
      }
    }
  };
  check("input_mean", input_mean, inputs, false);
  check("input_std", input_std, inputs, true);
  check("target_mean", target_mean, outputs, false);
  check("target_std", target_std, outputs, true);
  std::string s = err.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

LstmModel::LstmModel(LstmNetwork network, LstmNormalization normalization, int window)
    : network_(std::move(network)), normalization_(std::move(normalization)), window_(window) {
  const LstmNetworkConfig& c = network_.config();
  if ((c.inputs != kPaperFeatures && c.inputs != kMaxFeatures) || c.outputs != kGains) {
    throw std::invalid_argument("LstmModel: network is " + std::to_string(c.inputs) + " -> " +
                                std::to_string(c.outputs) + " (expected 4 or 5 features -> 3 gains)");
  }
  if (const std::string err = normalization_.Validate(c.inputs, kGains); !err.empty()) {
    throw std::invalid_argument("LstmModel: normalization: " + err);
  }
  if (window_ < 1) throw std::invalid_argument("LstmModel: window: " + std::to_string(window_) + " (expected >= 1)");
  scaled_.resize(c.inputs, window_);
  network_.Reserve(window_, 1);
}

Gains LstmModel::Predict(const Eigen::Ref<const Eigen::MatrixXd>& raw_window) {
  eigen_assert(raw_window.rows() == inputs() && raw_window.cols() == window_);
  scaled_ = (raw_window.colwise() - normalization_.input_mean).array().colwise() / normalization_.input_std.array();
  const Eigen::MatrixXd& y = network_.Infer(scaled_);
  const Eigen::VectorXd& m = normalization_.target_mean;
  const Eigen::VectorXd& s = normalization_.target_std;
  return {m[0] + s[0] * y(0, 0), m[1] + s[1] * y(1, 0), m[2] + s[2] * y(2, 0)};
}

std::optional<Gains> LstmModel::StreamPush(const double* raw) {
  // The normalisation of Predict, element by element.
  scaled_sample_ = (Eigen::Map<const Eigen::VectorXd>(raw, inputs()) - normalization_.input_mean).array() /
                   normalization_.input_std.array();
  const Eigen::MatrixXd* y = network_.StreamPush(scaled_sample_.data());
  if (y == nullptr) return std::nullopt;
  const Eigen::VectorXd& m = normalization_.target_mean;
  const Eigen::VectorXd& s = normalization_.target_std;
  return Gains{m[0] + s[0] * (*y)(0, 0), m[1] + s[1] * (*y)(1, 0), m[2] + s[2] * (*y)(2, 0)};
}

LstmModel ParseLstmModel(const std::string& json_text, const std::string& source) {
  json root;
  try {
    root = json::parse(json_text);
  } catch (const json::parse_error& e) {
    const std::string tensor = TensorAt(json_text, e.byte > 0 ? e.byte - 1 : 0);
    const std::string what = std::string("not valid JSON (NaN and Infinity are not JSON numbers): ") + e.what();
    if (!tensor.empty()) FailTensor(source, tensor, what);
    Fail(source, what);
  } catch (const json::exception& e) {
    // Number overflow ("... parsing '1e999'"): locate the literal to name the tensor.
    const std::string msg = e.what();
    const std::size_t q1 = msg.find('\''), q2 = msg.rfind('\'');
    std::string tensor;
    if (q1 != std::string::npos && q2 > q1) {
      const std::size_t at = json_text.find(msg.substr(q1 + 1, q2 - q1 - 1));
      if (at != std::string::npos) tensor = TensorAt(json_text, at);
    }
    if (!tensor.empty()) FailTensor(source, tensor, "not a finite number: " + msg);
    Fail(source, "not valid JSON: " + msg);
  }
  if (!root.is_object()) Fail(source, "top level must be a JSON object");
  if (!root.contains("params") || !root.at("params").is_object()) Fail(source, "missing object \"params\"");
  const json& params = root.at("params");

  const std::set<std::string> known(std::begin(kTensorNames), std::end(kTensorNames));
  for (const auto& item : params.items()) {
    if (!known.count(item.key())) FailTensor(source, item.key(), "unexpected tensor (not part of the LSTM network)");
  }
  // The feature count and hidden sizes come from the input weights
  // [4 H1, n] and [4 H2, H1]; every tensor is then checked against the
  // shapes they imply, and "features" (if present) against n.
  const std::vector<long long> ih1 = TensorShape(params, "lstm1.weight_ih_l0", source);
  const std::vector<long long> ih2 = TensorShape(params, "lstm2.weight_ih_l0", source);
  if (ih1.size() != 2 || ih1[0] % 4 != 0 ||
      (ih1[1] != LstmModel::kPaperFeatures && ih1[1] != LstmModel::kMaxFeatures)) {
    FailTensor(source, "lstm1.weight_ih_l0", "shape " + ShapeString(ih1) + ", expected [4 H1, 4 or 5]");
  }
  const int inputs = static_cast<int>(ih1[1]);
  if (root.contains("features")) {
    const json& f = root.at("features");
    bool ok = f.is_array() && static_cast<int>(f.size()) == inputs;
    for (int k = 0; ok && k < inputs; ++k) ok = f[k].is_string() && f[k].get<std::string>() == LstmModel::kFeatureNames[k];
    if (!ok) {
      std::string want;
      for (int k = 0; k < inputs; ++k) want += std::string(k ? ", " : "") + "\"" + LstmModel::kFeatureNames[k] + "\"";
      Fail(source, "\"features\" must be [" + want + "] for a network of " + std::to_string(inputs) + " inputs");
    }
  }
  if (ih2.size() != 2 || ih2[0] % 4 != 0) {
    FailTensor(source, "lstm2.weight_ih_l0", "shape " + ShapeString(ih2) + ", expected [4 H2, H1]");
  }

  LstmNetworkConfig config;
  config.inputs = inputs;
  config.hidden1 = static_cast<int>(ih1[0] / 4);
  config.hidden2 = static_cast<int>(ih2[0] / 4);
  config.outputs = LstmModel::kGains;
  if (root.contains("dropout")) {
    if (!root.at("dropout").is_number()) Fail(source, "\"dropout\" must be a number");
    config.dropout = root.at("dropout").get<double>();
  }
  if (const std::string err = config.Validate(); !err.empty()) Fail(source, err);
  LstmNetwork network(config);
  for (const LstmTensorInfo& info : network.tensors()) {
    ReadTensor(params, info, source, network.params().data() + info.offset);
  }

  LstmNormalization norm = LstmNormalization::Identity(inputs, LstmModel::kGains);
  if (root.contains("normalization")) {
    const json& n = root.at("normalization");
    if (!n.is_object()) Fail(source, "\"normalization\" must be an object");
    norm.input_mean = ReadVector(n, "input_mean", inputs, source);
    norm.input_std = ReadVector(n, "input_std", inputs, source);
    norm.target_mean = ReadVector(n, "target_mean", LstmModel::kGains, source);
    norm.target_std = ReadVector(n, "target_std", LstmModel::kGains, source);
    if (const std::string err = norm.Validate(inputs, LstmModel::kGains); !err.empty()) {
      Fail(source, "normalization: " + err);
    }
  }
  int window = 30;
  if (root.contains("window")) {
    const json& w = root.at("window");
    if (!w.is_number_integer() || w.get<long long>() < 1 || w.get<long long>() > 100000) {
      Fail(source, "\"window\" must be an integer in [1, 100000]");
    }
    window = w.get<int>();
  }
  LstmModel model(std::move(network), std::move(norm), window);
  if (root.contains("training")) model.set_training_report_json(root.at("training").dump());
  return model;
}

LstmModel LoadLstmModel(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail(path.string(), "cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  return ParseLstmModel(text.str(), path.string());
}

std::string SerializeLstmModel(const LstmModel& model) {
  const LstmNetwork& net = model.network();
  json root;
  root["format"] = "hrsg-lstm-gain-scheduler/1";
  root["about"] =
      "LSTM(n->H1) -> dropout -> LSTM(H1->H2) -> dropout -> Dense(H2->3) on the last step; PyTorch state_dict "
      "names, gate order i,f,g,o, row-major. Inputs \"features\" oldest first; outputs (kp, ki, kff).";
  json features = json::array();
  for (int k = 0; k < model.inputs(); ++k) features.push_back(LstmModel::kFeatureNames[k]);
  root["features"] = features;
  root["window"] = model.window();
  root["dropout"] = net.config().dropout;
  const LstmNormalization& n = model.normalization();
  root["normalization"] = {{"input_mean", VectorJson(n.input_mean)},
                           {"input_std", VectorJson(n.input_std)},
                           {"target_mean", VectorJson(n.target_mean)},
                           {"target_std", VectorJson(n.target_std)}};
  if (!model.training_report_json().empty()) root["training"] = json::parse(model.training_report_json());
  // Everything but the tensors indented; one line per tensor keeps the file
  // diffable without a line per number.
  std::string text = root.dump(1);
  text.resize(text.rfind('}'));
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  text += ",\n \"params\": {";
  for (int k = 0; k < static_cast<int>(net.tensors().size()); ++k) {
    const LstmTensorInfo& info = net.tensors()[static_cast<std::size_t>(k)];
    const auto t = net.Tensor(k);
    json data = json::array();
    for (Eigen::Index r = 0; r < info.rows; ++r) {
      for (Eigen::Index c = 0; c < info.cols; ++c) data.push_back(t(r, c));
    }
    const json shape = info.is_vector ? json::array({info.rows}) : json::array({info.rows, info.cols});
    const json tensor = {{"shape", shape}, {"data", std::move(data)}};
    text += (k ? ",\n  " : "\n  ") + json(info.name).dump() + ": " + tensor.dump();
  }
  text += "\n }\n}";
  return text;
}

void SaveLstmModel(const LstmModel& model, const std::filesystem::path& path) {
  const std::string text = SerializeLstmModel(model);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("lstm model '" + path.string() + "': cannot open for writing");
  out << text << '\n';
  if (!out) throw std::runtime_error("lstm model '" + path.string() + "': write failed");
}

}  // namespace hrsg::tuners
