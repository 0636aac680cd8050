#pragma once
/// @file The report of a run or a comparison: DIR/report.html, one
/// self-contained page (inline CSS and SVG, no script, no network request of
/// any kind) with the paper's figures and Table 3, and each figure also as a
/// standalone SVG in DIR/figures/. Figures are rendered by gnuplot (Debian
/// package gnuplot-nox) from the run files; docs/report.md lists them.
///
/// DIR is either
///   - a run folder: kpis.json, timeseries.csv, events.csv (`hrsg run`),
///   - a comparison folder: summary.json at the top and, for every entry,
///     DIR/<scenario>/<PolicyFolder(policy)>/ holding a run's files
///     (`hrsg compare`), or
///   - a seed sweep's folder: sweep.json and sweep.csv (`hrsg compare
///     --seeds`), drawn by WriteSweepReport.
///
/// What the report draws is discovered from the files, so it grows with the
/// project: tuners from the `<id>_kp` columns of timeseries.csv, the leak
/// estimator from `f_hat_kg_s` (and its companions, docs/report.md), fault
/// and switch KPIs from kpis.json. Whatever is absent is skipped with a note
/// in the report (ReportResult::notes).

#include <filesystem>
#include <string>
#include <vector>

#include "formats/output_folder.h"

namespace hrsg::studies {

struct ReportOptions {
  /// gnuplot program: a name looked up on PATH, or a path.
  std::string gnuplot{"gnuplot"};
  /// Upper bound on the points drawn per trace [-], >= 100. Longer traces are
  /// decimated (constant runs collapsed, then min/max per time bucket, so
  /// peaks survive).
  int max_points_per_trace{2000};

  /// Empty if valid, else "field: value (expected ...)".
  std::string Validate() const;
};

struct ReportResult {
  std::filesystem::path html;                 ///< DIR/report.html
  std::vector<std::filesystem::path> figures;  ///< DIR/figures/*.svg, in page order
  std::vector<std::string> notes;              ///< what was skipped, and why
  int runs{0};                                ///< runs drawn
};

/// Writes DIR/report.html and DIR/figures/ (replacing older ones). Any older
/// report.html is removed first, and the new one appears only when complete,
/// so a failed report leaves no report.html.
/// @throws std::invalid_argument for invalid options; std::runtime_error
/// naming the missing or unreadable file if DIR holds neither a run nor a
/// comparison (or one of its runs lacks a file), naming gnuplot and its
/// Debian package if gnuplot cannot be found, and with gnuplot's messages if
/// it fails.
ReportResult WriteReport(const std::filesystem::path& dir, const ReportOptions& options = {});

/// The report of a seed sweep (WriteReport calls it for a folder holding
/// sweep.json): DIR/report.html with, per scenario, the statistics table
/// (sweep.md's, paired cells shaded where the sign test gives p < 0.05) and,
/// for the IAE and the max overshoot, every seed's value per policy beside
/// its difference from the baseline on the same seed; the figures also in
/// DIR/figures/ (sweep_iae_<scenario>.svg, sweep_mo_<scenario>.svg). Drawn
/// from ReadSweep (sweep.h), so the points and the table come from the same
/// runs. ReportResult::runs counts the sweep's runs. @throws as ReadSweep
/// does for a bad sweep.json or sweep.csv, and as WriteReport for options
/// and gnuplot; a failed report leaves no report.html.
ReportResult WriteSweepReport(const std::filesystem::path& dir, const ReportOptions& options = {});

/// What WriteReport writes into the folder it reports on: report.html and
/// figures/ (with their .partial forms). Part of the own outputs of every
/// command that writes a report into its --out (run, replay, compare).
const formats::OutputSpec& ReportOutputs();

}  // namespace hrsg::studies
