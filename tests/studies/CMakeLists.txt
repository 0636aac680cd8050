# Tests of studies/ (one executable per source unit).
hrsg_add_test(report_test SOURCES report_test.cc LIBS hrsg::test_support hrsg::studies hrsg::scenarios LABELS unit)
hrsg_add_test(compare_test SOURCES compare_test.cc LIBS hrsg::test_support hrsg::studies hrsg::scenarios LABELS unit)
hrsg_add_test(fdi_eval_test SOURCES fdi_eval_test.cc LIBS hrsg::test_support hrsg::studies nlohmann_json::nlohmann_json
  LABELS integration)
hrsg_add_test(campaign_test SOURCES campaign_test.cc LIBS hrsg::studies hrsg::tuners hrsg::scenarios LABELS integration)
hrsg_add_test(sweep_test SOURCES sweep_test.cc LIBS hrsg::test_support hrsg::studies hrsg::scenarios nlohmann_json::nlohmann_json LABELS unit)
hrsg_add_test(sweep_report_test SOURCES sweep_report_test.cc LIBS hrsg::test_support hrsg::studies LABELS unit)
# Issue 19: hrsg tune-pi, the tuned fixed PI and its registry entry; the slow
# one re-runs the shipped tuning on scenarios/training/ (~1 min).
hrsg_add_test(pi_tuning_test SOURCES pi_tuning_test.cc LIBS hrsg::test_support hrsg::studies hrsg::tuners hrsg::scenarios LABELS unit)
hrsg_add_test(pi_tuning_slow_test SOURCES pi_tuning_slow_test.cc LIBS hrsg::studies LABELS slow)

# `heavy`: tests that take 20 s or more each under ASan + UBSan (5-17 times
# their Release time) and assert numbers, bytes or figures of whole runs; the
# sanitized pass leaves them out (scripts/test.sh), the Release pass runs them,
# and the code they drive runs under the sanitizers in shorter tests of the
# same pass (docs/testing.md, "Labels and what CI runs").
hrsg_label_tests(fdi_eval_test LABEL heavy TESTS FdiEval.FaultFreeStretchIsQuietAndFilesAreWritten
  FdiEval.SeedsPerCellAreSeparateRunsSummedUpPerCell)
hrsg_label_tests(report_test LABEL heavy TESTS ReportTest.ComparisonOfThePaperScenarioHasEveryFigureDrawn)
hrsg_label_tests(compare_test LABEL heavy TESTS ComparePolicies.EqualsSeparateRunsByteForByte
  ComparePolicies.TwoComparisonsGiveTheSameBytes)
hrsg_label_tests(sweep_test LABEL heavy TESTS SeedSweep.EqualsSeparateRunsWithTheSeedSetAndWritesEverySummary)
# tune-pi's optimiser from two starts (24 s in Release, minutes under the
# sanitizers); its code paths run in the other PiTuning tests.
hrsg_label_tests(pi_tuning_test LABEL heavy TESTS PiTuning.TwoStartsReachOneOptimumThatBeatsSimc)
# A soak day's figures against its own run (32 s under the sanitizers); the
# soak's code runs there in SoakFalseAlarm's short day.
hrsg_label_tests(campaign_test LABEL heavy TESTS Soak.ADaysFiguresAreThoseOfItsOwnRunAndTheReportIsWritten)
# Issue 22 item 1: the progress reporter on an injected clock, the cell files.
hrsg_add_test(progress_test SOURCES progress_test.cc LIBS hrsg::test_support hrsg::studies LABELS unit)
hrsg_add_test(cell_files_test SOURCES cell_files_test.cc LIBS hrsg::test_support hrsg::studies nlohmann_json::nlohmann_json
  LABELS unit)
# Issue 24 item 7: the false-alarm study's statistics and the soak's false_alarm object.
hrsg_add_test(false_alarm_test SOURCES false_alarm_test.cc LIBS hrsg::test_support hrsg::studies hrsg::plant
  nlohmann_json::nlohmann_json LABELS unit)
# Issue 24 items 2-3: the cell records the summaries are built from and the
# one-process path of studies/distributed.h (longest first, commits, resume).
hrsg_add_test(mpi_cells_test SOURCES mpi_cells_test.cc LIBS hrsg::test_support hrsg::studies hrsg::scenarios LABELS unit)
