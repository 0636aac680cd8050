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
add_subdirectory(studies)
add_subdirectory(integration)
add_subdirectory(fuzz)
