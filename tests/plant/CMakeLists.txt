# Tests of plant/ (one executable per source unit).
hrsg_add_test(iapws97_test SOURCES iapws97_test.cc LIBS hrsg::test_support hrsg::plant)
hrsg_add_test(reduced_model_test SOURCES reduced_model_test.cc LIBS hrsg::plant LABELS unit)
hrsg_add_test(reduced_plant_test SOURCES reduced_plant_test.cc LIBS hrsg::plant LABELS unit)
hrsg_add_test(truth_plant_test SOURCES truth_plant_test.cc LIBS hrsg::plant)
hrsg_add_test(calibration_test SOURCES calibration_test.cc LIBS hrsg::plant)
hrsg_add_test(model_file_test SOURCES model_file_test.cc LIBS hrsg::plant)
hrsg_add_test(csv_table_test SOURCES csv_table_test.cc LIBS hrsg::plant LABELS unit)
