#include "apps/column_option.h"

#include "apps/cli.h"

namespace hrsg::apps {

namespace {
std::string RoleList(const std::map<std::string, std::string>& roles) {
  std::string s;
  for (const auto& [role, name] : roles) s += (s.empty() ? "" : ", ") + role;
  return s;
}
}  // namespace

CLI::Option* AddColumnOption(CLI::App* cmd, std::vector<std::string>& items,
                             const std::map<std::string, std::string>& roles) {
  std::string help = "Map a role to a column, ROLE=NAME, repeatable or comma-separated (roles, default column: ";
  bool first = true;
  for (const auto& [role, name] : roles) {
    help += (first ? "" : ", ") + role + "=" + (name.empty() ? "(none)" : name);
    first = false;
  }
  help += "; docs/cli.md \"Column roles\")";
  return cmd->add_option("--column", items, help)->delimiter(',')->transform(Trimmed());
}

std::map<std::string, std::string> ParseColumnOption(const std::vector<std::string>& items,
                                                     const std::map<std::string, std::string>& roles,
                                                     const std::string& command) {
  std::map<std::string, std::string> out;
  for (const auto& item : items) {
    const auto eq = item.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
      throw CLI::ValidationError("--column", "expects ROLE=NAME, got '" + item + "'");
    const std::string role = item.substr(0, eq);
    if (!roles.count(role)) {
      const std::string near = ClosestName(role, [&] {
        std::vector<std::string> v;
        for (const auto& [r, n] : roles) v.push_back(r);
        return v;
      }());
      throw CLI::ValidationError("--column", "unknown role '" + role + "' for " + command + " (roles: " +
                                                 RoleList(roles) + ")" +
                                                 (near.empty() ? "" : "; did you mean '" + near + "'?"));
    }
    out[role] = item.substr(eq + 1);
  }
  return out;
}

}  // namespace hrsg::apps
