#include "supervisor/tuner_registry.h"

#include "plant/valve.h"
#include "supervisor/data_dir.h"
#include "tuners/gains_file.h"
#include "tuners/baseline_pi.h"
#include "tuners/lstm_tuner.h"
#include "tuners/pinn_tuner.h"


namespace hrsg::supervisor {

std::vector<std::string> TunerIds() { return {"pi", "pi_paper", "pinn", "lstm", "pi_tuned", "pi_paper_pct"}; }

std::string PiTunedPath(const std::string& source_dir) {
  return DataRoot(source_dir) + "/data/models/pi_tuned.toml";
}

std::vector<TunerEntry> MakeTuners(const TunerContext& context) {
  std::vector<TunerEntry> out;
  out.push_back({std::make_unique<tuners::FixedGainTuner>("pi", tuners::BaselinePiGains()), tuners::GainEnvelope{}});
  // The paper's gains lie far outside the default envelope; as an explicit,
  // fixed choice they are checked only for sign and finiteness.
  tuners::GainEnvelope paper_env{0.0, 10.0, 0.0, 1000.0, 0.0, 1.0};
  out.push_back({std::make_unique<tuners::FixedGainTuner>("pi_paper", tuners::PaperPiGains()), paper_env});
  tuners::PinnConfig pinn = context.pinn;  // online-learning PINN (docs/pinn.md), seeded by the scenario
  pinn.seed = context.seed;
  pinn.model = context.model;
  out.push_back({std::make_unique<tuners::PinnTuner>(pinn), pinn.envelope});
  // The LSTM gain scheduler with the shipped model or the user's (docs/lstm.md);
  // the PI baseline while its window fills or if the network fails.
  tuners::LstmTunerConfig lstm;
  lstm.fallback = tuners::BaselinePiGains();
  lstm.envelope = tuners::GainEnvelope{};
  const std::string root = DataRoot(context.source_dir);
  const std::string lstm_file = context.lstm_model.empty() ? root + "/" + kShippedLstmModel : context.lstm_model;
  out.push_back({tuners::LstmTuner::FromFile(lstm_file, lstm),
                 lstm.envelope});
  // The fixed PI+FF tuned on the closed loop by `hrsg tune-pi` on
  // scenarios/training/ (docs/control.md, "The tuned fixed PI"): arbitrable,
  // held to the default envelope like every learner.
  out.push_back({std::make_unique<tuners::FixedGainTuner>("pi_tuned", tuners::LoadPiTunedGains(PiTunedPath(root))),
                 tuners::GainEnvelope{}});
  // The paper's PI read as % of the valve range per degC and an integral
  // time (tuners/baseline_pi.h); like pi_paper, a reference only, checked
  // for sign and finiteness.
  out.push_back({std::make_unique<tuners::FixedGainTuner>(
                     "pi_paper_pct", tuners::PaperPiPercentGains(plant::ValveParams{}.u_max_kg_s -
                                                                 plant::ValveParams{}.u_min_kg_s)),
                 paper_env});
  return out;
}

}  // namespace hrsg::supervisor
