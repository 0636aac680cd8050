// hrsg lstm dataset|train|predict|pipeline: the LSTM gain scheduler's offline
// workflow (tuners/lstm_dataset.h, tuners/lstm_trainer.h, tuners/lstm_model.h).
// The shipped data/models/lstm_default.json is `hrsg lstm pipeline` with its
// defaults (docs/lstm.md).
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <limits>
#include <map>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "apps/column_option.h"
#include "apps/commands.h"
#include "apps/out_folder.h"
#include "plant/csv_table.h"
#include "plant/model_file.h"
#include "scenarios/scenario.h"
#include "studies/progress.h"
#include "supervisor/runner.h"
#include "tuners/lstm_dataset.h"
#include "tuners/lstm_model.h"
#include "tuners/lstm_trainer.h"

namespace hrsg::apps {
namespace {

// The shipped model's training budget: 40 epochs at most, patience 6.
tuners::LstmTrainerConfig TrainerDefaults() {
  tuners::LstmTrainerConfig c;
  c.max_epochs = 40;
  c.patience = 6;
  return c;
}

struct TrainArgs {
  std::string dataset_dir;
  std::string out;
  int window{30};
  int stride{2};
  int inputs{5};
  tuners::LstmTrainerConfig trainer{TrainerDefaults()};
  double dropout{0.2};
  bool quiet{false};  ///< --quiet: no epoch lines on stderr
};

void PrintEpoch(const tuners::LstmEpochReport& e) {
  std::fprintf(stderr, "epoch %3d  train %.5f  val %.5f  %7.0f samples/s  %6.1f s%s\n", e.epoch, e.train_loss,
               e.val_loss, e.samples_per_s, e.elapsed_s, e.improved ? "  *" : "");
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// How well the dataset's targets converged (docs/lstm.md, "Targets").
nlohmann::json TargetConvergence(const tuners::LstmDataset& ds) {
  std::map<int, int> codes;
  std::vector<double> spread, gap, evals, margin, improvement;
  int converged = 0;
  for (const tuners::LstmSegment& s : ds.segments) {
    ++codes[s.nlopt_result];
    spread.push_back(s.restart_spread);
    gap.push_back(s.restart_cost_gap);
    evals.push_back(s.evaluations);
    margin.push_back(s.gain_margin);
    improvement.push_back(1.0 - s.cost / s.cost_baseline);
    if (s.converged()) ++converged;
  }
  nlohmann::json c;
  nlohmann::json code_counts = nlohmann::json::object();
  for (const auto& [code, n] : codes) code_counts[std::to_string(code)] = n;
  c["segments"] = ds.segments.size();
  c["converged"] = converged;
  c["nlopt_results"] = code_counts;
  c["restart_spread_median"] = Median(spread);
  c["restart_spread_max"] = spread.empty() ? 0.0 : *std::max_element(spread.begin(), spread.end());
  c["restart_cost_gap_median"] = Median(gap);
  c["restart_cost_gap_max"] = gap.empty() ? 0.0 : *std::max_element(gap.begin(), gap.end());
  c["restart_spread_below_1e-3"] = std::count_if(spread.begin(), spread.end(), [](double v) { return v < 1e-3; });
  c["evaluations_median"] = Median(evals);
  c["gain_margin_min"] = margin.empty() ? 0.0 : *std::min_element(margin.begin(), margin.end());
  c["cost_reduction_vs_simc_median"] = Median(improvement);
  return c;
}

// Trains on a dataset, evaluates every split, refuses a model that has not
// learned, else writes the model with its report.
void Train(const tuners::LstmDataset& ds, const TrainArgs& a, const std::string& command,
           double dataset_wall_s) {
  const tuners::LstmSplits sp = tuners::MakeLstmSplits(ds, a.window, a.stride, a.inputs);
  std::fprintf(stderr,
               "dataset: %zu segments of %d steps (%.1f h); windows train %ld, val %ld, test %ld (stride %d, %d inputs)\n",
               ds.segments.size(), ds.steps_per_segment, static_cast<double>(ds.features.cols()) * ds.dt_s / 3600.0,
               static_cast<long>(sp.train.size()), static_cast<long>(sp.val.size()), static_cast<long>(sp.test.size()),
               a.stride, a.inputs);
  tuners::LstmNetworkConfig net;
  net.dropout = a.dropout;
  tuners::LstmTrainingResult result;
  tuners::LstmModel model = tuners::TrainLstmModel(net, sp.train, sp.val, a.trainer, &result,
                                                   a.quiet ? tuners::LstmProgress() : tuners::LstmProgress(PrintEpoch));
  const tuners::LstmNormalization& norm = model.normalization();
  auto mse = [&](const tuners::LstmWindowSet& set) {
    return tuners::EvaluateLstm(model.network(), tuners::NormalizeWindows(set, norm));
  };
  const double train_mse = mse(sp.train), val_mse = mse(sp.val), test_mse = mse(sp.test);
  Eigen::Vector3d test_r2_gain;
  const double train_r2 = tuners::LstmR2(model, sp.train);
  const double val_r2 = tuners::LstmR2(model, sp.val);
  const double test_r2 = tuners::LstmR2(model, sp.test, &test_r2_gain);
  std::printf("R^2 against the train-mean predictor: train %.4f  val %.4f  test %.4f (kp %.4f, ki %.4f, kff %.4f)\n",
              train_r2, val_r2, test_r2, test_r2_gain[0], test_r2_gain[1], test_r2_gain[2]);
  std::printf("best epoch %d of %zu, training %.1f s\n", result.best_epoch, result.history.size(), result.wall_s);
  if (const std::string why = tuners::LstmRefusal(result, val_r2, test_r2); !why.empty()) {
    throw std::runtime_error("lstm: refusing to write " + a.out + ": " + why);
  }
  nlohmann::json report;
  report["command"] = command;
  report["seed"] = a.trainer.seed;
  report["best_epoch"] = result.best_epoch;
  report["test_r2"] = test_r2;
  report["r2"] = {{"train", train_r2}, {"val", val_r2}, {"test", test_r2}};
  report["test_r2_per_gain"] = {{"kp", test_r2_gain[0]}, {"ki", test_r2_gain[1]}, {"kff", test_r2_gain[2]}};
  report["inputs"] = a.inputs;
  report["dataset"] = {{"seed", ds.seed},
                       {"hours", static_cast<double>(ds.features.cols()) * ds.dt_s / 3600.0},
                       {"segments", ds.segments.size()},
                       {"steps_per_segment", ds.steps_per_segment},
                       {"split_segments", {sp.train_segments, sp.val_segments, sp.test_segments}},
                       {"windows", {sp.train.size(), sp.val.size(), sp.test.size()}},
                       {"window_stride", a.stride},
                       {"generation_wall_s", dataset_wall_s},
                       {"targets", TargetConvergence(ds)}};
  report["trainer"] = {{"batch_size", a.trainer.batch_size}, {"max_epochs", a.trainer.max_epochs},
                       {"patience", a.trainer.patience},     {"learning_rate", a.trainer.learning_rate},
                       {"dropout", a.dropout}};
  report["epochs_run"] = result.history.size();
  report["stopped_early"] = result.stopped_early;
  report["training_wall_s"] = result.wall_s;
  report["mse_normalised"] = {{"train", train_mse}, {"val", val_mse}, {"test", test_mse}};
  nlohmann::json hist = nlohmann::json::array();
  for (const auto& e : result.history) {
    hist.push_back({{"epoch", e.epoch}, {"train", e.train_loss}, {"val", e.val_loss},
                    {"samples_per_s", std::round(e.samples_per_s)}});
  }
  report["history"] = hist;
  model.set_training_report_json(report.dump());
  // Written beside the target and renamed: a refused or failed write leaves
  // no file that looks like a model.
  const std::string tmp = a.out + ".tmp";
  try {
    // The model's folder may not exist yet (lstm pipeline checked where it would be created).
    if (const std::filesystem::path dir = std::filesystem::path(a.out).parent_path(); !dir.empty())
      std::filesystem::create_directories(dir);
    tuners::SaveLstmModel(model, tmp);
    std::filesystem::rename(tmp, a.out);
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw;
  }
  std::printf("MSE (normalised targets): train %.5f  val %.5f  test %.5f; wrote %s\n", train_mse, val_mse, test_mse,
              a.out.c_str());
}

struct DatasetArgs {
  tuners::LstmDatasetConfig config;
  std::string model_file;  ///< reduced-model calibration (empty: the shipped one)
};

// The lower bounds are LstmDatasetConfig::Validate's; it has no upper ones,
// so each comment gives the CLI's and why.
void AddDatasetOptions(CLI::App* cmd, DatasetArgs& d) {
  tuners::LstmDatasetConfig& c = d.config;
  // > 0 h; at most a year of simulated operation (the shipped model: 60 h).
  cmd->add_option("--hours", c.duration_h, "simulated fault-free operation [h]")
      ->check(Number(0.0, 8760.0, "h", Ends::kAboveLo))
      ->capture_default_str();
  // >= 10 steps of 1 s; at most a day.
  cmd->add_option("--segment-s", c.segment_s, "segment with one target [s]")
      ->check(Number(10.0, 86400.0, "s"))
      ->capture_default_str();
  // > 0; the steam flows a scenario may have (5..150 kg/s).
  cmd->add_option("--flow-min", c.flow_min_kg_s, "lowest steam flow [kg/s]")
      ->check(Number(5.0, 150.0, "kg/s"))
      ->capture_default_str();
  cmd->add_option("--flow-max", c.flow_max_kg_s, "highest steam flow [kg/s]")
      ->check(Number(5.0, 150.0, "kg/s"))
      ->capture_default_str();
  cmd->add_option("--seed", c.seed, "signals and sensor-noise seed")
      ->check(WholeNumber(0, scenarios::kSeedLimit - 1))
      ->capture_default_str();
  // >= 10; at most 1e5 per start and segment (the default is 400).
  cmd->add_option("--max-evals", c.target.max_evaluations, "NLopt LN_BOBYQA evaluations per start and segment")
      ->check(WholeNumber(10, 100000))
      ->capture_default_str();
  // Weights >= 0 of terms of a cost normalised to the disturbance IAE; at
  // most 1000, where the disturbance no longer counts.
  cmd->add_option("--setpoint-weight", c.target.setpoint_weight, "weight of the set-point probe's IAE in the target cost")
      ->check(Number(0.0, 1000.0, "-"))
      ->capture_default_str();
  cmd->add_option("--travel-weight", c.target.travel_weight, "weight of valve travel in the target cost")
      ->check(Number(0.0, 1000.0, "-"))
      ->capture_default_str();
  // >= 1; at most 100, tune-pi's --margin-required range.
  cmd->add_option("--margin", c.target.gain_margin, "model gain margin every target keeps")
      ->check(Number(1.0, 100.0, "-"))
      ->capture_default_str();
  cmd->add_option("--threads", c.threads, "OpenMP threads (0: default)")->check(ThreadCount())->capture_default_str();
  cmd->add_option("--model", d.model_file,
                  "reduced-model calibration TOML the dataset runs on (default: data/reduced_model_calibrated.toml)");
}

// The calibrated model (docs/truth-plant.md) unless another file is named.
tuners::LstmDatasetConfig ResolveDataset(const DatasetArgs& d) {
  tuners::LstmDatasetConfig c = d.config;
  c.plant.model = d.model_file.empty() ? supervisor::ModelFor("truth", {}) : plant::LoadReducedModelParams(d.model_file);
  return c;
}

/// The nearest folder of `p` (itself or an ancestor) that exists: where a
/// folder that is still to be created would be created.
std::filesystem::path ExistingFolderOf(std::filesystem::path p) {
  std::error_code ec;
  p = std::filesystem::absolute(p, ec);
  while (!p.empty() && !std::filesystem::exists(p, ec) && p.has_relative_path()) p = p.parent_path();
  return p;
}

/// `hrsg lstm pipeline` refuses everything it can before its dataset is
/// simulated (minutes; hours for the shipped 60 h): the dataset's settings,
/// the splits and windows the dataset's shape allows (the rules of
/// MakeLstmSplits), and the two paths it writes. Settings the library
/// refuses exit 1 as they do in `lstm dataset`; a shape that cannot be
/// split depends on the options alone and is a usage error (exit 2); a path
/// that cannot be written is an error of the work (exit 1).
void CheckPipeline(const tuners::LstmDatasetConfig& c, const TrainArgs& a, const std::string& work) {
  namespace fs = std::filesystem;
  if (const std::string e = c.Validate(); !e.empty()) throw std::invalid_argument("LstmDatasetConfig: " + e);
  const tuners::LstmDatasetShape shape = tuners::LstmShapeOf(c);
  if (const std::string e = tuners::LstmSplitProblem(shape, a.window, a.stride); !e.empty()) {
    std::ostringstream m;
    m << "--hours " << c.duration_h << " with --segment-s " << c.segment_s << ", --window " << a.window
      << ": " << e << "; nothing was simulated";
    throw CLI::ValidationError(m.str());
  }
  // A folder still to be created (the example's out/lstm/) is created where
  // its nearest existing folder is: that one must be a writable folder.
  auto writable = [](const std::string& option, const std::string& path, const fs::path& folder) {
    std::error_code ec;
    const fs::path at = ExistingFolderOf(folder);
    if (!fs::is_directory(at, ec) || ::access(at.c_str(), W_OK) != 0)
      throw std::runtime_error(option + " " + path + ": " + at.string() +
                               " is not a writable folder; nothing was simulated");
  };
  std::error_code ec;
  const fs::path out(a.out);
  if (fs::is_directory(out, ec))
    throw std::runtime_error("--out " + a.out + " is a folder; the pipeline writes a model file; nothing was simulated");
  writable("--out", a.out, out.has_parent_path() ? out.parent_path() : fs::path("."));
  if (!work.empty()) {
    if (fs::exists(work, ec) && !fs::is_directory(work, ec))
      throw std::runtime_error("--work " + work + " is a file, not a folder; nothing was simulated");
    writable("--work", work, work);
  }
}


// The dataset's segments on stderr (studies/progress.h); nothing with --quiet.
// The clock starts now; the generator names the total with its first call
// back, after its first block of segments, one call at a time.
tuners::LstmDatasetProgress SegmentProgress(studies::Progress* p) {
  if (!p) return {};
  p->Start(0);
  return [p](int done, int total) {
    p->Set(done, total);
    if (done >= total) p->Finish();
  };
}

// The bounds are LstmTrainerConfig::Validate's, LstmNetworkConfig::Validate's
// (dropout) and MakeLstmSplits's (window, stride, inputs) where they have
// one; where they have none, the comment gives the CLI's and why.
void AddTrainOptions(CLI::App* cmd, TrainArgs& a) {
  // >= 1 and at most a segment's steps (checked against the dataset); a
  // segment is at most a day of 1-s steps.
  cmd->add_option("--window", a.window, "window length N [steps]")
      ->check(WholeNumber(1, 86400))
      ->capture_default_str();
  cmd->add_option("--stride", a.stride, "steps between consecutive windows")
      ->check(WholeNumber(1, 86400))
      ->capture_default_str();
  cmd->add_option("--inputs", a.inputs, "features per step: 4 (the paper's e, y, T_gt, u) or 5 (and the steam flow)")
      ->check(WholeNumber(4, 5))
      ->capture_default_str();
  // >= 1; at most 1e5 (the shipped model: 40 epochs, patience 6).
  cmd->add_option("--epochs", a.trainer.max_epochs, "maximum epochs")
      ->check(WholeNumber(1, 100000))
      ->capture_default_str();
  cmd->add_option("--patience", a.trainer.patience, "early-stopping patience [epochs]")
      ->check(WholeNumber(1, 100000))
      ->capture_default_str();
  // >= 1; at most 1e6 windows (the shipped model's dataset has 57,600).
  cmd->add_option("--batch", a.trainer.batch_size, "mini-batch size")
      ->check(WholeNumber(1, 1000000))
      ->capture_default_str();
  // > 0; Adam steps above 1 only diverge.
  cmd->add_option("--lr", a.trainer.learning_rate, "Adam learning rate")
      ->check(Number(0.0, 1.0, "-", Ends::kAboveLo))
      ->capture_default_str();
  cmd->add_option("--dropout", a.dropout, "dropout probability")
      ->check(Number(0.0, 1.0, "-", Ends::kBelowHi))
      ->capture_default_str();
  cmd->add_option("--train-seed", a.trainer.seed, "initialisation, shuffling and dropout seed")
      ->check(WholeNumber(0, scenarios::kSeedLimit - 1))
      ->capture_default_str();
}

std::string CommandLine(const CLI::App* cmd) {
  std::ostringstream s;
  s << "hrsg lstm " << cmd->get_name();
  for (const CLI::Option* o : cmd->get_options()) {
    if (o->count() > 0 && o->get_name() != "--help") {
      for (const std::string& v : o->results()) s << ' ' << o->get_name() << ' ' << v;
    }
  }
  return s.str();
}

/// The roles of `lstm predict --column` and their default columns, in the
/// model's input order (tuners::LstmModel::kFeatureNames).
const std::vector<std::pair<std::string, std::string>>& PredictRoles() {
  static const std::vector<std::pair<std::string, std::string>> roles{
      {"e", "e_c"}, {"y", "y_c"}, {"tgt", "tgt_c"}, {"u", "u_kg_s"}, {"steam_flow", "flow_kg_s"}};
  return roles;
}

std::map<std::string, std::string> PredictRoleMap() {
  return {PredictRoles().begin(), PredictRoles().end()};
}

void Predict(const std::string& model_path, const std::string& input, const std::string& output,
             const std::map<std::string, std::string>& mapping) {
  tuners::LstmModel model = tuners::LoadLstmModel(model_path);
  // Read as every recorded-data command reads (plant::CsvReader: strict
  // RFC 4180, one row at a time, FILE:LINE:COLUMN in every message); only
  // the model's input columns are parsed, any other column is ignored.
  plant::CsvReader reader = plant::CsvReader::Open(input);
  const int nf = model.inputs();
  std::size_t col[tuners::LstmModel::kMaxFeatures];
  std::string name[tuners::LstmModel::kMaxFeatures];
  for (int f = 0; f < nf; ++f) {
    const auto& [role, default_name] = PredictRoles()[static_cast<std::size_t>(f)];
    name[f] = mapping.count(role) ? mapping.at(role) : default_name;
    col[f] = reader.Column(name[f]);
    if (col[f] == plant::CsvTable::npos) throw std::runtime_error(plant::MissingColumnMessage(input, role, name[f]));
  }
  std::vector<double> rows;
  plant::CsvRecord rec;
  while (reader.Next(rec)) {
    for (int f = 0; f < nf; ++f) {
      const plant::NumericToken tok = plant::ParseNumericToken(rec.fields[col[f]]);
      if (!tok.value)
        throw std::runtime_error(reader.Where(rec, col[f]) + ": column '" + name[f] + "': '" + rec.fields[col[f]] +
                                 "' is " + tok.reason);
      rows.push_back(*tok.value);
    }
  }
  const Eigen::Index steps = static_cast<Eigen::Index>(rows.size() / static_cast<std::size_t>(nf));
  const Eigen::Map<const Eigen::MatrixXd> series(rows.data(), nf, steps);
  const int n = model.window();
  std::ofstream out(output);
  if (!out) throw std::runtime_error("cannot write " + output);
  out << "kp,ki,kff\n";
  out.precision(10);
  for (Eigen::Index end = n - 1; end < steps; ++end) {
    const tuners::Gains g = model.Predict(series.middleCols(end - n + 1, n));
    out << g.kp << ',' << g.ki << ',' << g.kff << '\n';
  }
  if (!out) throw std::runtime_error("write failed: " + output);
  std::printf("%ld rows -> %ld gain rows (window %d) in %s\n", static_cast<long>(steps),
              static_cast<long>(std::max<Eigen::Index>(0, steps - n + 1)), n, output.c_str());
}

}  // namespace

void RegisterLstm(CLI::App& app) {
  auto* lstm = app.add_subcommand("lstm", "LSTM gain scheduler: dataset, training, prediction");
  lstm->require_subcommand(1);
  SetExample(lstm, "hrsg lstm pipeline --out out/lstm/model.json --work out/lstm/dataset");

  auto ds_args = std::make_shared<DatasetArgs>();
  auto ds_out = std::make_shared<std::string>();
  auto* dataset = lstm->add_subcommand(
      "dataset", "Simulate fault-free operation across the envelope and the optimal gains of every segment's operating point");
  SetExample(dataset, "hrsg lstm dataset --hours 1 --out out/lstm/dataset");
  dataset->add_option("--out", *ds_out, "output folder (features.csv, segments.csv)")->required();
  auto ds_force = std::make_shared<bool>(false);
  dataset->add_flag("--force", *ds_force, ForceHelp("lstm dataset"));
  AddDatasetOptions(dataset, *ds_args);
  auto ds_quiet = std::make_shared<bool>(false);
  dataset->add_flag("--quiet", *ds_quiet, "No progress lines on stderr (errors and warnings still print)");
  dataset->callback([ds_args, ds_out, ds_quiet, ds_force] {
    PrepareOutFolder(*ds_out, tuners::LstmDatasetOutputs(), *ds_force);
    const auto progress = studies::StderrProgress("lstm dataset", "segments", *ds_quiet);
    const tuners::LstmDataset ds =
        tuners::GenerateLstmDataset(ResolveDataset(*ds_args), SegmentProgress(progress.get()));
    tuners::SaveLstmDataset(ds, *ds_out);
    std::printf("%zu segments in %.1f s; targets: %s; wrote %s\n", ds.segments.size(), ds.generation_wall_s,
                TargetConvergence(ds).dump().c_str(), ds_out->c_str());
  });

  auto tr = std::make_shared<TrainArgs>();
  auto* train = lstm->add_subcommand("train", "Train the network on a dataset folder");
  SetExample(train, "hrsg lstm train --dataset out/lstm/dataset --epochs 10 --out out/lstm/model.json");
  train->add_option("--dataset", tr->dataset_dir, "folder written by `hrsg lstm dataset`")->required();
  train->add_option("--out", tr->out, "model file to write (JSON)")->required();
  AddTrainOptions(train, *tr);
  train->add_flag("--quiet", tr->quiet, "No epoch lines on stderr (errors and warnings still print)");
  train->callback([tr, train] {
    const tuners::LstmDataset ds = tuners::LoadLstmDataset(tr->dataset_dir);
    Train(ds, *tr, CommandLine(train), 0.0);
  });

  auto pl_args = std::make_shared<DatasetArgs>();
  auto pl = std::make_shared<TrainArgs>();
  auto pl_work = std::make_shared<std::string>();
  auto* pipeline = lstm->add_subcommand("pipeline", "dataset then train (produces the shipped default model)");
  SetExample(pipeline, "hrsg lstm pipeline --out out/lstm/model.json --work out/lstm/dataset");
  pipeline->add_option("--out", pl->out, "model file to write")->capture_default_str()->required();
  pipeline->add_option("--work", *pl_work, "also save the dataset in this folder");
  auto pl_force = std::make_shared<bool>(false);
  pipeline->add_flag("--force", *pl_force, ForceHelp("lstm dataset") + " (the --work folder)");
  AddDatasetOptions(pipeline, *pl_args);
  AddTrainOptions(pipeline, *pl);
  pipeline->add_flag("--quiet", pl->quiet, "No progress or epoch lines on stderr (errors and warnings still print)");
  pipeline->callback([pl_args, pl, pl_work, pl_force, pipeline] {
    const tuners::LstmDatasetConfig config = ResolveDataset(*pl_args);
    CheckPipeline(config, *pl, *pl_work);
    if (!pl_work->empty()) PrepareOutFolder(*pl_work, tuners::LstmDatasetOutputs(), *pl_force, {}, "--work");
    const auto progress = studies::StderrProgress("lstm dataset", "segments", pl->quiet);
    const tuners::LstmDataset ds = tuners::GenerateLstmDataset(config, SegmentProgress(progress.get()));
    std::printf("dataset: %.1f s; targets: %s\n", ds.generation_wall_s, TargetConvergence(ds).dump().c_str());
    if (!pl_work->empty()) tuners::SaveLstmDataset(ds, *pl_work);
    Train(ds, *pl, CommandLine(pipeline), ds.generation_wall_s);
  });

  auto pr_model = std::make_shared<std::string>();
  auto pr_in = std::make_shared<std::string>();
  auto pr_out = std::make_shared<std::string>();
  auto pr_columns = std::make_shared<std::vector<std::string>>();
  auto* predict = lstm->add_subcommand("predict", "Gains for every full window of a series (raw network output)");
  SetExample(predict, "hrsg lstm predict --model data/models/lstm_default.json --input out/lstm/series.csv "
                      "--out out/lstm/gains.csv");
  predict->add_option("--model", *pr_model, "model file (JSON)")->required();
  predict->add_option("--input", *pr_in, "CSV with columns e_c,y_c,tgt_c,u_kg_s (and flow_kg_s for a 5-input model), oldest first")->required();
  predict->add_option("--out", *pr_out, "CSV to write: kp,ki,kff (L - N + 1 rows)")->required();
  AddColumnOption(predict, *pr_columns, PredictRoleMap());
  predict->callback([pr_model, pr_in, pr_out, pr_columns] {
    Predict(*pr_model, *pr_in, *pr_out, ParseColumnOption(*pr_columns, PredictRoleMap(), "lstm predict"));
  });
}

}  // namespace hrsg::apps
