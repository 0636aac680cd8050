#pragma once
/// @file The cell files of a study (issue 22 item 1): OUT/cells/ holds one
/// small JSON file per finished cell (a comparison's run, an fdi-eval run, a
/// campaign script, a soak day), written as it completes, so a study that is
/// killed keeps what it finished. Each file is written atomically (a
/// `.partial` file, fsync, rename), so a file that exists under its own name
/// is complete; its name is the cell's identity (docs/outputs.md, "Cell
/// files"). The summary files are written from memory at the end, exactly as
/// before; the cell files are the ground of a later resume, not read yet.

#include <filesystem>
#include <string>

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

}  // namespace hrsg::studies
