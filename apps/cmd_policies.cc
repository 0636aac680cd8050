// hrsg policies [--keys]: the policy names `run --policy` accepts, one per
// line; with --keys, the keys a [supervisor] table may set instead, as the
// Markdown table of docs/scenarios.md (generated from supervisor/parameters.h).
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "supervisor/parameters.h"
#include "supervisor/policy.h"
#include "supervisor/tuner_registry.h"

namespace hrsg::apps {

void RegisterPolicies(CLI::App& app) {
  auto keys = std::make_shared<bool>(false);
  auto* cmd = app.add_subcommand("policies", "List the arbitration policies, one per line");
  cmd->add_flag("--keys", *keys,
                "List the keys of a [supervisor] table instead (policy and policy files): the Markdown table of "
                "docs/scenarios.md, with each key's type, range, default and meaning");
  cmd->callback([keys] {
    if (*keys) {
      std::cout << supervisor::SupervisorParametersMarkdown();
      return;
    }
    for (const auto& p : supervisor::PolicyNames(supervisor::TunerIds())) std::cout << p << "\n";
  });
}

}  // namespace hrsg::apps
