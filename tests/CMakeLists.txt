include(GoogleTest)
# Tests mirror the source folders; each folder lists its own executables.
add_subdirectory(plant)
add_subdirectory(estimators)
add_subdirectory(tuners)
add_subdirectory(scenarios)
add_subdirectory(supervisor)
add_subdirectory(integration)
add_subdirectory(fuzz)
