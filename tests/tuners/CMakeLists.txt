# Tests of tuners/ (one executable per source unit).
hrsg_add_test(lstm_network_test SOURCES lstm_network_test.cc LIBS hrsg::test_support hrsg::tuners nlohmann_json::nlohmann_json)
hrsg_add_test(control_law_test SOURCES control_law_test.cc LIBS hrsg::test_support hrsg::tuners hrsg::plant LABELS unit)
hrsg_add_test(baseline_pi_test SOURCES baseline_pi_test.cc LIBS hrsg::test_support hrsg::tuners hrsg::plant LABELS unit)
hrsg_add_test(mlp_test SOURCES mlp_test.cc LIBS hrsg::tuners nlohmann_json::nlohmann_json LABELS unit)
hrsg_add_test(pinn_tuner_test SOURCES pinn_tuner_test.cc LIBS hrsg::test_support hrsg::tuners hrsg::plant LABELS unit)
hrsg_add_test(lstm_tuner_test SOURCES lstm_tuner_test.cc LIBS hrsg::tuners LABELS unit)
hrsg_add_test(tuner_test SOURCES tuner_test.cc LIBS hrsg::tuners LABELS unit)
hrsg_add_test(loop_stability_test SOURCES loop_stability_test.cc LIBS hrsg::test_support hrsg::tuners hrsg::plant LABELS unit)
# The contract of tuners/tuner.h over every registered tuner (supervisor/tuner_registry.h), parameterised by tuner id.
hrsg_add_test(tuner_contract_test SOURCES tuner_contract_test.cc
  LIBS hrsg::test_support hrsg::supervisor hrsg::tuners LABELS unit)

# `heavy`: tests that take 20 s or more each under ASan + UBSan (5-17 times
# their Release time) and assert numbers, bytes or figures of whole runs; the
# sanitized pass leaves them out (scripts/test.sh), the Release pass runs them,
# and the code they drive runs under the sanitizers in shorter tests of the
# same pass (docs/testing.md, "Labels and what CI runs").
hrsg_label_tests(lstm_tuner_test LABEL heavy TESTS LstmDataset.TargetsAreMarginKeepingOptimaAndDoNotDependOnThreads)
