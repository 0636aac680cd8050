# Tests of supervisor/ (one executable per source unit).
hrsg_add_test(kpis_test SOURCES kpis_test.cc LIBS hrsg::supervisor LABELS unit)
hrsg_add_test(run_log_test SOURCES run_log_test.cc LIBS hrsg::test_support hrsg::supervisor LABELS unit)
hrsg_add_test(supervisor_test SOURCES supervisor_test.cc LIBS hrsg::supervisor hrsg::tuners LABELS unit)
hrsg_add_test(policy_test SOURCES policy_test.cc LIBS hrsg::supervisor LABELS unit)
hrsg_add_test(oscillation_monitor_test SOURCES oscillation_monitor_test.cc LIBS hrsg::supervisor hrsg::tuners nlohmann_json::nlohmann_json LABELS unit)
hrsg_add_test(arbitration_test SOURCES arbitration_test.cc LIBS hrsg::test_support hrsg::supervisor hrsg::tuners hrsg::plant hrsg::estimators hrsg::scenarios LABELS unit)
hrsg_add_test(replay_test SOURCES replay_test.cc LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios LABELS unit)
# The reading side of replay: timestamp formats, bad times named, the
# nominal step from the first rows, a 200,000-column header.
hrsg_add_test(replay_input_test SOURCES replay_input_test.cc LIBS hrsg::test_support hrsg::supervisor LABELS unit)
hrsg_add_test(run_log_faults_test SOURCES run_log_faults_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios nlohmann_json::nlohmann_json LABELS unit)
hrsg_add_test(manifest_test SOURCES manifest_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios nlohmann_json::nlohmann_json LABELS unit)
hrsg_add_test(supervisor_faults_test SOURCES supervisor_faults_test.cc
  LIBS hrsg::supervisor hrsg::tuners nlohmann_json::nlohmann_json LABELS unit)
hrsg_add_test(supervisor_property_test SOURCES supervisor_property_test.cc LIBS hrsg::supervisor hrsg::tuners nlohmann_json::nlohmann_json LABELS unit)
hrsg_add_test(supervisor_simplex_test SOURCES supervisor_simplex_test.cc LIBS hrsg::supervisor hrsg::tuners hrsg::plant LABELS unit)
hrsg_add_test(replay_quality_test SOURCES replay_quality_test.cc LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios LABELS integration)
# T37: the non-finite rule of kpis.json, summary.json and the other JSON files.
hrsg_add_test(json_rule_test SOURCES json_rule_test.cc
  LIBS hrsg::supervisor nlohmann_json::nlohmann_json LABELS unit)
# Issue 20: the stability check and the loop monitor across the envelope; the
# truth-plant closed loops make the margin agreement test slow.
hrsg_add_test(supervisor_stability_test SOURCES supervisor_stability_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::tuners hrsg::plant nlohmann_json::nlohmann_json LABELS unit)
# Issue 19: the PINN ablation's shipped policy files and how each variant
# differs from the default (docs/pinn.md, "Ablation: what trains the weights").
hrsg_add_test(pinn_ablation_test SOURCES pinn_ablation_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::tuners hrsg::plant hrsg::scenarios LABELS unit)
# Issue 21: one table per parameter set drives loading, validation and docs/scenarios.md.
hrsg_add_test(parameters_test SOURCES parameters_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::tuners hrsg::scenarios LABELS unit)
# Issue 22 item 5: docs/outputs.md lists every column of timeseries.csv, events.csv, summary.csv, sweep.csv and every key of kpis.json.
hrsg_add_test(outputs_doc_test SOURCES outputs_doc_test.cc LIBS hrsg::test_support hrsg::supervisor hrsg::studies hrsg::scenarios nlohmann_json::nlohmann_json LABELS unit)
# Issue 22 item 7: what a replay means: the recorded run's KPI window, the
# verdict without ground truth, records sampled every 5 s, a detector that
# rejects every sample (a few seconds: two 1500 s runs under fixed:pi).
hrsg_add_test(replay_semantics_test SOURCES replay_semantics_test.cc RUNS_CLI
  LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios nlohmann_json::nlohmann_json LABELS integration)
# Issue 23 item 5: log rotation by size and on request, a rotated set read by
# log-check, a killed rotated run (fork + SIGKILL), write errors, 10,000 rotations.
hrsg_add_test(rotation_test SOURCES rotation_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::scenarios LABELS unit)
# Thousands of files each (5 s in Release): 20 s or more under the sanitizers.
hrsg_label_tests(rotation_test LABEL heavy TESTS
  Rotation.BySizeEachFileReachesTheLimitHoldsAtMostOneRowMoreAndTheSetIsTheUnrotatedFile
  Rotation.TenThousandRotationsLeaveOneOpenFileAndNoGrowingState)
