// hrsg report DIR: DIR/report.html and DIR/figures/*.svg of a run, a comparison or a seed sweep.
#include <iostream>

#include "apps/commands.h"
#include "studies/report.h"

namespace hrsg::apps {

CLI::Option* AddHighlightOption(CLI::App* cmd, std::vector<std::string>& highlight) {
  return cmd->add_option("--highlight", highlight,
                  "Policies (comma-separated) drawn in colour in the overlaid figures, the others thin and grey; "
                  "'all': every one (default: every run if a scenario has at most 6, else transient:pinn, "
                  "transient:pinn+lstm, the fixed:* policy of lowest IAE and the lowest IAE up to 6)")
      ->delimiter(',')
      ->transform(Trimmed());
}

void CheckHighlight(const std::vector<std::string>& highlight) {
  studies::ReportOptions o;
  o.highlight = highlight;
  if (const std::string e = o.Validate(); e.rfind("highlight: ", 0) == 0)
    throw CLI::ValidationError("--highlight", e.substr(11));  // a usage error, as at parse time
}

void RegisterReport(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto opt = std::make_shared<studies::ReportOptions>();
  auto* cmd = app.add_subcommand("report", "Write DIR/report.html (figures, KPI table) of a run, comparison or seed-sweep folder");
  SetExample(cmd, "hrsg report out/run --max-points 800");
  cmd->add_option("dir", *dir, "A run folder (kpis.json), a comparison folder (summary.json) or a seed sweep's folder (sweep.json)")->required();
  // ReportOptions takes any count from 100 on; 1e7 is already more than
  // an SVG viewer draws (a 400-day run at 1 s has 3.5e7 points per trace).
  cmd->add_option("--max-points", opt->max_points_per_trace, "Points drawn per trace at most (>= 100)")
      ->check(WholeNumber(100, 10000000))
      ->capture_default_str();
  cmd->add_option("--gnuplot", opt->gnuplot, "gnuplot program (name on PATH or path)")->capture_default_str();
  AddHighlightOption(cmd, opt->highlight);
  cmd->callback([dir, opt] {
    CheckHighlight(opt->highlight);
    const studies::ReportResult r = studies::WriteReport(*dir, *opt);
    std::cout << "wrote " << r.html.string() << " (" << r.runs << (r.runs == 1 ? " run, " : " runs, ")
              << r.figures.size() << " figures in " << (r.html.parent_path() / "figures").string() << ")\n";
    for (const auto& h : r.highlighted) std::cout << "  in colour: " << h << "\n";
    for (const auto& n : r.notes) std::cout << "  not shown: " << n << "\n";
  });
}

}  // namespace hrsg::apps
