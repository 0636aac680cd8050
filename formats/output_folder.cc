#include "formats/output_folder.h"

#include <algorithm>
#include <stdexcept>
#include <system_error>

namespace hrsg::formats {
namespace fs = std::filesystem;

namespace {

/// `name` against `pattern`, where `*` matches any run of characters.
bool Matches(std::string_view pattern, std::string_view name) {
  if (pattern.empty()) return name.empty();
  if (pattern.front() == '*') {
    for (size_t i = 0; i <= name.size(); ++i)
      if (Matches(pattern.substr(1), name.substr(i))) return true;
    return false;
  }
  return !name.empty() && pattern.front() == name.front() && Matches(pattern.substr(1), name.substr(1));
}

/// The entries of `dir`, sorted by name, so that messages and removals do not
/// depend on the file system's order. Empty if `dir` is not a folder.
std::vector<fs::directory_entry> Entries(const fs::path& dir) {
  std::vector<fs::directory_entry> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) out.push_back(*it);
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.path().filename() < b.path().filename(); });
  return out;
}

/// A real folder (a symbolic link to one is an entry like a file: never followed).
bool IsFolder(const fs::directory_entry& e) {
  std::error_code ec;
  return e.is_directory(ec) && !e.is_symlink(ec);
}

void CollectForeign(const fs::path& dir, const OutputSpec& spec, const std::vector<fs::path>& keep,
                    const std::string& prefix, std::vector<std::string>& out);
bool IsKept(const fs::path& entry, const std::vector<fs::path>& keep);

/// The lists a subfolder may belong to: spec.folders, and spec itself if nested.
std::vector<const OutputSpec*> FolderSpecs(const OutputSpec& spec) {
  std::vector<const OutputSpec*> out = spec.folders;
  if (spec.nested) out.push_back(&spec);
  return out;
}

/// True if everything in `dir` is owned by one of FolderSpecs(spec).
bool FolderIsOwn(const fs::path& dir, const OutputSpec& spec, const std::vector<fs::path>& keep) {
  for (const OutputSpec* f : FolderSpecs(spec)) {
    std::vector<std::string> foreign;
    CollectForeign(dir, *f, keep, "", foreign);
    if (foreign.empty()) return true;
  }
  return false;
}

void CollectForeign(const fs::path& dir, const OutputSpec& spec, const std::vector<fs::path>& keep,
                    const std::string& prefix, std::vector<std::string>& out) {
  for (const auto& e : Entries(dir)) {
    const std::string name = e.path().filename().string();
    if (OwnsName(spec, name) || IsKept(e.path(), keep)) continue;
    const bool folder = IsFolder(e);
    if (folder && FolderIsOwn(e.path(), spec, keep)) continue;
    out.push_back(prefix + name + (folder ? "/" : ""));
  }
}

/// `p` made absolute and normal, for comparing paths named in different ways.
fs::path Normal(const fs::path& p) {
  std::error_code ec;
  fs::path n = fs::weakly_canonical(p, ec);
  return ec ? fs::absolute(p).lexically_normal() : n;
}

/// True if `entry` is one of `keep` or holds one.
bool HoldsKept(const fs::path& entry, const std::vector<fs::path>& keep) {
  if (keep.empty()) return false;
  const fs::path e = Normal(entry);
  for (const auto& k : keep) {
    const fs::path n = Normal(k);
    auto [ei, ni] = std::mismatch(e.begin(), e.end(), n.begin(), n.end());
    if (ei == e.end()) return true;
  }
  return false;
}

/// True if `entry` is one of `keep` (an input of the command: not foreign).
bool IsKept(const fs::path& entry, const std::vector<fs::path>& keep) {
  if (keep.empty()) return false;
  const fs::path e = Normal(entry);
  for (const auto& k : keep)
    if (Normal(k) == e) return true;
  return false;
}

void RemoveEntry(const fs::path& p) {
  std::error_code ec;
  fs::remove_all(p, ec);
  if (ec) throw std::runtime_error("cannot remove the older output " + p.string() + ": " + ec.message());
}

}  // namespace

bool OwnsName(const OutputSpec& spec, const std::string& filename) {
  std::string_view base = filename;
  if (base.ends_with(".partial")) base.remove_suffix(8);
  for (const auto& pattern : spec.names)
    if (Matches(pattern, filename) || Matches(pattern, base)) return true;
  if (spec.owns_name && spec.owns_name(filename)) return true;
  for (const OutputSpec* inc : spec.includes)
    if (OwnsName(*inc, filename)) return true;
  return false;
}

std::vector<std::string> ForeignEntries(const fs::path& dir, const OutputSpec& spec) {
  std::vector<std::string> out;
  CollectForeign(dir, spec, {}, "", out);
  return out;
}

void RemoveOwnOutputs(const fs::path& dir, const OutputSpec& spec, const std::vector<fs::path>& keep) {
  for (const auto& e : Entries(dir)) {
    const std::string name = e.path().filename().string();
    const bool folder = IsFolder(e);
    if (HoldsKept(e.path(), keep)) {
      // An input inside an own folder: clean around it, never it.
      if (folder)
        for (const OutputSpec* f : FolderSpecs(spec)) RemoveOwnOutputs(e.path(), *f, keep);
      continue;
    }
    if (OwnsName(spec, name) || (folder && FolderIsOwn(e.path(), spec, keep))) {
      RemoveEntry(e.path());
    } else if (folder) {
      // A folder of this command's that also holds foreign files (kept under
      // --force): its own files go, the foreign ones stay.
      for (const OutputSpec* f : FolderSpecs(spec)) RemoveOwnOutputs(e.path(), *f, keep);
    }
  }
}

std::string PrepareOutputFolder(const fs::path& dir, const OutputSpec& spec, bool force,
                                const std::vector<fs::path>& keep, std::string_view option) {
  std::vector<std::string> foreign;
  CollectForeign(dir, spec, keep, "", foreign);
  if (!foreign.empty() && !force) {
    // At most ten names: the message stays one readable line.
    constexpr size_t kShown = 10;
    std::string list;
    for (size_t i = 0; i < foreign.size() && i < kShown; ++i) list += (i ? ", " : "") + foreign[i];
    if (foreign.size() > kShown) list += " and " + std::to_string(foreign.size() - kShown) + " more";
    return std::string(option) + " " + dir.string() + " holds files hrsg " + spec.command +
           " did not write: " + list + " (use an empty folder, or --force to write beside them)";
  }
  RemoveOwnOutputs(dir, spec, keep);
  return {};
}

}  // namespace hrsg::formats
