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
function(hrsg_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main hrsg_warnings)
  target_compile_definitions(${name} PRIVATE HRSG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${T_LABELS}")
endfunction()
