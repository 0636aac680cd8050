# Tests of estimators/ (one executable per source unit).
hrsg_add_test(cusum_test SOURCES cusum_test.cc LIBS hrsg::estimators)
hrsg_add_test(residual_test SOURCES residual_test.cc
  LIBS hrsg::test_support hrsg::estimators hrsg::tuners hrsg::scenarios)
hrsg_add_test(leak_estimator_test SOURCES leak_estimator_test.cc
  LIBS hrsg::test_support hrsg::estimators hrsg::tuners hrsg::scenarios)
hrsg_add_test(leak_estimator_slow_test SOURCES leak_estimator_slow_test.cc
  LIBS hrsg::test_support hrsg::estimators hrsg::tuners hrsg::scenarios LABELS slow)
hrsg_add_test(truth_plant_estimator_test SOURCES truth_plant_test.cc
  LIBS hrsg::test_support hrsg::estimators hrsg::tuners hrsg::scenarios)
hrsg_add_test(input_quality_test SOURCES input_quality_test.cc LIBS hrsg::estimators LABELS unit)
hrsg_add_test(outlet_substitute_test SOURCES outlet_substitute_test.cc LIBS hrsg::estimators LABELS unit)
hrsg_add_test(fallback_parameters_test SOURCES fallback_parameters_test.cc LIBS hrsg::test_support hrsg::estimators LABELS unit)
hrsg_add_test(variance_monitor_test SOURCES variance_monitor_test.cc LIBS hrsg::estimators LABELS unit)
