# Fuzz targets (reliability tests T10, T11): LLVMFuzzerTestOneInput for the
# scenario loader, the CSV reader and the model-file loader.
#  - HRSG_FUZZ=ON (clang, build-fuzz, scripts/fuzz.sh): real libFuzzer binaries
#    with ASan + UBSan, run for a given time over corpus/<target>/.
#  - otherwise (GCC, the normal build): the same targets linked with a plain
#    driver main that replays corpus/<target>/ once, as a CTest test, so the
#    targets always compile and every seed (and saved reproducer) is rerun.
# The scenario target in the normal build links the libraries of the
# [supervisor] and [fallback] parameter tables, whose keys the loader knows
# only from them, and checks every loaded value against them. The libFuzzer
# build links the loader alone (HRSG_FUZZ_PARAMETER_TABLES=0): the tables
# would make clang build the 50 other objects of those libraries, 3-4 more
# minutes of CI for a 30 s run; there the tables' keys are unknown keys.
if(HRSG_FUZZ)
  set(_hrsg_fuzz_libs_scenario hrsg::scenarios)
  set(_hrsg_fuzz_tables 0)
else()
  set(_hrsg_fuzz_libs_scenario hrsg::scenarios hrsg::estimators hrsg::supervisor)
  set(_hrsg_fuzz_tables 1)
endif()
set(_hrsg_fuzz_libs_csv hrsg::plant)
set(_hrsg_fuzz_libs_model_file hrsg::plant)
foreach(t scenario csv model_file)
  if(HRSG_FUZZ)
    add_executable(fuzz_${t} fuzz_${t}.cc)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    target_compile_options(fuzz_${t} PRIVATE -Werror)  # warning-clean under clang too
  else()
    add_executable(fuzz_${t} fuzz_${t}.cc corpus_driver.cc)
    add_test(NAME fuzz_${t}_corpus COMMAND fuzz_${t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
    set_tests_properties(fuzz_${t}_corpus PROPERTIES LABELS "unit;fuzz")
  endif()
  target_link_libraries(fuzz_${t} PRIVATE ${_hrsg_fuzz_libs_${t}} hrsg_warnings)
  target_compile_definitions(fuzz_${t} PRIVATE HRSG_FUZZ_PARAMETER_TABLES=${_hrsg_fuzz_tables})
  if(NOT HRSG_FUZZ)
    target_link_libraries(fuzz_${t} PRIVATE hrsg::test_support)  # the corpus driver reads files with it
  endif()
endforeach()

if(NOT HRSG_FUZZ)
  # T11: a fixed list of scenario-file mutants, each a valid load or one precise error.
  hrsg_add_test(scenario_mutants_test SOURCES scenario_mutants_test.cc LIBS hrsg::test_support hrsg::scenarios LABELS unit)
endif()
