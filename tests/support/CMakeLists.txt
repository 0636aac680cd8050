# hrsg::test_support: what the tests share (docs/testing.md): the one file
# reader and scratch folders (files.h), running a program such as `hrsg`
# (process.h), the closed-loop drivers fed as the run loop feeds them
# (closed_loop.h), fixtures (fixtures.h) and the golden trace comparison
# (golden.h), the pymodbus test server of the live tests (modbus_server.h).
# Not a GoogleTest target itself: it reports, the tests assert.
add_library(hrsg_test_support STATIC files.cc process.cc fixtures.cc closed_loop.cc golden.cc
  modbus_server.cc)  # the pymodbus server of the live tests (tests/live/modbus_test_server.py)
add_library(hrsg::test_support ALIAS hrsg_test_support)
target_include_directories(hrsg_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(hrsg_test_support PRIVATE HRSG_TEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(hrsg_test_support
  PUBLIC hrsg::supervisor hrsg::estimators hrsg::tuners hrsg::plant hrsg::scenarios
  PRIVATE hrsg_warnings nlohmann_json::nlohmann_json)
