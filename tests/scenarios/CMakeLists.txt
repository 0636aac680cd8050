# Tests of scenarios/ (one executable per source unit).
hrsg_add_test(scenario_test SOURCES scenario_test.cc LIBS hrsg::scenarios LABELS unit)
hrsg_add_test(sensor_fault_scenario_test SOURCES sensor_fault_scenario_test.cc LIBS hrsg::scenarios LABELS unit)
