#pragma once
/// @file The cells of a study run by one process or over MPI (issue 24
/// items 1-4). A study (compare, a seed sweep, fdi-eval, campaign, soak) is a
/// list of independent cells (a run, a script, a day); each cell's result is
/// one JSON text, the cell file OUT/cells/<stem>.json (studies/cells.h), and
/// the study builds its summary files from those texts in cell order, so the
/// summaries are the same bytes whichever process ran which cell.
///
/// RunCells runs the cells:
///   - one process (no mpirun, or mpirun -n 1): every cell locally, in
///     parallel over `threads` OpenMP threads, longest first;
///   - N > 1 ranks: rank 0 hands cell indices out, longest first, to the
///     threads of ranks 1..N-1 as each asks (cells differ in length by 100x:
///     a static split would leave ranks idle), and runs cells on its own
///     threads as well; a worker thread sends its cell's text back with its
///     next request. Only rank 0 writes cell files and summaries, and only
///     it prints: the workers' stdout is /dev/null (InitMpi) and they have no
///     progress line. A worker's RunCells does not return: when no cell is
///     left it finalises MPI and exits with status 0.
///
/// Resume (`--resume`): OUT/cells.manifest names the study and the
/// SHA-256 of its configuration (CellRunOptions::config); a resumed study
/// with another configuration is refused naming that file, and so is a cell
/// file whose stem is not one of the study's cells. The cells that have a
/// file are read, not run; the others run. While cells run,
/// OUT/cells.running lists them ("stem rank" lines, rewritten
/// atomically as cells start and end, removed at the end): a study killed
/// mid-way (kill -9 of every rank, or Open MPI aborting the job when one
/// rank dies) leaves it naming the cells it lost, which --resume reports on
/// stderr before running them again.
///
/// Accounting (rank 0): the progress line counts cells and simulated days
/// per wall-clock second; at the end stderr gets, and OUT/accounting.json
/// holds, per rank its busy time (the sum of its cells' wall times) and
/// cells, and the load imbalance max busy / mean busy (docs/studies.md).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "studies/progress.h"

namespace hrsg::studies {

/// This process's place in the MPI job: rank 0 of 1 without MPI.
struct MpiWorld {
  int rank{0};
  int size{1};
};

/// Starts MPI if this binary was built with it (HRSG_MPI) and was started by
/// an MPI launcher (mpirun, srun: their environment variables are set);
/// else does nothing, so `hrsg` runs where no launcher is installed. On a
/// rank other than 0 stdout is sent to /dev/null. Call once, first in main.
void InitMpi(int* argc, char*** argv);
/// Ends MPI if InitMpi started it (idempotent).
void FinalizeMpi();
/// With more than one rank: ends every rank of the job with `status`
/// (MPI_Abort), so that a command that failed on one rank (bad options, an
/// output folder refused, a resume that does not match) leaves no rank
/// waiting for it. Does nothing in a lone process.
void AbortMpi(int status);
/// The world InitMpi joined ({0, 1} without MPI).
MpiWorld World();
/// World().rank == 0: the process that prints and writes files.
inline bool IsRootRank() { return World().rank == 0; }

/// One cell of a study: `stem` names its cell file (unique in the study);
/// `sim_s` is its simulated time [s], the cost estimate of the
/// longest-first order and the simulated days of the progress line.
struct CellSpec {
  std::string stem;
  double sim_s{0.0};
};

struct CellRunOptions {
  std::string study;            ///< "compare", "fdi-eval", "campaign", "soak": names it in the manifest and errors
  std::filesystem::path out_dir;  ///< OUT; empty: no files at all (tests of the study code)
  /// Text of everything the cells' results depend on besides their stems
  /// (the study's options): its SHA-256 is the manifest's config_sha256.
  std::string config;
  bool resume{false};           ///< read the cells that have a file (above); false: ResetCells first
  /// The study's reader of a cell text: on --resume every cell file found is
  /// read with it before any cell runs, so a file that is JSON but not a
  /// whole cell (a key missing, a wrong type) is refused at once, naming the
  /// file and the key, not after hours of running the others. May be empty.
  std::function<void(const std::string& text, const std::string& where)> check;
  int threads{0};               ///< concurrent cells per rank; 0: OpenMP's default
  Progress* progress{nullptr};  ///< rank 0's progress line (counts cells); null: silent
};

/// The result of one cell: its text (the cell file's content, without the
/// final newline) or, if it failed, the error (its text then empty; no cell
/// file is written, so --resume runs it again).
struct CellOutcome {
  std::string text;
  std::string error;
  /// Resident set of the process that ran the cell, just after it [MiB]
  /// (studies::ResidentMiB); NaN for a cell read back by a resume. A
  /// measurement of the process, not part of the cell's result.
  double rss_mib{std::numeric_limits<double>::quiet_NaN()};
  bool ok() const { return error.empty(); }
};

/// Runs cell `index` and returns its text; may throw (the message becomes
/// CellOutcome::error). Called from several threads at once.
using CellFunction = std::function<std::string(std::size_t index)>;

/// Runs the cells (file comment) and returns their outcomes in cell order
/// (on rank 0; on a worker it does not return). @throws std::invalid_argument
/// for a repeated stem, std::runtime_error naming the file for a resume that
/// does not match (another study or configuration, no manifest, a foreign
/// cell file, a cell file that is not JSON) or a cell file that cannot be
/// written.
std::vector<CellOutcome> RunCells(const std::vector<CellSpec>& cells, const CellFunction& run,
                                  const CellRunOptions& options);

/// OUT/cells.manifest and OUT/cells.running (above), and OUT/accounting.json (docs/outputs.md).
inline constexpr const char* kStudyManifest = "cells.manifest";
inline constexpr const char* kRunningCells = "cells.running";
inline constexpr const char* kAccountingFile = "accounting.json";

/// Per-rank accounting of one RunCells (the last one of this process).
struct CellAccounting {
  std::vector<double> busy_s;  ///< per rank: the sum of its cells' wall times [s]
  std::vector<long> cells;     ///< per rank: cells it ran (resumed cells are not counted)
  long resumed{0};             ///< cells read from their files
  double wall_s{0.0};          ///< RunCells' wall time [s]
  double sim_days{0.0};        ///< simulated days of the cells run (not of the resumed ones)
  /// max busy / mean busy over the ranks that could run cells (1 when all
  /// equal; NaN if nothing ran).
  double imbalance() const;
};
CellAccounting LastAccounting();

}  // namespace hrsg::studies
