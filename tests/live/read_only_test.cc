// Read-only by construction (docs/live.md "Security"): no source file of the
// live client side calls a libmodbus function that can change the unit (the
// write functions, mask write, write-and-read, a raw request), and the Modbus
// source calls no libmodbus function outside a short list of readers and
// connection handling. The request counts of modbus_source_test show the
// same from the server's side.

#include <gtest/gtest.h>

#include <filesystem>
#include <regex>
#include <set>
#include <string>

#include "tests/support/files.h"

namespace {

namespace fs = std::filesystem;

/// The libmodbus functions `text` calls (an identifier modbus_... followed by '(').
std::set<std::string> ModbusCalls(const std::string& text) {
  static const std::regex call(R"(\b(modbus_[A-Za-z0-9_]+)\s*\()");
  std::set<std::string> out;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), call); it != std::sregex_iterator(); ++it)
    out.insert((*it)[1].str());
  return out;
}

/// The client side of live/: every source file but the server of `hrsg
/// serve` (whose files are named *serve*: it answers requests, it sends none).
std::vector<fs::path> ClientSources() {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(fs::path(HRSG_SOURCE_DIR) / "live")) {
    const std::string name = e.path().filename().string();
    const std::string ext = e.path().extension().string();
    if ((ext == ".cc" || ext == ".h") && name.find("serve") == std::string::npos) out.push_back(e.path());
  }
  return out;
}

bool IsWriteCall(const std::string& f) {
  return f.rfind("modbus_write_", 0) == 0 || f.rfind("modbus_mask_write", 0) == 0 ||
         f == "modbus_send_raw_request" || f == "modbus_send_raw_request_tid";
}

TEST(ReadOnly, TheCallFinderFindsWrites) {
  // The finder itself: a write call in any spelling the grep must catch.
  const auto calls = ModbusCalls("x = modbus_write_register(ctx, 1, 2);\nmodbus_write_and_read_registers (c, 0);\n"
                                 "modbus_mask_write_register(c,0,1,2); modbus_send_raw_request(c, r, 6);");
  int writes = 0;
  for (const auto& f : calls) writes += IsWriteCall(f);
  EXPECT_EQ(writes, 4);
  EXPECT_FALSE(IsWriteCall("modbus_read_registers"));
}

TEST(ReadOnly, NoClientSourceCallsAWriteFunction) {
  const auto files = ClientSources();
  bool saw_source = false;
  for (const auto& f : files) {
    saw_source |= f.filename() == "modbus_source.cc";
    for (const auto& call : ModbusCalls(hrsg::test_support::Slurp(f)))
      EXPECT_FALSE(IsWriteCall(call)) << f << " calls " << call;
  }
  EXPECT_TRUE(saw_source) << "live/modbus_source.cc not among the files checked";
}

TEST(ReadOnly, TheSourceCallsOnlyReadsAndConnectionHandling) {
  const std::set<std::string> allowed = {
      "modbus_new_tcp_pi",           "modbus_free",          "modbus_connect", "modbus_close",
      "modbus_set_slave",            "modbus_set_response_timeout", "modbus_set_byte_timeout",
      "modbus_strerror",             "modbus_read_registers", "modbus_read_input_registers"};
  const std::string text = hrsg::test_support::Slurp(fs::path(HRSG_SOURCE_DIR) / "live/modbus_source.cc");
  ASSERT_FALSE(text.empty());
  const auto calls = ModbusCalls(text);
  EXPECT_TRUE(calls.count("modbus_read_registers") && calls.count("modbus_read_input_registers"));
  for (const auto& call : calls) EXPECT_TRUE(allowed.count(call)) << "live/modbus_source.cc calls " << call;
}

}  // namespace
