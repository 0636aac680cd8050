// hrsg policies [--keys | --fallback-keys]: the policy names `run --policy`
// accepts, one per line; with --keys, the keys a [supervisor] table may set
// instead, with --fallback-keys those of a [fallback] table, each as its
// Markdown table of docs/scenarios.md (generated from supervisor/parameters.h,
// estimators/fallback_parameters.h).
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "estimators/fallback_parameters.h"
#include "supervisor/parameters.h"
#include "supervisor/policy.h"
#include "supervisor/tuner_registry.h"

namespace hrsg::apps {

void RegisterPolicies(CLI::App& app) {
  auto keys = std::make_shared<bool>(false);
  auto fallback_keys = std::make_shared<bool>(false);
  auto* cmd = app.add_subcommand("policies", "List the arbitration policies, one per line");
  SetExample(cmd, "hrsg policies --keys");
  auto* keys_flag = cmd->add_flag("--keys", *keys,
                                  "List the keys of a [supervisor] table instead (policy and policy files): the "
                                  "Markdown table of docs/scenarios.md, with each key's type, range, default and "
                                  "meaning");
  cmd->add_flag("--fallback-keys", *fallback_keys,
                "List the keys of a [fallback] table instead (scenarios and --fallback-file): the Markdown table of "
                "docs/scenarios.md, as --keys")
      ->excludes(keys_flag);
  cmd->callback([keys, fallback_keys] {
    if (*keys) {
      std::cout << supervisor::SupervisorParametersMarkdown();
      return;
    }
    if (*fallback_keys) {
      std::cout << estimators::FallbackParametersMarkdown();
      return;
    }
    for (const auto& p : supervisor::PolicyNames(supervisor::TunerIds())) std::cout << p << "\n";
  });
}

}  // namespace hrsg::apps
