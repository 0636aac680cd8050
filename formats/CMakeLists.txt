# The text rules of every file hrsg writes: numbers (and non-finite values),
# CSV and JSON quoting, event evidence (docs/architecture.md, docs/logging.md);
# and which files of an output folder are a command's own (docs/cli.md).
# At the bottom with scenarios/: it knows no other component.
hrsg_add_library(formats
  evidence.cc
  output_folder.cc
  text.cc
)
target_link_libraries(hrsg_formats PUBLIC nlohmann_json::nlohmann_json)
