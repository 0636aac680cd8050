#include "apps/model_options.h"

#include "apps/cli.h"

namespace hrsg::apps {

scenarios::ModelsSpec ModelOptions::Spec() const {
  scenarios::ModelsSpec s;
  if (!reduced_model.empty()) {
    s.reduced_model = reduced_model;
    s.reduced_model_where = "--reduced-model";
  }
  if (!lstm_model.empty()) {
    s.lstm_model = lstm_model;
    s.lstm_model_where = "--lstm-model";
  }
  return s;
}

void AddModelOptions(CLI::App* cmd, const std::shared_ptr<ModelOptions>& models) {
  // Checked when the run starts (supervisor/data_dir.h ResolveModelFiles), so
  // that a missing file is a work error naming the file, like a scenario's.
  cmd->add_option("--reduced-model", models->reduced_model,
                  "Reduced-model file (TOML, as hrsg calibrate writes) in place of the data directory's "
                  "data/reduced_model_calibrated.toml; wins over a policy file's and the scenario's [models]")
      ->transform(Trimmed());
  cmd->add_option("--lstm-model", models->lstm_model,
                  "LSTM model file (JSON, as hrsg lstm train writes) in place of the data directory's "
                  "data/models/lstm_default.json; wins over a policy file's and the scenario's [models]")
      ->transform(Trimmed());
}

}  // namespace hrsg::apps
