#include "studies/cells.h"

#include "supervisor/run_log.h"

namespace hrsg::studies {

std::filesystem::path ResetCells(const std::filesystem::path& out) {
  const std::filesystem::path cells = out / kCellsFolder;
  std::filesystem::remove_all(cells);
  std::filesystem::create_directories(cells);
  return cells;
}

void WriteCell(const std::filesystem::path& cells, const std::string& stem, const std::string& json) {
  std::string text = json;
  if (text.empty() || text.back() != '\n') text += '\n';
  supervisor::WriteFileAtomically(cells / (stem + ".json"), text);
}

}  // namespace hrsg::studies
