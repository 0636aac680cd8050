#pragma once
/// @file --reduced-model FILE and --lstm-model FILE, the same two options on
/// every command that runs the loop (docs/cli.md, "Model files"): model
/// files of the user's own in place of the shipped ones. They win over a
/// policy file's and a scenario's [models] table (docs/scenarios.md).

#include <CLI/CLI.hpp>
#include <memory>
#include <string>

#include "scenarios/scenario.h"

namespace hrsg::apps {

struct ModelOptions {
  std::string reduced_model, lstm_model;  ///< empty: not given
  /// The files given, as a [models] spec (paths as given: the run takes a
  /// relative one against the working directory).
  scenarios::ModelsSpec Spec() const;
  /// `spec` with the files given in place of its own.
  scenarios::ModelsSpec Over(const scenarios::ModelsSpec& spec) const { return spec.Overlay(Spec()); }
};

/// Adds --reduced-model and --lstm-model to `cmd`, filling `*models`.
void AddModelOptions(CLI::App* cmd, const std::shared_ptr<ModelOptions>& models);

}  // namespace hrsg::apps
