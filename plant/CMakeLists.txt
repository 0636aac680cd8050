hrsg_add_library(plant
  calibration.cc
  csv_table.cc
  cvode_integrator.cc
  erk_integrator.cc
  iapws97.cc
  model_file.cc
  reduced_model.cc
  reduced_plant.cc
  sensor_faults.cc
  sensors.cc
  truth_plant.cc
  valve.cc
)
target_link_libraries(hrsg_plant
  PUBLIC Eigen3::Eigen hrsg::scenarios
  PRIVATE SUNDIALS::cvode_shared SUNDIALS::arkode_shared SUNDIALS::nvecserial_shared
          SUNDIALS::sunmatrixdense_shared SUNDIALS::sunmatrixband_shared
          SUNDIALS::sunlinsoldense_shared SUNDIALS::sunlinsolband_shared)
# Calibration (NLopt) and its file formats (toml++, nlohmann-json).
target_link_libraries(hrsg_plant PRIVATE hrsg::formats NLopt::nlopt tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)
