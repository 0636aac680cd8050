# Tests of studies/ (one executable per source unit).
hrsg_add_test(report_test SOURCES report_test.cc LIBS hrsg::test_support hrsg::studies hrsg::scenarios LABELS unit)
hrsg_add_test(compare_test SOURCES compare_test.cc LIBS hrsg::test_support hrsg::studies hrsg::scenarios LABELS unit)
hrsg_add_test(fdi_eval_test SOURCES fdi_eval_test.cc LIBS hrsg::test_support hrsg::studies nlohmann_json::nlohmann_json)
hrsg_add_test(campaign_test SOURCES campaign_test.cc LIBS hrsg::studies hrsg::tuners hrsg::scenarios LABELS integration)
hrsg_add_test(sweep_test SOURCES sweep_test.cc LIBS hrsg::test_support hrsg::studies hrsg::scenarios nlohmann_json::nlohmann_json LABELS unit)
hrsg_add_test(sweep_report_test SOURCES sweep_report_test.cc LIBS hrsg::test_support hrsg::studies LABELS unit)
# Issue 19: hrsg tune-pi, the tuned fixed PI and its registry entry; the slow
# one re-runs the shipped tuning on scenarios/training/ (~1 min).
hrsg_add_test(pi_tuning_test SOURCES pi_tuning_test.cc LIBS hrsg::test_support hrsg::studies hrsg::tuners hrsg::scenarios LABELS unit)
hrsg_add_test(pi_tuning_slow_test SOURCES pi_tuning_slow_test.cc LIBS hrsg::studies LABELS slow)
