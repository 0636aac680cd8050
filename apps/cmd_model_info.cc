// hrsg model-info: the reduced plant's nominal points and the SIMC baseline,
// as the code computes them (the numbers quoted in docs/model.md).
#include <cstdio>

#include "apps/commands.h"
#include "plant/reduced_plant.h"
#include "tuners/baseline_pi.h"

namespace hrsg::apps {

void RegisterModelInfo(CLI::App& app) {
  auto* cmd = app.add_subcommand("model-info", "Print the reduced plant's nominal points and the SIMC baseline");
  SetExample(cmd, "hrsg model-info");
  cmd->callback([] {
    plant::ReducedPlant p;
    const auto& mp = p.model().params();
    std::printf("Reduced plant: steady states on setpoint 515 C (spray water %.0f C)\n", mp.t_spray_c);
    std::printf("%8s %10s %10s %10s %10s %12s\n", "T_gt_C", "m_s_kg_s", "T_in_C", "x2_C", "y_C", "spray_kg_s");
    for (double tgt : {530.0, 545.0, 560.0, 580.0})
      for (double ms : {58.0, 65.0, 72.0}) {
        const double u = p.InitializeSteady(0.0, {tgt, ms, 0.0}, 515.0);
        const auto o = p.Outputs();
        std::printf("%8.1f %10.1f %10.2f %10.2f %10.2f %12.4f\n", tgt, ms, o.t_in_c, o.x2_c, o.y_c, u);
      }
    const auto r = tuners::DeriveSimcBaseline();
    std::printf("\nValve step +0.1 kg/s at the nominal point, seen through a 5 s thermocouple, FOPDT fit:\n");
    std::printf("  gain %.4f C per kg/s, time constant %.2f s, dead time %.2f s, rms fit error %.4f C\n",
                r.fit.gain_c_per_kg_s, r.fit.tau_s, r.fit.dead_time_s, r.fit.rms_error_c);
    std::printf("SIMC (tau_c = theta = %.2f s): kp %.5g kg/s/C, ki %.5g kg/s/(C s), Ti %.2f s; kff %.5g kg/s/C\n",
                r.tau_c_s, r.gains.kp, r.gains.ki, r.gains.kp / r.gains.ki, r.gains.kff);
    const auto b = tuners::BaselinePiGains();
    std::printf("Shipped baseline (fixed:pi): kp %.5g, ki %.5g, kff %.5g\n", b.kp, b.ki, b.kff);
  });
}

}  // namespace hrsg::apps
