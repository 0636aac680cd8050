hrsg_add_library(supervisor
  compare.cc
  fdi_eval.cc
  kpis.cc
  loop.cc
  oscillation_monitor.cc
  parameters.cc
  policy.cc
  predictor.cc
  report.cc
  report_common.cc
  replay.cc
  run_log.cc
  runner.cc
  supervisor.cc
  sweep.cc
  sweep_report.cc
  tuner_registry.cc
)
target_link_libraries(hrsg_supervisor
  PUBLIC hrsg::scenarios hrsg::plant hrsg::estimators hrsg::tuners
  PRIVATE nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
target_compile_definitions(hrsg_supervisor PRIVATE HRSG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Logs, run manifest, rerun (docs/logging.md).
target_sources(hrsg_supervisor PRIVATE log_reader.cc manifest.cc)
string(TOUPPER "${CMAKE_BUILD_TYPE}" _hrsg_bt)
set_source_files_properties(manifest.cc PROPERTIES COMPILE_DEFINITIONS
  "HRSG_BUILD_TYPE=\"${CMAKE_BUILD_TYPE}\";HRSG_CXX_COMPILER_ID=\"${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}\";HRSG_CXX_FLAGS=\"${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_hrsg_bt}} sanitize=${HRSG_SANITIZE} fuzz=${HRSG_FUZZ}\"")
# Closed-loop tuning of the fixed PI+FF (hrsg tune-pi, issue 19).
target_sources(hrsg_supervisor PRIVATE pi_tuning.cc)
target_link_libraries(hrsg_supervisor PRIVATE NLopt::nlopt tomlplusplus::tomlplusplus)
# Fault campaign, nominal soak and tuner fault injection (RELIABILITY.md T30, T38).
target_sources(hrsg_supervisor PRIVATE campaign.cc fault_injection.cc)
