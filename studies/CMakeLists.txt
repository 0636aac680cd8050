# Studies: the work that runs many closed loops and reports on them (policy
# comparison, seed sweeps, fault-detection evaluation, fault campaigns and
# nominal soaks with tuner fault injection, the closed-loop PI tuning) and the
# HTML/SVG reports (docs/architecture.md). Built on hrsg::supervisor only.
# Boost.Math (header-only, Debian libboost-dev): the chi-square, normal and
# Poisson distributions of the false-alarm study (studies/false_alarm.cc).
find_package(Boost 1.74 REQUIRED)
hrsg_add_library(studies
  campaign.cc
  cells.cc
  compare.cc
  distributed.cc
  fault_injection.cc
  false_alarm.cc
  fdi_eval.cc
  pi_tuning.cc
  progress.cc
  report.cc
  report_common.cc
  sweep.cc
  sweep_report.cc
)
target_link_libraries(hrsg_studies
  PUBLIC hrsg::supervisor
  PRIVATE nlohmann_json::nlohmann_json Boost::headers NLopt::nlopt tomlplusplus::tomlplusplus OpenMP::OpenMP_CXX)
# MPI only in studies/distributed.cc (HRSG_MPI, top-level CMakeLists.txt).
if(HRSG_MPI)
  target_link_libraries(hrsg_studies PRIVATE MPI::MPI_CXX)
  set_source_files_properties(distributed.cc PROPERTIES COMPILE_DEFINITIONS HRSG_HAVE_MPI=1)
endif()
