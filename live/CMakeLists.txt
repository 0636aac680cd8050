# The live unit (docs/live.md): the tag map, the register codec and the
# read-only Modbus TCP source the shadow loop polls (libmodbus: Debian
# libmodbus-dev). Beside studies/, above supervisor/: it knows the loop's
# measurement and channel types, nothing above it.
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET GLOBAL libmodbus)  # GLOBAL: the tests use it too
hrsg_add_library(live
  modbus_source.cc
  registers.cc
  shadow.cc
  tag_map.cc
  modbus_server.cc  # hrsg serve: the read-only Modbus TCP server
  serve.cc          # hrsg serve: the scenario run published over Modbus
)
target_link_libraries(hrsg_live
  PUBLIC hrsg::supervisor
  PRIVATE PkgConfig::MODBUS tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)
