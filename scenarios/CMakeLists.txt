hrsg_add_library(scenarios
  scenario.cc
)
target_link_libraries(hrsg_scenarios PUBLIC tomlplusplus::tomlplusplus)
