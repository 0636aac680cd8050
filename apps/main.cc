// hrsg: the command line of hrsg-ftc. A thin layer: parse, call the library.
#include <iostream>
#include <string>

#include "apps/cli.h"
#include "apps/commands.h"
#include "studies/distributed.h"

namespace {

/// Under mpirun only the studies share their cells over the ranks
/// (studies/distributed.h). Any other command would run once per rank, each
/// writing the same --out (and serve binding its port N times): refused
/// before anything runs; rank 0 says why and aborts the job (exit 2).
int RefuseUnsharedCommandUnderMpi(int argc, char** argv) {
  if (hrsg::studies::World().size < 2 || argc < 2 || argv[1][0] == '-') return 0;
  const std::string command = argv[1];
  for (const char* study : {"compare", "fdi-eval", "campaign", "soak"})
    if (command == study) return 0;
  if (!hrsg::studies::IsRootRank()) {
    hrsg::studies::FinalizeMpi();  // waits there until rank 0 has said why and aborted the job
    return 2;
  }
  std::cerr << "hrsg " << command << ": runs in one process; under mpirun only compare, fdi-eval, campaign and "
            << "soak share their cells over the ranks (docs/studies.md)\n";
  hrsg::studies::AbortMpi(2);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  // MPI only when started by mpirun or srun (studies/distributed.h); a
  // study's worker ranks end inside it, rank 0 and a lone process return here.
  hrsg::studies::InitMpi(&argc, &argv);
  CLI::App app{"hrsg: fault-tolerant supervisory control of HRSG steam temperature"};
  app.require_subcommand(1);
  app.set_version_flag("--version", hrsg::apps::VersionText(), "Print the version and the source commit, then exit");
  hrsg::apps::SetExample(&app, "hrsg run scenarios/paper_load_ramp_leak.toml --policy transient:pinn+lstm --out out/run");
  hrsg::apps::RegisterRun(app);
  hrsg::apps::RegisterReplay(app);
  hrsg::apps::RegisterShadow(app);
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
  hrsg::apps::RegisterServe(app);
  if (const int refused = RefuseUnsharedCommandUnderMpi(argc, argv); refused != 0) return refused;
  const int status = hrsg::apps::RunCommandLine(app, argc, argv);
  // A failed command on one rank must not leave the others waiting for it.
  if (status != 0) hrsg::studies::AbortMpi(status);
  hrsg::studies::FinalizeMpi();
  return status;
}
