# Tests of apps/ (one executable per source unit): the command-line
# conventions of apps/cli.h, on the real `hrsg` (docs/cli.md).
hrsg_add_test(cli_test SOURCES cli_test.cc RUNS_CLI LIBS hrsg::test_support LABELS integration)
# GCC 12 warns -Wmaybe-uninitialized inside <regex> (std::function moved in
# the NFA) under the sanitizer flags, a false positive of the library headers
# (GCC bug 105562); the test's own code keeps every other warning.
set_source_files_properties(cli_test.cc PROPERTIES COMPILE_OPTIONS -Wno-maybe-uninitialized)
# log-check and rerun on a comparison's folder: every run in it.
hrsg_add_test(study_folders_test SOURCES study_folders_test.cc RUNS_CLI LIBS hrsg::test_support hrsg::supervisor
  LABELS integration)
# Issue 22 item 1: progress on stderr, --quiet, the cell files of a killed campaign.
hrsg_add_test(progress_cli_test SOURCES progress_cli_test.cc RUNS_CLI LIBS hrsg::test_support nlohmann_json::nlohmann_json
  LABELS integration)
# Two fdi-eval runs and two small lstm datasets: 3.6 s in Release, likely over
# 20 s under the sanitizers; the reporter and --quiet run there in the other
# ProgressCli tests (docs/testing.md, "Labels and what CI runs").
hrsg_label_tests(progress_cli_test LABEL heavy
  TESTS ProgressCli.FdiEvalAndTheLstmDatasetReportOnStderrAndQuietSilencesThem)
# Output folders that cannot mislead; calibrate --strict; lstm pipeline's checks before it simulates.
hrsg_add_test(out_folder_test SOURCES out_folder_test.cc RUNS_CLI LIBS hrsg::test_support LABELS integration)
# Model files of the user's own, the data directory and cmake --install
# (issue 22 item 2; docs/cli.md "Model files"); the install test runs its
# installed hrsg on a shipped 3600-step scenario.
hrsg_add_test(model_files_test SOURCES model_files_test.cc RUNS_CLI LIBS hrsg::test_support hrsg::supervisor
  LABELS integration
  DEFINITIONS HRSG_BINARY_DIR="${PROJECT_BINARY_DIR}" HRSG_CMAKE_COMMAND="${CMAKE_COMMAND}")
target_link_libraries(model_files_test PRIVATE nlohmann_json::nlohmann_json)
hrsg_label_tests(model_files_test LABEL heavy TESTS ModelFiles.TheInstalledBinaryRunsAShippedScenarioOnItsShareFolder)
# --column ROLE=NAME of replay, calibrate and lstm predict (apps/column_option).
hrsg_add_test(column_option_test SOURCES column_option_test.cc RUNS_CLI LIBS hrsg::test_support LABELS integration)
# Replay's peak memory from standard input; the 30-day record takes minutes
# of CPU (slow: the sanitized pass leaves it out with -LE slow).
hrsg_add_test(replay_memory_test SOURCES replay_memory_test.cc RUNS_CLI LIBS hrsg::test_support LABELS integration)
hrsg_label_tests(replay_memory_test LABEL slow TESTS ReplayMemory.ThirtyDaysFromStandardInputStayUnderTheBound)
# 220-270 s in Release: started first in a parallel ctest (hrsg_test_cost).
hrsg_test_cost(replay_memory_test COST 300 TESTS ReplayMemory.ThirtyDaysFromStandardInputStayUnderTheBound)
# The RSS tests measure the child's peak RSS, which AddressSanitizer's shadow
# memory swamps: the 2-hour one `external` (the 30-day one is `slow`), so the
# sanitized pass leaves both out.
hrsg_label_tests(replay_memory_test LABEL external TESTS ReplayMemory.TwoHoursFromStandardInputStayUnderTheBound)
# hrsg serve (issue 23 item 6; docs/live.md "hrsg serve"): the served run is
# hrsg run's, a libmodbus client reads its samples in order; a few seconds.
hrsg_add_test(serve_cli_test SOURCES serve_cli_test.cc RUNS_CLI LIBS hrsg::test_support hrsg::live PkgConfig::MODBUS
  LABELS integration)
# Issue 24 items 1-4: studies over MPI under the real mpirun (studies/
# distributed.h): byte identity for N = 1, 2, 3, kill -9 then --resume, a
# worker killed mid-cell. Their subject is other processes (mpirun and its
# ranks; Open MPI's own allocations would swamp LeakSanitizer): `external`.
if(HRSG_MPI)
  hrsg_add_test(mpi_study_test SOURCES mpi_study_test.cc RUNS_CLI LIBS hrsg::test_support nlohmann_json::nlohmann_json
    LABELS external)
endif()

# hrsg shadow against the pymodbus test server (issue 23): the replay's
# decisions, zero writes, and each plant-network fault (seconds each; the
# killed-server run takes about 8 s of wall time).
hrsg_add_test(shadow_cli_test SOURCES shadow_cli_test.cc RUNS_CLI LIBS hrsg::test_support nlohmann_json::nlohmann_json
  LABELS integration)
