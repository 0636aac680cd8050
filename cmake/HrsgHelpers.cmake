# Shared build settings for every hrsg target.

# Warnings on, clean: -Werror in CI keeps them clean.
add_library(hrsg_warnings INTERFACE)
target_compile_options(hrsg_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
  -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual -Wnull-dereference)
if(DEFINED ENV{CI} OR HRSG_WERROR)
  target_compile_options(hrsg_warnings INTERFACE -Werror)
endif()

# No -ffast-math anywhere: the replay hash must be reproducible bit for bit, and
# FMA contraction is disabled so that two builds of one source agree.
add_library(hrsg_options INTERFACE)
target_compile_options(hrsg_options INTERFACE -ffp-contract=off)
# HRSG_SANITIZE: AddressSanitizer (with LeakSanitizer) and UndefinedBehavior-
# Sanitizer, plus the floating-point checks T38 asks for, every report fatal
# (-fno-sanitize-recover). scripts/test.sh runs the whole suite so in build-asan.
if(HRSG_SANITIZE)
  include(CheckCXXSourceCompiles)
  set(_hrsg_fp_checks float-divide-by-zero)
  set(CMAKE_REQUIRED_FLAGS "-fsanitize=float-cast-overflow")
  set(CMAKE_REQUIRED_LINK_OPTIONS "-fsanitize=float-cast-overflow")
  check_cxx_source_compiles("int main(int c, char**) { return static_cast<int>(c * 0.5); }"
    HRSG_HAVE_FLOAT_CAST_OVERFLOW)
  unset(CMAKE_REQUIRED_FLAGS)
  unset(CMAKE_REQUIRED_LINK_OPTIONS)
  if(HRSG_HAVE_FLOAT_CAST_OVERFLOW)
    list(APPEND _hrsg_fp_checks float-cast-overflow)
  endif()
  list(JOIN _hrsg_fp_checks "," _hrsg_fp_checks)
  target_compile_options(hrsg_options INTERFACE -fsanitize=address,undefined
    -fsanitize=${_hrsg_fp_checks} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(hrsg_options INTERFACE -fsanitize=address,undefined -fsanitize=${_hrsg_fp_checks})
  target_compile_definitions(hrsg_options INTERFACE HRSG_SANITIZED=1)
endif()

# HRSG_FUZZ (clang only, build-fuzz via scripts/fuzz.sh): every library is
# instrumented for libFuzzer's coverage feedback and built with ASan + UBSan;
# tests/fuzz links its targets with -fsanitize=fuzzer.
option(HRSG_FUZZ "Build the libFuzzer targets of tests/fuzz (clang)" OFF)
if(HRSG_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "HRSG_FUZZ needs clang (configure with -DCMAKE_CXX_COMPILER=clang++)")
  endif()
  target_compile_options(hrsg_options INTERFACE -fsanitize=fuzzer-no-link,address,undefined
    -fno-omit-frame-pointer -fno-sanitize-recover=all -g)
  target_link_options(hrsg_options INTERFACE -fsanitize=address,undefined)
endif()

# hrsg_add_library(NAME SOURCES... ) -> target hrsg_NAME, alias hrsg::NAME,
# includes rooted at the repository (#include "plant/reduced_model.h").
function(hrsg_add_library name)
  add_library(hrsg_${name} ${ARGN})
  add_library(hrsg::${name} ALIAS hrsg_${name})
  target_include_directories(hrsg_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_features(hrsg_${name} PUBLIC cxx_std_20)
  target_link_libraries(hrsg_${name} PRIVATE hrsg_warnings PUBLIC hrsg_options)
endfunction()

# hrsg_add_test(NAME SOURCES... LIBS libs...) -> a GoogleTest executable whose
# tests are registered one by one with CTest. Tests find data through
# HRSG_SOURCE_DIR, never the working directory.
# An executable with a label in HRSG_SKIP_TEST_LABELS is not built at all
# (the sanitized build of scripts/test.sh does not run `slow` or `external`
# tests, so it does not compile them either).
# RUNS_CLI: the test runs the real `hrsg` (built first; its path is
# HRSG_CLI_PATH); DEFINITIONS: more compile definitions of the test.
function(hrsg_add_test name)
  cmake_parse_arguments(T "RUNS_CLI" "" "SOURCES;LIBS;LABELS;DEFINITIONS" ${ARGN})
  foreach(label IN LISTS T_LABELS)
    if(label IN_LIST HRSG_SKIP_TEST_LABELS)
      return()
    endif()
  endforeach()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main hrsg_warnings)
  if(HRSG_SANITIZE)
    # The tests' own code at -O0 under the sanitizers (the libraries stay at
    # the build type's -O1): GCC instruments GoogleTest's macros heavily, and
    # the test executables took 1085 of the sanitized build's 1822 CPU
    # seconds at -O1; what they run is the libraries' code.
    target_compile_options(${name} PRIVATE -O0)
  endif()
  target_compile_definitions(${name} PRIVATE HRSG_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ${T_DEFINITIONS})
  if(T_RUNS_CLI)
    target_compile_definitions(${name} PRIVATE HRSG_CLI_PATH="$<TARGET_FILE:hrsg>")
    add_dependencies(${name} hrsg)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${T_LABELS}")
  set_property(TARGET ${name} PROPERTY HRSG_TEST_LABELS "${T_LABELS}")
endfunction()

# hrsg_label_tests(EXECUTABLE LABEL label TESTS Suite.Name...) adds `label` to
# the named tests of an executable of hrsg_add_test (its other tests keep the
# executable's labels). gtest_discover_tests registers the tests only when
# CTest reads the discovered list, so the labels are set by a script CTest
# includes after that list. CTest ignores a name that is not a test, so every
# name is also recorded in the global property HRSG_LABELLED_TESTS, which the
# test `labels_name_real_tests` (tests/CMakeLists.txt) compares with what
# `ctest -N -L LABEL` lists: a renamed test cannot lose its label quietly.
function(hrsg_label_tests name)
  cmake_parse_arguments(T "" "LABEL" "TESTS" ${ARGN})
  if(NOT TARGET ${name})
    return()  # left out by HRSG_SKIP_TEST_LABELS
  endif()
  get_property(base TARGET ${name} PROPERTY HRSG_TEST_LABELS)
  set(labels ${base} ${T_LABEL})
  set(script "${CMAKE_CURRENT_BINARY_DIR}/${name}_labels_${T_LABEL}.cmake")
  set(text "")
  foreach(t IN LISTS T_TESTS)
    string(APPEND text "set_tests_properties([=[${t}]=] PROPERTIES LABELS [=[${labels}]=])\n")
  endforeach()
  file(WRITE "${script}" "${text}")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${script}")
  foreach(t IN LISTS T_TESTS)
    set_property(GLOBAL APPEND PROPERTY HRSG_LABELLED_TESTS "${T_LABEL}=${t}")
  endforeach()
endfunction()

# hrsg_test_cost(EXECUTABLE COST seconds TESTS Suite.Name...) gives the named
# tests of an executable CTest's COST, so that a parallel `ctest -j` starts
# them first: CTest orders by the costs of its last run, and a fresh clone
# (CI) has none, so a minutes-long test numbered last would otherwise run
# alone at the end of the pass. Set the same way as hrsg_label_tests.
function(hrsg_test_cost name)
  cmake_parse_arguments(T "" "COST" "TESTS" ${ARGN})
  if(NOT TARGET ${name})
    return()  # left out by HRSG_SKIP_TEST_LABELS
  endif()
  set(script "${CMAKE_CURRENT_BINARY_DIR}/${name}_cost.cmake")
  set(text "")
  foreach(t IN LISTS T_TESTS)
    string(APPEND text "set_tests_properties([=[${t}]=] PROPERTIES COST ${T_COST})\n")
  endforeach()
  file(WRITE "${script}" "${text}")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${script}")
endfunction()
