#pragma once
/// @file Builds the set of tuners every run carries in shadow mode.

#include <memory>
#include <string>
#include <vector>

#include "plant/reduced_model.h"
#include "tuners/gains.h"
#include "tuners/pinn_tuner.h"
#include "tuners/tuner.h"

namespace hrsg::supervisor {

/// What tuners may need to be built.
struct TunerContext {
  std::string source_dir;   ///< root of the shipped data/ files; empty: the data directory (supervisor/data_dir.h)
  std::uint64_t seed{0};    ///< scenario seed (learning tuners derive theirs from it)
  /// The reduced model the physics-based tuners use: the calibration that
  /// goes with the plant (supervisor/runner.h: ModelFor).
  plant::ReducedModelParams model{};
  /// The PINN's configuration (docs/pinn.md); MakeTuners sets its seed and
  /// model from the two fields above. The [supervisor] table's pinn_* keys
  /// set some of it (docs/scenarios.md), e.g. for an ablation.
  tuners::PinnConfig pinn{};
  /// The LSTM model file (supervisor/data_dir.h ResolveModelFiles); empty:
  /// the shipped data/models/lstm_default.json under the root.
  std::string lstm_model{};
};

/// One tuner and the envelope its proposals are validated against.
struct TunerEntry {
  std::unique_ptr<tuners::GainTuner> tuner;
  tuners::GainEnvelope envelope;
};

/// The tuners of every run, in a fixed order: "pi" (SIMC, index 0: the
/// safety fallback), "pi_paper", "pinn", "lstm", "pi_tuned" (the gains of
/// data/models/pi_tuned.toml under the root), "pi_paper_pct". @throws
/// std::runtime_error if a tuner cannot be built (e.g. a model file is
/// missing or malformed: the message names the file and the key).
std::vector<TunerEntry> MakeTuners(const TunerContext& context);

/// Tuner ids in the order MakeTuners builds them (no construction).
std::vector<std::string> TunerIds();

/// Where "pi_tuned" reads its gains: SOURCE_DIR/data/models/pi_tuned.toml
/// (empty source_dir: the data directory, supervisor/data_dir.h).
std::string PiTunedPath(const std::string& source_dir);

}  // namespace hrsg::supervisor
