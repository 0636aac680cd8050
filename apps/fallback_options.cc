#include "apps/fallback_options.h"

#include "apps/cli.h"
#include "estimators/fallback_parameters.h"

namespace hrsg::apps {

scenarios::FallbackSpec FallbackOptions::Spec() const {
  scenarios::FallbackSpec spec;
  if (!file.empty()) spec = scenarios::LoadFallbackFile(file);
  auto& values = spec.values;  // by [fallback] key (estimators/fallback_parameters.h)
  if (substitute) values["substitute"] = 1.0;
  if (substitute_max_option != nullptr && substitute_max_option->count() > 0) {
    if (values.count("substitute") == 0 || values.at("substitute") == 0.0)
      throw CLI::ValidationError("--substitute-max needs --substitute (or substitute = true in --fallback-file)");
    values["substitute_max_s"] = substitute_max_s;
  }
  return spec;
}

void AddFallbackOptions(CLI::App* cmd, const std::shared_ptr<FallbackOptions>& fallback) {
  cmd->add_option("--fallback-file", fallback->file,
                  "TOML file with a [fallback] table: hold, operator and substitute settings (docs/scenarios.md)");
  cmd->add_flag("--substitute", fallback->substitute,
                "y lost past the hold: close on the model substitute for y with PI forced (docs/reliability.md)");
  // The range of the key it sets, refused before anything is read.
  const scenarios::ParameterKey& key = estimators::FindFallbackParameter("substitute_max_s")->key;
  fallback->substitute_max_option =
      cmd->add_option("--substitute-max", fallback->substitute_max_s,
                      "Longest time on the substitute [s], 0..86400 (needs --substitute)")
          ->check(Number(key.lo, key.hi, key.unit))
          ->capture_default_str();
}

}  // namespace hrsg::apps
