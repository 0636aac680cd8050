// hrsg report DIR: DIR/report.html and DIR/figures/*.svg of a run, a comparison or a seed sweep.
#include <iostream>

#include "apps/commands.h"
#include "studies/report.h"

namespace hrsg::apps {

void RegisterReport(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto opt = std::make_shared<studies::ReportOptions>();
  auto* cmd = app.add_subcommand("report", "Write DIR/report.html (figures, KPI table) of a run, comparison or seed-sweep folder");
  cmd->add_option("dir", *dir, "A run folder (kpis.json), a comparison folder (summary.json) or a seed sweep's folder (sweep.json)")->required();
  cmd->add_option("--max-points", opt->max_points_per_trace, "Points drawn per trace at most (>= 100)")
      ->capture_default_str();
  cmd->add_option("--gnuplot", opt->gnuplot, "gnuplot program (name on PATH or path)")->capture_default_str();
  cmd->callback([dir, opt] {
    const studies::ReportResult r = studies::WriteReport(*dir, *opt);
    std::cout << "wrote " << r.html.string() << " (" << r.runs << (r.runs == 1 ? " run, " : " runs, ")
              << r.figures.size() << " figures in " << (r.html.parent_path() / "figures").string() << ")\n";
    for (const auto& n : r.notes) std::cout << "  not shown: " << n << "\n";
  });
}

}  // namespace hrsg::apps
