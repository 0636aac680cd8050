# Tests of integration/ (one executable per source unit).
hrsg_add_test(run_test SOURCES run_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios nlohmann_json::nlohmann_json LABELS integration)
# The CLI tests run the real `hrsg` executable.
target_compile_definitions(run_test PRIVATE HRSG_CLI_PATH="$<TARGET_FILE:hrsg>")
add_dependencies(run_test hrsg)
# The report in a real headless browser (Debian's chromium; fails if it is missing).
# One label per test program: gtest_discover_tests flattens a list of labels
# into separate properties. `external`: the subject is another process (the
# browser here, kill -9 below); scripts/test.sh leaves it out under sanitizers.
find_package(PNG REQUIRED)
hrsg_add_test(report_browser_test SOURCES report_browser_test.cc LIBS hrsg::test_support PNG::PNG LABELS external)
target_compile_definitions(report_browser_test PRIVATE HRSG_CLI_PATH="$<TARGET_FILE:hrsg>"
  HRSG_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")
add_dependencies(report_browser_test hrsg)

hrsg_add_test(estimator_quiet_test SOURCES estimator_quiet_test.cc LIBS hrsg::supervisor LABELS integration)
hrsg_add_test(sensor_fault_test SOURCES sensor_fault_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios hrsg::plant hrsg::estimators LABELS integration)

# T31: `hrsg run` killed with SIGKILL at seeded random instants (docs/logging.md).
hrsg_add_test(crash_test SOURCES crash_test.cc LIBS hrsg::test_support hrsg::supervisor nlohmann_json::nlohmann_json LABELS external)
target_compile_definitions(crash_test PRIVATE HRSG_CLI_PATH="$<TARGET_FILE:hrsg>")
add_dependencies(crash_test hrsg)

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
target_compile_definitions(noise_monitor_test PRIVATE HRSG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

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
hrsg_add_test(lstm_schedule_test SOURCES lstm_schedule_test.cc LIBS hrsg::supervisor hrsg::scenarios hrsg::tuners nlohmann_json::nlohmann_json)
# Issue 19: the comparison out of sample over seeds 1-3 (72 closed-loop runs, ~45 s; slow).
hrsg_add_test(comparison_test SOURCES comparison_test.cc LIBS hrsg::studies hrsg::scenarios LABELS slow)
# Golden traces (tests/data/golden/README.md): 4 short RunScenario runs whose events.csv and a
# decimated timeseries.csv must match the committed files; HRSG_UPDATE_GOLDEN=1 rewrites them.
hrsg_add_test(golden_trace_test SOURCES golden_trace_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios LABELS integration)
