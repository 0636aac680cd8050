add_executable(hrsg
  main.cc
  cli.cc
  cmd_calibrate.cc
  cmd_compare.cc
  cmd_fdi.cc
  cmd_lstm.cc
  cmd_model_info.cc
  cmd_policies.cc
  cmd_replay.cc
  cmd_report.cc
  cmd_run.cc
  cmd_rerun.cc
  cmd_log_check.cc
  cmd_campaign.cc
  cmd_tune_pi.cc
)
target_link_libraries(hrsg PRIVATE hrsg::studies CLI11::CLI11 hrsg_warnings)
