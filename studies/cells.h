#pragma once
/// @file The cell files of a study (issue 22 item 1): OUT/cells/ holds one
/// small JSON file per finished cell (a comparison's run, an fdi-eval run, a
/// campaign script, a soak day), written as it completes, so a study that is
/// killed keeps what it finished. Each file is written atomically (a
/// `.partial` file, fsync, rename), so a file that exists under its own name
/// is complete; its name is the cell's identity (docs/outputs.md, "Cell
/// files"). Each file is the complete record of its cell's result: the
/// summary files are built from the cells' texts in cell order, whichever
/// process ran them (studies/distributed.h), and `--resume` reads them back.

#include <filesystem>
#include <string>

#include "supervisor/runner.h"

namespace hrsg::studies {

/// OUT/cells.
inline constexpr const char* kCellsFolder = "cells";

/// Removes OUT/cells (an older study's cells must not pass for this one's)
/// and creates it empty; returns its path.
/// @throws std::filesystem::filesystem_error if it cannot.
std::filesystem::path ResetCells(const std::filesystem::path& out);

/// Writes CELLS/STEM.json (`json` plus a newline) atomically.
/// @throws std::runtime_error naming the path on I/O error.
void WriteCell(const std::filesystem::path& cells, const std::string& stem, const std::string& json);

/// The cell record of a closed-loop run: its kpis.json object
/// (supervisor::KpisJson; a compare cell, the run's entry of summary.json)
/// followed, with `trace` (an fdi-eval cell), by "trace": what fdi-eval uses
/// of the run beyond kpis.json (FaultKpis::f_true_at_alarm_kg_s and
/// sizing_error_since_alarm_kg_s). Numbers are shortest round-trip, so
/// RunResultFromCell gives back every field written, bit for bit.
std::string RunCellJson(const supervisor::RunResult& result, bool trace);

/// The run of a RunCellJson text: the fields it holds (events, the replay
/// statistics and the wall time are not part of a cell; without "trace" the
/// two trace fields stay empty). @throws
/// std::runtime_error naming `where` (the cell file) and the key.
supervisor::RunResult RunResultFromCell(const std::string& text, const std::string& where);

}  // namespace hrsg::studies
