hrsg_add_library(scenarios
  parameter_key.cc
  scenario.cc
)
target_link_libraries(hrsg_scenarios PUBLIC tomlplusplus::tomlplusplus)
