# Tests of live/ (docs/live.md): the tag map, the register codec, the Modbus
# source against the pymodbus test server (modbus_test_server.py).
hrsg_add_test(tag_map_test SOURCES tag_map_test.cc LIBS hrsg::live LABELS unit)
hrsg_add_test(registers_test SOURCES registers_test.cc LIBS hrsg::live LABELS unit)
# The pymodbus test server (modbus_test_server.py) the live tests share.
hrsg_add_test(modbus_server_test SOURCES modbus_server_test.cc
  LIBS hrsg::test_support hrsg::live PkgConfig::MODBUS LABELS integration)
# The Modbus source against the pymodbus server: values, zero writes,
# coalescing, and every plant-network fault (a few seconds each).
hrsg_add_test(modbus_source_test SOURCES modbus_source_test.cc
  LIBS hrsg::test_support hrsg::live nlohmann_json::nlohmann_json LABELS integration)
# Read-only by construction: live/'s client side calls no libmodbus write.
hrsg_add_test(read_only_test SOURCES read_only_test.cc LIBS hrsg::test_support LABELS unit)
# hrsg serve's Modbus server, served tag map and stop (live/modbus_server.h,
# live/serve.h), with a libmodbus client in the test.
hrsg_add_test(serve_test SOURCES serve_test.cc LIBS hrsg::live hrsg::test_support PkgConfig::MODBUS LABELS unit)
# Shadow mode (live/shadow.h) on a scripted source, no network: replay's
# rows bit for bit, missed periods, the stop flag, the rolling snapshot,
# commands in bounds under source faults.
hrsg_add_test(shadow_test SOURCES shadow_test.cc
  LIBS hrsg::test_support hrsg::live hrsg::supervisor hrsg::scenarios nlohmann_json::nlohmann_json LABELS unit)
# Seven unit days at 10 s (10 s CPU in Release, minutes under ASan, whose
# shadow memory swamps the RSS it asserts): heavy.
hrsg_label_tests(shadow_test LABEL heavy TESTS ShadowLong.SevenDaysOfUnitTimeInFlatMemory)
