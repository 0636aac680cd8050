hrsg_add_library(estimators
  leak_estimate.cc
  cusum.cc
  whitening.cc
  residual.cc
  leak_sizer.cc
  leak_estimator.cc
  input_quality.cc
  outlet_substitute.cc
  fallback_parameters.cc
  variance_monitor.cc
)
target_link_libraries(hrsg_estimators PUBLIC hrsg::scenarios hrsg::plant Eigen3::Eigen PRIVATE hrsg::formats)
