# The run-time supervisor: one closed loop (simulated, replayed), its tuners in
# shadow, the policies and the arbitration, the fallbacks, the switch log, the
# KPIs, the run logs and their manifest (docs/architecture.md).
hrsg_add_library(supervisor
  data_dir.cc
  kpis.cc
  log_reader.cc
  loop.cc
  manifest.cc
  oscillation_monitor.cc
  parameters.cc
  policy.cc
  predictor.cc
  record_reader.cc
  replay.cc
  run_log.cc
  runner.cc
  supervisor.cc
  tuner_registry.cc
)
target_link_libraries(hrsg_supervisor
  PUBLIC hrsg::formats hrsg::scenarios hrsg::plant hrsg::estimators hrsg::tuners
  PRIVATE nlohmann_json::nlohmann_json OpenSSL::Crypto)  # OpenSSL: the manifest's SHA-256 (EVP)
target_compile_definitions(hrsg_supervisor PRIVATE HRSG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# version.cc (supervisor/version.h): regenerated on every build from the
# project version and the source tree's commit, rewritten only when they change.
set(_hrsg_version_cc "${CMAKE_CURRENT_BINARY_DIR}/generated/version.cc")
add_custom_target(hrsg_version_stamp
  COMMAND ${CMAKE_COMMAND} "-DSOURCE_DIR=${PROJECT_SOURCE_DIR}" "-DOUT=${_hrsg_version_cc}"
          "-DVERSION=${PROJECT_VERSION}" -P "${PROJECT_SOURCE_DIR}/cmake/version.cmake"
  BYPRODUCTS "${_hrsg_version_cc}"
  COMMENT "Version stamp"
  VERBATIM)
target_sources(hrsg_supervisor PRIVATE "${_hrsg_version_cc}")
add_dependencies(hrsg_supervisor hrsg_version_stamp)
string(TOUPPER "${CMAKE_BUILD_TYPE}" _hrsg_bt)
set_source_files_properties(manifest.cc PROPERTIES COMPILE_DEFINITIONS
  "HRSG_BUILD_TYPE=\"${CMAKE_BUILD_TYPE}\";HRSG_CXX_COMPILER_ID=\"${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}\";HRSG_CXX_FLAGS=\"${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_hrsg_bt}} sanitize=${HRSG_SANITIZE} fuzz=${HRSG_FUZZ}\"")
