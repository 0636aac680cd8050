// The pymodbus test server itself (tests/live/modbus_test_server.py through
// tests/support/modbus_server.h), read with a bare libmodbus client: it
// serves the record's rows in lock-step, encoded as live/registers.h says,
// and counts every request by function code, writes included (refused).
// The Modbus source's tests rely on both.

#include "tests/support/modbus_server.h"

#include <gtest/gtest.h>
#include <modbus.h>

#include <cerrno>
#include <memory>

#include "live/registers.h"
#include "live/tag_map.h"
#include "tests/support/files.h"

namespace hrsg::test_support {
namespace {

namespace fs = std::filesystem;

struct ModbusCloser {
  void operator()(modbus_t* ctx) const {
    modbus_close(ctx);
    modbus_free(ctx);
  }
};
using Modbus = std::unique_ptr<modbus_t, ModbusCloser>;

Modbus Connect(int port) {
  Modbus ctx(modbus_new_tcp("127.0.0.1", port));
  if (!ctx || modbus_connect(ctx.get()) != 0) return nullptr;
  modbus_set_response_timeout(ctx.get(), 2, 0);
  return ctx;
}

std::vector<std::uint16_t> Read(modbus_t* ctx, const live::Tag& tag) {
  std::vector<std::uint16_t> regs(static_cast<std::size_t>(tag.RegisterCount()));
  modbus_set_slave(ctx, tag.unit_id);
  const int n = tag.table == live::RegisterTable::kHolding
                    ? modbus_read_registers(ctx, tag.address, tag.RegisterCount(), regs.data())
                    : modbus_read_input_registers(ctx, tag.address, tag.RegisterCount(), regs.data());
  if (n != tag.RegisterCount()) return {};
  return regs;
}

class ModbusServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = FreshTestDir("modbus_server_test", "run");
    fs::create_directories(dir_);
    record_ = dir_ / "record.csv";
    WriteSyntheticRecord(record_, 10, 7);
    tags_ = fs::path(HRSG_SOURCE_DIR) / "data/live/example_tags.toml";
    map_ = live::ParseTagMap(tags_.string());
  }
  fs::path dir_, record_, tags_;
  live::TagMap map_;
};

TEST_F(ModbusServerTest, ServesRowsInLockStepAndCountsEveryRequest) {
  const Csv rec = ReadCsv(record_);
  ModbusTestServer server(record_, tags_, dir_);
  ASSERT_GT(server.port(), 0);
  Modbus ctx = Connect(server.port());
  ASSERT_TRUE(ctx) << modbus_strerror(errno);
  const char* roles[] = {"y", "x2", "t_in", "tgt", "steam_flow", "u"};
  const char* cols[] = {"y_meas_c", "x2_meas_c", "t_in_meas_c", "tgt_meas_c", "steam_flow_meas_kg_s", "u_cmd_kg_s"};
  for (int row = 0; row < 4; ++row) {
    for (int k = 0; k < 6; ++k) {  // y first: its read advances the row
      const live::Tag& tag = *map_.Find(roles[k]);
      const double want = rec.Numbers(cols[k])[static_cast<std::size_t>(row)];
      const auto regs = Read(ctx.get(), tag);
      ASSERT_EQ(regs, live::EncodeTag(tag, want)) << roles[k] << " row " << row;
      EXPECT_NEAR(live::DecodeTag(tag, regs), want, live::QuantisationError(tag, want));
    }
  }
  // A write is refused (illegal function) and counted.
  modbus_set_slave(ctx.get(), 1);
  EXPECT_EQ(modbus_write_register(ctx.get(), 100, 1), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  const ModbusServerCounts c = server.Counts();
  EXPECT_EQ(c.by_function.at(4), 4u * 4u);  // y, x2, t_in, tgt: input registers
  EXPECT_EQ(c.by_function.at(3), 4u * 2u);  // steam_flow, u: holding
  EXPECT_EQ(c.by_function.at(6), 1u);       // the write single register
  EXPECT_EQ(c.NonReads(), 1u);
  EXPECT_EQ(c.requests, 25u);
  EXPECT_EQ(c.row, 3);
}

TEST_F(ModbusServerTest, ExitsAfterTheLastRowAndRestartsMidRecord) {
  const Csv rec = ReadCsv(record_);
  const live::Tag& y = *map_.Find("y");
  {
    ModbusTestServer server(record_, tags_, dir_, {"--rows", "3"});
    Modbus ctx = Connect(server.port());
    ASSERT_TRUE(ctx);
    for (int row = 0; row < 3; ++row) EXPECT_FALSE(Read(ctx.get(), y).empty());
    EXPECT_TRUE(Read(ctx.get(), y).empty()) << "a fourth row served";
    EXPECT_TRUE(server.WaitExit(5.0));
  }
  ModbusTestServer server(record_, tags_, dir_, {"--start-row", "7"});
  Modbus ctx = Connect(server.port());
  ASSERT_TRUE(ctx);
  EXPECT_EQ(Read(ctx.get(), y), live::EncodeTag(y, rec.Numbers("y_meas_c")[7]));
}

}  // namespace
}  // namespace hrsg::test_support
