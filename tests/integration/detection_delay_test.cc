// docs/reliability.md T26, detection delay against leak size: step leaks of 0.5,
// 1, 2 and 3 f_design (f_design = 0.05 kg/s, the estimator's design shift)
// at t = 1500 s on the truth plant under the baseline PI, 20 seeds per size
// here (T26 asks 200: `hrsg fdi-eval --seeds-per-cell 200`, docs/estimator.md).
// Pass: no missed detection within 600 s for f >= f_design; the mean delay
// at f_design within +-20 % of the reference delay. The reference is the delay
// of the residual's mean response (the same cell without sensor noise): the
// i.i.d. zero-state ARL1 of the CUSUM design (about 2 s here) leaves out the
// residual's own dynamics (state-variable filter 10 s, thermocouple 5 s, the
// valve), which take most of the delay. Also: median delays fall as the
// leak grows, no false alarm before any onset, and (T27) every run sized
// within max(10 % f, 0.02 kg/s) 300 s after the onset.
#include <gtest/gtest.h>

#include <cstdio>

#include "estimators/leak_estimator.h"
#include "studies/fdi_eval.h"

namespace hrsg::supervisor {
namespace {

using namespace hrsg::studies;  // the study drivers these targets are measured with

TEST(DetectionDelay, T26StepLeaksAreFoundWithinTheReferenceDelayAndNeverMissedFromTheDesignSize) {
  const double f_design = estimators::LeakEstimatorConfigFor("truth").design_shift_kg_s;
  FdiEvalOptions opt;
  opt.sizes_kg_s = {0.5 * f_design, f_design, 2.0 * f_design, 3.0 * f_design};
  opt.onsets = {FdiOnset::kSteady};
  opt.ramps_s = {0.0};
  opt.onset_s = 1500.0;
  opt.seeds_per_cell = 20;
  opt.noise_free_reference = true;
  opt.fault_free_days = 0.0;
  opt.seed = 2600;
  const FdiReport rep = RunFdiEval(opt);
  ASSERT_EQ(rep.cells.size(), 4u);

  std::printf("FIGURE T26 (20 seeds per size, onset 1500 s, steady load, fixed:pi, truth plant)\n");
  std::printf("| f [kg/s] | missed | mean ± sd [s] | q05 | median | q95 | noise-free [s] | i.i.d. ARL1 [s] |\n");
  for (const FdiCell& c : rep.cells) {
    char reference[32] = "-";
    if (c.noise_free_delay_s) std::snprintf(reference, sizeof reference, "%.0f", *c.noise_free_delay_s);
    std::printf("| %.3f | %d/%zu | %.1f ± %.1f | %.1f | %.1f | %.1f | %s | %.1f |\n", c.size_kg_s, c.missed_runs,
                c.runs.size(), c.delay.mean, c.delay.sd, c.delay.q05, c.delay.median, c.delay.q95, reference,
                c.iid_arl1_s);
  }

  for (const FdiCell& c : rep.cells) {
    EXPECT_EQ(c.false_alarms, 0) << c.size_kg_s;
    // T27 on the same runs: every one sized within max(10 %, 0.02 kg/s) 300 s after the onset.
    EXPECT_EQ(c.sizing_ok_runs, static_cast<int>(c.runs.size())) << c.size_kg_s;
    if (c.size_kg_s >= f_design - 1e-12) {
      EXPECT_EQ(c.missed_runs, 0) << c.size_kg_s;
      ASSERT_TRUE(c.noise_free_delay_s) << c.size_kg_s;
    }
  }
  const FdiCell& at_design = rep.cells[1];
  ASSERT_EQ(at_design.delay.n, 20);
  EXPECT_LE(at_design.delay.mean, 1.2 * *at_design.noise_free_delay_s);
  EXPECT_GE(at_design.delay.mean, 0.8 * *at_design.noise_free_delay_s);
  for (size_t i = 1; i < rep.cells.size(); ++i)
    EXPECT_LE(rep.cells[i].delay.median, rep.cells[i - 1].delay.median) << rep.cells[i].size_kg_s;
}

}  // namespace
}  // namespace hrsg::supervisor
