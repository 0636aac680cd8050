#pragma once
/// @file Where the shipped data lives at run time, and which model files a
/// run loads (docs/cli.md, "Data directory" and "Model files").
///
/// The data directory holds data/ (the calibrated reduced model, the LSTM
/// model, the tuned PI gains) and scenarios/. It is the first of
///   1. $HRSG_DATA_DIR (the environment), when set and not empty;
///   2. <bin>/../share/hrsg-ftc next to the running binary (/proc/self/exe),
///      where `cmake --install` puts it;
///   3. the source tree the binary was built from (HRSG_SOURCE_DIR);
/// that holds data/reduced_model_calibrated.toml. Every library reads the
/// shipped data through DataDir() (tests may still name their own files
/// under HRSG_SOURCE_DIR).

#include <filesystem>
#include <string>
#include <vector>

#include "scenarios/scenario.h"

namespace hrsg::supervisor {

/// The file that marks a data directory (relative to it).
inline constexpr const char* kDataDirMarker = "data/reduced_model_calibrated.toml";
/// The shipped model files, relative to the data directory.
inline constexpr const char* kShippedReducedModel = "data/reduced_model_calibrated.toml";
inline constexpr const char* kShippedLstmModel = "data/models/lstm_default.json";

/// The places searched for the data directory, in order, each with how it
/// was found ("HRSG_DATA_DIR", "next to the binary", "source tree").
struct DataDirCandidate {
  std::filesystem::path path;
  std::string origin;
};
std::vector<DataDirCandidate> DataDirCandidates();

/// The data directory (see the file comment). A set HRSG_DATA_DIR that does
/// not hold the files is an error, not a fall-through, so that a mistyped
/// override is never silently replaced by the source tree. @throws
/// std::runtime_error naming every place searched when none holds them.
std::filesystem::path DataDir();

/// `root` if not empty (an explicit repository root, e.g. a test's), else DataDir().
std::string DataRoot(const std::string& root);

/// One model file of a run, resolved: the file loaded and why.
struct ModelFile {
  std::string path;    ///< absolute, normalised; empty: no file is loaded (the reduced plant's own model)
  std::string origin;  ///< "data directory", or where the user named it ("--reduced-model", "FILE:LINE:COL")
};
struct ModelFiles {
  ModelFile reduced_model;  ///< the estimator's, physics tuners' and look-ahead's reduced model
  ModelFile lstm_model;     ///< the LSTM gain scheduler's network
};

/// The model files a run on `plant` loads: the one `models` names (its
/// relative paths already resolved by the scenario loader; a path given on
/// the command line is taken against the working directory), else the data
/// directory's shipped file (the reduced model only for plant "truth": the
/// "reduced" plant's estimator uses the model itself, no file). Each file
/// named is checked to be a readable regular file. @throws
/// std::runtime_error naming the file and where it was named.
ModelFiles ResolveModelFiles(const std::string& plant, const std::string& root, const scenarios::ModelsSpec& models);

}  // namespace hrsg::supervisor
