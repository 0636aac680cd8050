cmake_minimum_required(VERSION 3.25)
project(hrsg_ftc VERSION 0.1.0 LANGUAGES CXX)

# hrsg-ftc: fault-tolerant supervisory control of HRSG steam temperature.
# One library per component folder (docs/architecture.md); dependencies run
# one way, each target linking only the ones below it:
#   scenarios  <-  plant  <-  {estimators, tuners}  <-  supervisor  <-  studies  <-  apps
# (estimators and tuners do not know each other; the supervisor joins them).
# formats (the text rules of every output file: numbers, non-finite values,
# CSV and JSON quoting, event evidence) sits beside scenarios at the bottom
# and knows no other component.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(HRSG_BUILD_TESTS "Build the GoogleTest suite" ON)
option(HRSG_BUILD_BENCH "Build the Google Benchmark executables" ON)
option(HRSG_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
set(HRSG_SKIP_TEST_LABELS "" CACHE STRING
    "Test executables with one of these labels (a list, e.g. slow;external) are not built")

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SUNDIALS 6.4 REQUIRED)
find_package(NLopt REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(OpenSSL REQUIRED)  # libcrypto's EVP SHA-256: the run manifest's hashes (supervisor/manifest.cc)

include(cmake/HrsgHelpers.cmake)

add_subdirectory(formats)
add_subdirectory(scenarios)
add_subdirectory(plant)
add_subdirectory(estimators)
add_subdirectory(tuners)
add_subdirectory(supervisor)
add_subdirectory(live)     # the live unit over Modbus TCP (libmodbus), read-only: docs/live.md
add_subdirectory(studies)
add_subdirectory(apps)

# cmake --install: the hrsg binary to bin/, the shipped data a run reads
# (data/: the calibrated reduced model, the LSTM model, the tuned PI gains)
# and the scenarios to share/hrsg-ftc, where the installed binary finds them
# (<bin>/../share/hrsg-ftc, supervisor/data_dir.h; docs/cli.md "Install").
include(GNUInstallDirs)
install(TARGETS hrsg RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/hrsg-ftc/data)  # all of it: the manifest hashes every file
install(DIRECTORY scenarios/ DESTINATION ${CMAKE_INSTALL_DATADIR}/hrsg-ftc/scenarios
        FILES_MATCHING PATTERN "*.toml")

if(HRSG_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(HRSG_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
