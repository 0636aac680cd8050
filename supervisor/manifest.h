#pragma once
/// @file The run manifest (reliability tests T34, T35; docs/logging.md):
/// DIR/manifest.json, written atomically before the first step, holds the
/// master seed, the canonical configuration and its SHA-256, and the build,
/// so that `hrsg rerun DIR` can repeat the run from the manifest alone and
/// compare the SHA-256 of its timeseries.csv and events.csv.
///
/// Canonical configuration (the bytes config_sha256 is computed over): the
/// manifest's "config" object serialised compactly (keys in a fixed order,
/// numbers in the shortest round-trip form): the scenario as loaded (every
/// field) and its file text when it has one, the policy, the plant, the
/// options (accommodate, the control-law bounds) and the SHA-256 of every
/// file under data/ (the model files a run may read).
///
/// A replay (`hrsg replay DATA --out DIR`, kind "replay") writes the same
/// manifest with, as its configuration, the input data file (the path as
/// given, since the replay's events cite it, and its SHA-256), every
/// ReplayOptions field and the data/ hashes; `hrsg rerun DIR` then refuses to
/// run, naming the file, if the data file is missing or its SHA-256 changed.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "scenarios/scenario.h"
#include "supervisor/replay.h"
#include "supervisor/runner.h"

namespace hrsg::supervisor {

/// SHA-256 (FIPS 180-4) of `data`, as 64 lowercase hex digits.
std::string Sha256Hex(std::string_view data);
/// Of a file's bytes. @throws std::runtime_error if it cannot be read.
std::string FileSha256Hex(const std::filesystem::path& path);

/// The manifest text (strict JSON) of a run of `scenario` with `options`.
std::string RunManifestJson(const scenarios::Scenario& scenario, const RunOptions& options);
/// Writes DIR/manifest.json (atomically) when options.out_dir is set; no-op otherwise.
void WriteRunManifest(const scenarios::Scenario& scenario, const RunOptions& options);

/// The manifest text of a replay of `data_path` (the path exactly as given)
/// with `options`. @throws std::runtime_error if the data file cannot be read.
std::string ReplayManifestJson(const std::string& data_path, const ReplayOptions& options);
/// Writes DIR/manifest.json of a replay when options.out_dir is set; no-op otherwise.
void WriteReplayManifest(const std::string& data_path, const ReplayOptions& options);

/// Where two log files first differ.
struct LogComparison {
  bool same{false};
  std::string sha_a, sha_b;
  std::uint64_t line{0};  ///< first differing file line (1-based), 0 if same
  std::string seq;        ///< that record's seq ("" if none)
  std::string column;     ///< first differing column name ("" if the widths differ)
  std::string a, b;       ///< the two cells (or lines), shortened
};
LogComparison CompareLogFiles(const std::filesystem::path& a, const std::filesystem::path& b);

/// The version of the run logs' bytes (timeseries.csv, events.csv), recorded
/// in every manifest as "log_format" (docs/logging.md "Format versions"). A
/// change to what the same run writes bumps it, so that `hrsg rerun` can say
/// why an older run's logs no longer match byte for byte.
inline constexpr const char* kLogFormat = "hrsg-run-log/2";

struct RerunReport {
  std::string kind{"run"};          ///< the manifest's kind: "run" or "replay"
  std::string log_format;           ///< recorded ("hrsg-run-log/1" if the manifest predates the key)
  std::string data_file;            ///< replay: the input data file used, SHA-256 checked
  std::filesystem::path original, rerun;
  std::string config_sha256;        ///< recorded in the manifest
  std::string config_sha256_now;    ///< recomputed from the current tree
  LogComparison timeseries, events;
  bool Match() const { return timeseries.same && events.same; }
};
/// Repeats the run described by DIR/manifest.json into `out` (created) and
/// compares its logs with DIR's (the committed files, or NAME.partial of a
/// killed run). A replay's manifest is replayed again from its data file.
/// @throws std::runtime_error if the manifest is missing or invalid; for a
/// replay, if the input data file is missing or its SHA-256 differs from the
/// recorded one (even with `force`: other data cannot reproduce the replay;
/// the message names the file); unless `force`, if the configuration
/// recomputed from the current tree (scenario, data/ files) differs from the
/// recorded hash.
RerunReport Rerun(const std::filesystem::path& dir, const std::filesystem::path& out, bool force = false);
std::string FormatRerun(const RerunReport& report);

/// What `hrsg rerun` writes into its --out folder: a run folder
/// (RunFolderOutputs), or for a study's folder one under each run's relative
/// path (<scenario>/<policy>/, seed_K/..., runs/...): subfolders that hold
/// only such folders.
const formats::OutputSpec& RerunOutputs();

}  // namespace hrsg::supervisor
