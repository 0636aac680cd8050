#include "supervisor/data_dir.h"

#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <system_error>

#ifndef HRSG_SOURCE_DIR
#define HRSG_SOURCE_DIR "."
#endif

namespace hrsg::supervisor {
namespace fs = std::filesystem;

namespace {

bool HoldsData(const fs::path& dir) {
  std::error_code ec;
  return fs::is_regular_file(dir / kDataDirMarker, ec);
}

}  // namespace

std::vector<DataDirCandidate> DataDirCandidates() {
  std::vector<DataDirCandidate> out;
  if (const char* env = std::getenv("HRSG_DATA_DIR"); env && *env) out.push_back({fs::path(env), "HRSG_DATA_DIR"});
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec && !exe.empty())
    out.push_back({(exe.parent_path() / ".." / "share" / "hrsg-ftc").lexically_normal(), "next to the binary"});
  out.push_back({fs::path(HRSG_SOURCE_DIR), "source tree"});
  return out;
}

fs::path DataDir() {
  const std::vector<DataDirCandidate> candidates = DataDirCandidates();
  std::string searched;
  for (const auto& c : candidates) {
    if (HoldsData(c.path)) return c.path;
    searched += (searched.empty() ? "" : ", ") + c.path.string() + " (" + c.origin + ")";
    // An override that does not hold the data is a mistake to report, not to
    // fall through: the run would otherwise read the source tree's files.
    if (c.origin == "HRSG_DATA_DIR")
      throw std::runtime_error("HRSG_DATA_DIR=" + c.path.string() + " does not hold " + kDataDirMarker +
                               " (not a data directory)");
  }
  throw std::runtime_error(std::string("no data directory holds ") + kDataDirMarker + "; searched: " + searched +
                           "; set HRSG_DATA_DIR or install with cmake --install");
}

std::string DataRoot(const std::string& root) { return root.empty() ? DataDir().string() : root; }

namespace {

ModelFile Named(const std::optional<std::string>& path, const std::string& where, const char* what) {
  std::error_code ec;
  const fs::path p = fs::absolute(*path, ec).lexically_normal();
  const std::string from = where.empty() ? std::string() : " (named at " + where + ")";
  if (fs::is_directory(p, ec)) throw std::runtime_error(p.string() + ": " + what + " is a directory, not a file" + from);
  if (!fs::is_regular_file(p, ec)) throw std::runtime_error(p.string() + ": " + what + " not found" + from);
  if (!std::ifstream(p, std::ios::binary)) throw std::runtime_error(p.string() + ": " + what + " cannot be read" + from);
  return {p.string(), where};
}

ModelFile Shipped(const std::string& root, const char* rel) {
  const fs::path p = (fs::absolute(DataRoot(root)) / rel).lexically_normal();
  return {p.string(), "data directory"};
}

}  // namespace

ModelFiles ResolveModelFiles(const std::string& plant, const std::string& root, const scenarios::ModelsSpec& models) {
  ModelFiles f;
  if (models.reduced_model) f.reduced_model = Named(models.reduced_model, models.reduced_model_where, "reduced-model file");
  else if (plant == "truth") f.reduced_model = Shipped(root, kShippedReducedModel);
  if (models.lstm_model) f.lstm_model = Named(models.lstm_model, models.lstm_model_where, "LSTM model file");
  else f.lstm_model = Shipped(root, kShippedLstmModel);
  return f;
}

}  // namespace hrsg::supervisor
