// hrsg: the command line of hrsg-ftc. A thin layer: parse, call the library.
#include <iostream>

#include "apps/commands.h"

int main(int argc, char** argv) {
  CLI::App app{"hrsg: fault-tolerant supervisory control of HRSG steam temperature"};
  app.require_subcommand(1);
  hrsg::apps::RegisterRun(app);
  hrsg::apps::RegisterReplay(app);
  hrsg::apps::RegisterCalibrate(app);
  hrsg::apps::RegisterCompare(app);
  hrsg::apps::RegisterModelInfo(app);
  hrsg::apps::RegisterLstm(app);
  hrsg::apps::RegisterPolicies(app);
  hrsg::apps::RegisterReport(app);
  hrsg::apps::RegisterFdi(app);
  hrsg::apps::RegisterRerun(app);
  hrsg::apps::RegisterLogCheck(app);
  hrsg::apps::RegisterCampaign(app);
  hrsg::apps::RegisterTunePi(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::cerr << "hrsg: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
