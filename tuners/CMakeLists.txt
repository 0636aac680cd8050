hrsg_add_library(tuners
  baseline_pi.cc
  control_law.cc
  gains.cc
  gains_file.cc
  lstm_dataset.cc
  lstm_kernels.cc
  lstm_model.cc
  lstm_network.cc
  lstm_trainer.cc
  loop_stability.cc
  lstm_tuner.cc
  mlp.cc
  pinn_tuner.cc
  tuner.cc
)
target_link_libraries(hrsg_tuners PUBLIC hrsg::plant Eigen3::Eigen PRIVATE NLopt::nlopt tomlplusplus::tomlplusplus)
target_link_libraries(hrsg_tuners PRIVATE nlohmann_json::nlohmann_json)  # lstm_model.cc
# OpenMP for lstm_dataset.cc only (parallel segment optimisation); the network
# code stays single-threaded and bit-reproducible.
set_source_files_properties(lstm_dataset.cc PROPERTIES COMPILE_OPTIONS "${OpenMP_CXX_FLAGS}")
target_link_libraries(hrsg_tuners PRIVATE ${OpenMP_CXX_LIBRARIES})
# The vector kernels (LSTM and MLP) interleave independent chains of
# operations (four exponentials, six accumulators) in source order; GCC's
# pre-allocation scheduler, off by default on x86, keeps them interleaved
# instead of running one chain after another (the cell kernel 1.9x faster on
# this machine). Scheduling reorders independent instructions only: every
# result is bit for bit the same.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(lstm_kernels.cc PROPERTIES COMPILE_OPTIONS "-fschedule-insns")
endif()
