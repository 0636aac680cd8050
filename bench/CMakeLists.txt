# Google Benchmark executables (names contain "bench"). Figures quoted in docs/
# are medians over repetitions, e.g.
#   build/bench/closed_loop_bench --benchmark_repetitions=10 --benchmark_report_aggregates_only=true
function(hrsg_add_bench name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE benchmark::benchmark hrsg_warnings)
  target_compile_definitions(${name} PRIVATE HRSG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endfunction()

hrsg_add_bench(closed_loop_bench closed_loop_bench.cc)
target_link_libraries(closed_loop_bench PRIVATE hrsg::studies)

hrsg_add_bench(lstm_bench lstm_bench.cc)
target_link_libraries(lstm_bench PRIVATE hrsg::tuners)

hrsg_add_bench(truth_plant_bench truth_plant_bench.cc)
target_link_libraries(truth_plant_bench PRIVATE hrsg::plant)

hrsg_add_bench(pinn_bench pinn_bench.cc)
target_link_libraries(pinn_bench PRIVATE hrsg::tuners)

hrsg_add_bench(run_log_bench run_log_bench.cc)
target_link_libraries(run_log_bench PRIVATE hrsg::supervisor)

hrsg_add_bench(stability_bench stability_bench.cc)
target_link_libraries(stability_bench PRIVATE hrsg::supervisor hrsg::tuners hrsg::plant)

hrsg_add_bench(record_reader_bench record_reader_bench.cc)
target_link_libraries(record_reader_bench PRIVATE hrsg::supervisor)
