include(GoogleTest)
# What the tests share (tests/support, hrsg::test_support; docs/testing.md).
add_subdirectory(support)
# Tests mirror the source folders; each folder lists its own executables.
add_subdirectory(formats)
add_subdirectory(plant)
add_subdirectory(estimators)
add_subdirectory(tuners)
add_subdirectory(scenarios)
add_subdirectory(supervisor)
add_subdirectory(live)
add_subdirectory(studies)
add_subdirectory(integration)
add_subdirectory(apps)
add_subdirectory(fuzz)

# Every test named by hrsg_label_tests exists and carries its label: CTest
# itself ignores a name that is no test (cmake/HrsgHelpers.cmake).
get_property(labelled GLOBAL PROPERTY HRSG_LABELLED_TESTS)
string(REPLACE ";" "|" labelled "${labelled}")
add_test(NAME labels_name_real_tests
  COMMAND ${CMAKE_COMMAND} "-DCTEST=${CMAKE_CTEST_COMMAND}" "-DBUILD=${CMAKE_BINARY_DIR}" "-DLABELLED=${labelled}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_labels.cmake)
set_tests_properties(labels_name_real_tests PROPERTIES LABELS unit)
