#include "studies/compare.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "formats/json_rule.h"
#include "studies/cells.h"
#include "studies/distributed.h"
#include "studies/report.h"
#include "supervisor/run_log.h"
#include "supervisor/tuner_registry.h"

namespace hrsg::studies {

std::string PolicyFolder(const std::string& policy) {
  std::string s = policy;
  for (char& c : s)
    if (c == ':' || c == '/' || c == '\\') c = '_';
  return s;
}

void CheckVariantLabel(const std::string& label) {
  auto ok = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-'; };
  if (label.empty() || label.size() > 64 || !std::isalnum(static_cast<unsigned char>(label.front())) ||
      !std::all_of(label.begin(), label.end(), ok))
    throw std::invalid_argument("compare: variant label '" + label +
                                "' is not 1..64 characters of A-Z, a-z, 0-9, _ and - starting with a letter or "
                                "digit (it names the runs' folders; rename the policy file)");
}

std::string VariantLabelOf(const std::string& policy_file) {
  const std::string label = std::filesystem::path(policy_file).stem().string();
  CheckVariantLabel(label);
  return label;
}

std::vector<CompareRow> CheckedRows(const std::vector<scenarios::Scenario>& scs, const CompareOptions& opt) {
  if (scs.empty()) throw std::invalid_argument("compare: no scenarios");
  std::vector<std::string> policies = opt.policies;
  const auto known = supervisor::PolicyNames(supervisor::TunerIds());
  if (policies.empty() || (policies.size() == 1 && policies[0] == "all")) policies = known;
  for (const auto& p : policies) supervisor::MakePolicy(p, supervisor::TunerIds());  // refuse unknown names before any run
  for (size_t i = 0; i < policies.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      if (policies[i] == policies[j]) throw std::invalid_argument("compare: policy '" + policies[i] + "' is listed twice");
  if (!opt.variants.empty() && !opt.supervisor.empty())
    throw std::invalid_argument("compare: a policy file and variants at once (each variant carries its parameters)");
  for (size_t i = 0; i < opt.variants.size(); ++i) {
    CheckVariantLabel(opt.variants[i].label);
    for (size_t j = 0; j < i; ++j)
      if (opt.variants[i].label == opt.variants[j].label)
        throw std::invalid_argument("compare: two variants are labelled '" + opt.variants[i].label + "' (" +
                                    opt.variants[j].supervisor.where + ", " + opt.variants[i].supervisor.where +
                                    "): each label names its runs' folder");
  }
  std::vector<CompareRow> rows;
  for (const auto& p : policies) {
    if (opt.variants.empty()) {
      rows.push_back({p, p, "", PolicyFolder(p), opt.supervisor});
      continue;
    }
    for (const auto& v : opt.variants) {
      const std::string name = supervisor::RunRowName(p, v.label);
      rows.push_back({name, p, v.label, PolicyFolder(name), v.supervisor});
    }
  }
  for (size_t i = 0; i < rows.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      if (rows[i].folder == rows[j].folder)
        throw std::invalid_argument("compare: '" + rows[j].name + "' and '" + rows[i].name +
                                    "' would share the folder '" + rows[i].folder + "'");
  for (const auto& sc : scs) {
    if (opt.variants.empty()) supervisor::EffectiveSupervisorSpec(sc.supervisor, opt.supervisor);  // and bad parameters
    for (const auto& v : opt.variants) supervisor::EffectiveSupervisorSpec(sc.supervisor, v.supervisor);
    estimators::FallbackConfig fallback;
    estimators::OutletSubstituteConfig substitute;
    supervisor::ApplyFallbackSpec(sc.fallback, fallback, substitute);
  }
  for (size_t i = 0; i < scs.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      if (scs[i].name == scs[j].name)
        throw std::invalid_argument("compare: two scenarios are named '" + scs[i].name + "'");
  return rows;
}

std::vector<std::string> CheckedPolicies(const std::vector<scenarios::Scenario>& scs, const CompareOptions& opt) {
  std::vector<std::string> names;
  for (const auto& row : CheckedRows(scs, opt)) names.push_back(row.name);
  return names;
}

GridRun GridRunOf(const scenarios::Scenario& sc, const CompareRow& row, const std::filesystem::path& dir) {
  GridRun g{sc, row.policy, dir.string()};
  if (!row.label.empty()) {
    g.label = row.label;
    g.supervisor = row.supervisor;
  }
  return g;
}

std::string GridCellStem(const std::filesystem::path& study_dir, const GridRun& run) {
  std::string stem;
  for (const auto& part : std::filesystem::path(run.out_dir).lexically_relative(study_dir)) {
    if (!stem.empty()) stem += "__";
    stem += part.string();
  }
  return stem;
}

namespace {

/// What a grid's results depend on besides the cell stems: each run's
/// scenario name, seed and length, policy and label, and the plant and
/// accommodation of all (the resume manifest, studies/distributed.h).
std::string GridConfig(const std::vector<GridRun>& runs, const CompareOptions& opt) {
  std::ostringstream os;
  os.precision(17);
  os << "plant " << opt.plant << "\naccommodate " << opt.accommodate << "\n";
  for (const GridRun& r : runs)
    os << r.scenario.name << " seed " << r.scenario.seed << " duration_s " << r.scenario.duration_s << " policy "
       << r.policy << " label " << r.label << "\n";
  return os.str();
}

}  // namespace

std::vector<supervisor::RunResult> RunGrid(const std::vector<GridRun>& runs, const CompareOptions& opt) {
  std::vector<CellSpec> cells;
  for (const GridRun& run : runs)  // without a folder, no files: the index names the cell
    cells.push_back({opt.out_dir.empty() ? std::to_string(cells.size()) : GridCellStem(opt.out_dir, run),
                     run.scenario.duration_s});
  CellRunOptions co;
  co.study = "compare";
  co.check = [](const std::string& text, const std::string& where) { RunResultFromCell(text, where); };
  co.out_dir = opt.out_dir;
  co.config = GridConfig(runs, opt);
  co.resume = opt.resume;
  co.threads = opt.threads;
  co.progress = opt.progress;
  const auto run_cell = [&](size_t i) {
    const GridRun& run = runs[i];
    supervisor::RunOptions ro;
    ro.policy = run.policy;
    ro.plant = opt.plant;
    ro.accommodate = opt.accommodate;
    ro.supervisor = run.supervisor ? *run.supervisor : opt.supervisor;
    ro.label = run.label;
    ro.supervisor.policy.reset();  // the names come from the grid
    ro.supervisor.policy_where.clear();
    ro.out_dir = run.out_dir;
    return RunCellJson(supervisor::RunScenario(run.scenario, ro), false);
  };
  // Each run's cell file as it ends, so a killed comparison keeps them.
  const std::vector<CellOutcome> outcomes = RunCells(cells, run_cell, co);
  std::vector<supervisor::RunResult> results(runs.size());
  std::string all_errors;
  for (size_t i = 0; i < runs.size(); ++i) {
    if (outcomes[i].ok()) {
      results[i] = RunResultFromCell(outcomes[i].text, (std::filesystem::path(opt.out_dir) / kCellsFolder /
                                                        (cells[i].stem + ".json")).string());
      continue;
    }
    std::ostringstream os;
    os << runs[i].scenario.name << " (seed " << runs[i].scenario.seed << ") / " << runs[i].policy << ": "
       << outcomes[i].error;
    if (!all_errors.empty()) all_errors += '\n';
    all_errors += os.str();
  }
  if (!all_errors.empty()) throw std::runtime_error("compare: runs failed:\n" + all_errors);
  return results;
}

std::string SummaryCsvHeader() {
  return "scenario,policy,plant,iae_c_s,max_overshoot_c,settling_time_s,control_effort_variance,max_undershoot_c,"
         "time_outside_5c_s,switch_count,accommodate,anti_windup,leak_detected,detection_delay_s,false_alarms,"
         "f_hat_final_kg_s,f_true_kg_s";
}

std::string SummaryCsvRow(const supervisor::RunResult& r) {
  std::string line;
  for (const std::string* field : {&r.scenario, &r.policy, &r.plant}) {
    line += *field;
    line += ',';
  }
  formats::AppendNumber(line, r.kpis.iae_c_s);
  line += ",";
  formats::AppendNumber(line, r.kpis.max_overshoot_c);
  line += ",";
  if (r.kpis.settling_time_s) formats::AppendNumber(line, *r.kpis.settling_time_s);
  line += ",";
  formats::AppendNumber(line, r.kpis.control_effort_variance);
  line += ",";
  formats::AppendNumber(line, r.kpis.max_undershoot_c);
  line += ",";
  formats::AppendNumber(line, r.kpis.time_outside_5c_s);
  line += ',';
  line += std::to_string(r.switch_count);
  // What summary.md shows besides: the run's switches (its policy's markers
  // there), the leak detection and sizing (docs/outputs.md, summary.csv).
  for (const bool b : {r.accommodate, r.anti_windup, r.fault.detected}) line += b ? ",1" : ",0";
  line += ',';
  if (r.fault.detection_delay_s) formats::AppendNumber(line, *r.fault.detection_delay_s);
  line += ',';
  line += std::to_string(r.fault.false_alarms);
  line += ',';
  formats::AppendNumber(line, r.fault.f_hat_final_kg_s);
  line += ',';
  formats::AppendNumber(line, r.fault.f_true_kg_s);
  return line;
}

void RemoveSummaries(const std::filesystem::path& dir) {
  for (const char* f : kCompareSummaryFiles) std::filesystem::remove(dir / f);
  for (const char* f : kSweepSummaryFiles) std::filesystem::remove(dir / f);
}

void WriteCompareSummary(const std::filesystem::path& out, const std::vector<supervisor::RunResult>& results) {
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  std::string csv = SummaryCsvHeader() + "\n";
  for (const auto& r : results) {
    list.push_back(nlohmann::ordered_json::parse(supervisor::KpisJson(r)));
    csv += SummaryCsvRow(r);
    csv += '\n';
  }
  supervisor::WriteFileAtomically(out / "summary.csv", csv);
  supervisor::WriteFileAtomically(out / "summary.md", supervisor::KpiTable(results));
  // T37: the kpis.json rule ("NaN", "Infinity", "-Infinity").
  supervisor::WriteFileAtomically(out / "summary.json", formats::DumpJson(list, 2) + "\n");  // last: the completion marker
}

std::vector<supervisor::RunResult> ComparePolicies(const std::vector<scenarios::Scenario>& scs, const CompareOptions& opt) {
  if (opt.out_dir.empty()) throw std::invalid_argument("compare: an output folder is required");
  const std::vector<CompareRow> rows = CheckedRows(scs, opt);

  const std::filesystem::path out(opt.out_dir);
  std::filesystem::create_directories(out);
  // An older comparison's or seed sweep's summaries must not outlive a failed run as this one's result.
  RemoveSummaries(out);

  std::vector<GridRun> runs;
  for (const auto& sc : scs)
    for (const auto& row : rows) runs.push_back(GridRunOf(sc, row, out / sc.name / row.folder));
  const std::vector<supervisor::RunResult> results = RunGrid(runs, opt);
  WriteCompareSummary(out, results);
  return results;
}

const formats::OutputSpec& CompareOutputs() {
  // OUT/<scenario>/: only the run folders of its policies.
  static const formats::OutputSpec scenario_folder{.command = "compare", .folders = {&supervisor::RunFolderOutputs()}};
  static const formats::OutputSpec spec{
      .command = "compare",
      .names = {"summary.json", "summary.csv", "summary.md", "sweep.json", "sweep.csv", "sweep.md", "cells",
                "cells.manifest", "cells.running", "accounting.json"},
      .includes = {&ReportOutputs()},
      .folders = {&scenario_folder},
      .nested = true};
  return spec;
}

}  // namespace hrsg::studies
