# Tests of integration/ (one executable per source unit).
# The CLI tests run the real `hrsg` executable.
hrsg_add_test(run_test SOURCES run_test.cc RUNS_CLI
  LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios nlohmann_json::nlohmann_json LABELS integration)
# The report in a real headless browser (Debian's chromium; fails if it is missing).
# One label per test program: gtest_discover_tests flattens a list of labels
# into separate properties. `external`: the subject is another process (the
# browser here, kill -9 below); scripts/test.sh leaves it out under sanitizers.
find_package(PNG REQUIRED)
hrsg_add_test(report_browser_test SOURCES report_browser_test.cc RUNS_CLI LIBS hrsg::test_support PNG::PNG
  LABELS external DEFINITIONS HRSG_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")
# About 100 s (22 policies on the paper scenario): started first (hrsg_test_cost).
hrsg_test_cost(report_browser_test COST 120 TESTS ReportBrowser.ChromiumRendersEveryFigureOfThePaperComparison)

hrsg_add_test(estimator_quiet_test SOURCES estimator_quiet_test.cc LIBS hrsg::supervisor LABELS integration)
hrsg_add_test(sensor_fault_test SOURCES sensor_fault_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios hrsg::plant hrsg::estimators LABELS integration)

# T31: `hrsg run` killed with SIGKILL at seeded random instants (docs/logging.md).
hrsg_add_test(crash_test SOURCES crash_test.cc RUNS_CLI
  LIBS hrsg::test_support hrsg::supervisor nlohmann_json::nlohmann_json LABELS external)

# T38: IEEE exception flags (FE_INVALID, FE_DIVBYZERO, FE_OVERFLOW) over whole
# closed-loop runs, with sensor and tuner faults, and one run with the traps on.
# Labelled slow (42 runs, ~30 s): the sanitized pass's UBSan float-divide-by-zero
# covers part of it there.
hrsg_add_test(fe_trap_test SOURCES fe_trap_test.cc LIBS hrsg::studies hrsg::scenarios LABELS slow)

# Issue 7's targets on the shipped scenarios and over 8 seeds (178 closed-loop runs with the 22 policies of
# issue 19, ~4 min on the shared machine; slow).
hrsg_add_test(supervisor_targets_test SOURCES supervisor_targets_test.cc LIBS hrsg::studies hrsg::scenarios LABELS slow)

# T26: detection delay against leak size, 4 sizes x 20 seeds + 4 noise-free runs of 2400 steps (~14 s; slow).
hrsg_add_test(detection_delay_test SOURCES detection_delay_test.cc LIBS hrsg::studies hrsg::estimators LABELS slow)

# T29: the residual-noise monitor in closed loop (the 24 h fault-free day and 3 paper runs, ~15 s; slow).
hrsg_add_test(noise_monitor_test SOURCES noise_monitor_test.cc LIBS hrsg::studies hrsg::scenarios LABELS slow)

# T20, T21: back-calculation against the naive-PI baseline in closed loop (6 runs of 3600 steps).
hrsg_add_test(windup_test SOURCES windup_test.cc
  LIBS hrsg::supervisor hrsg::scenarios hrsg::plant nlohmann_json::nlohmann_json LABELS integration)

# R3's substitute for y in closed loop: y lost through the ramp and leak (18 runs of 3000-5000 steps, 3 replays).
hrsg_add_test(substitute_test SOURCES substitute_test.cc
  LIBS hrsg::supervisor hrsg::scenarios hrsg::plant hrsg::estimators LABELS integration)
# Issue 20's targets across the operating envelope over seeds 1-3 (222 closed-loop runs with the 17
# arbitrating policies and fixed:pi of issue 19, ~8 min on the shared machine; slow).
hrsg_add_test(envelope_targets_test SOURCES envelope_targets_test.cc LIBS hrsg::studies hrsg::scenarios LABELS slow)
# Issue 19: the shipped LSTM has learned and schedules its gains with the operating point (3 closed-loop runs, ~5 s).
hrsg_add_test(lstm_schedule_test SOURCES lstm_schedule_test.cc LIBS hrsg::supervisor hrsg::scenarios hrsg::tuners nlohmann_json::nlohmann_json
  LABELS integration)
# Issue 19: the comparison out of sample over seeds 1-3 (72 closed-loop runs, ~45 s; slow).
hrsg_add_test(comparison_test SOURCES comparison_test.cc LIBS hrsg::studies hrsg::scenarios LABELS slow)
# Golden traces (tests/data/golden/README.md): 4 short RunScenario runs whose events.csv and a
# decimated timeseries.csv must match the committed files; HRSG_UPDATE_GOLDEN=1 rewrites them.
hrsg_add_test(golden_trace_test SOURCES golden_trace_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios LABELS integration)

# `heavy`: tests that take 20 s or more each under ASan + UBSan (5-17 times
# their Release time) and assert numbers, bytes or figures of whole runs; the
# sanitized pass leaves them out (scripts/test.sh), the Release pass runs them,
# and the code they drive runs under the sanitizers in shorter tests of the
# same pass (docs/testing.md, "Labels and what CI runs").
hrsg_label_tests(lstm_schedule_test LABEL heavy TESTS ShippedLstm.GainsFollowTheOperatingPoint)
hrsg_label_tests(windup_test LABEL heavy TESTS Windup.TheBaselineIsRecordedInTheRunFilesAndRerunsAsItself)
hrsg_label_tests(estimator_quiet_test LABEL heavy TESTS EstimatorInTheLoop.NoFalseAlarmWhenThePolicySlamsTheValve)
hrsg_label_tests(substitute_test LABEL heavy TESTS SubstituteForY.ItsErrorOverItsLongestUseOnTheShippedScenarios
  SubstituteForY.AReplayThroughTheOperatorLevelUnderALearningPolicyReproducesTheLiveRun
  SubstituteForY.AtTheEdgesOfItsEnvelopeItHoldsAndBeyondThemItWouldNot)
hrsg_label_tests(sensor_fault_test LABEL heavy TESTS SensorFaultT06.SlowDriftSizesTheLimitation)
hrsg_label_tests(run_test LABEL heavy TESTS RunFolders.LstmPipelineRefusesAModelThatHasNotLearned
  RunFolders.TwoRunsAreByteIdentical)
