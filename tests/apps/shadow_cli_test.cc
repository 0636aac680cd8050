// hrsg shadow against the pymodbus test server (tests/live/
// modbus_test_server.py, lock-step: one record row per poll) fed from a real
// `hrsg run`: the replay's decisions on the float32-quantised record, zero
// write requests; and the plant-network faults (server killed and
// restarted, a refusing port, a 2 s stall, exception responses, a frozen
// register, an out-of-range register): the run goes on to its duration, the
// events name each fault, every command is finite and in the valve's range,
// and `hrsg log-check` finds every row.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <memory>
#include <thread>

#include <nlohmann/json.hpp>

#include "tests/support/files.h"
#include "tests/support/modbus_server.h"
#include "tests/support/process.h"

namespace hrsg {
namespace {

namespace fs = std::filesystem;
using test_support::Csv;
using test_support::Has;
using test_support::ModbusTestServer;
using test_support::ReadCsv;
using test_support::RunCli;
using test_support::ShellQuoted;

constexpr int kRows = 200;

/// 200 s with a 0.25 kg/s leak from 80 s: the alarm and f_hat move.
constexpr const char* kScenario = R"(name = "shadow-cli"
duration_s = 200.0
dt_s = 1.0
seed = 7
[signals]
setpoint_c = [[0, 515.0]]
exhaust_temp_c = [[0, 530.0], [40, 530.0], [120, 550.0]]
steam_flow_kg_s = [[0, 65.0]]
[[faults]]
kind = "valve_leak"
start_s = 80.0
size_kg_s = 0.25
)";

/// Every role as a float32 holding register pair, the loop's ranges.
std::string FloatTags() {
  std::ostringstream os;
  os << "[connection]\ntimeout_s = 0.5\n";
  int a = 0;
  for (auto [role, unit, lo, hi] : {std::tuple{"y", "degC", 250.0, 650.0}, std::tuple{"x2", "degC", 200.0, 650.0},
                                    std::tuple{"t_in", "degC", 0.0, 700.0}, std::tuple{"tgt", "degC", 0.0, 800.0},
                                    std::tuple{"steam_flow", "kg/s", 0.0, 200.0}, std::tuple{"u", "kg/s", 0.0, 2.0},
                                    std::tuple{"r", "degC", 300.0, 600.0}}) {
    os << "[tags." << role << "]\nunit_id = 1\ntable = \"holding\"\naddress = " << a << "\ntype = \"float32\"\nunit = \""
       << unit << "\"\nmin = " << std::fixed << std::setprecision(1) << lo << "\nmax = " << hi << "\n";
    a += 2;
  }
  return os.str();
}

/// The scratch folder, the recorded run and the tag map, made once.
struct Fixture {
  fs::path dir, record, tags;
};
const Fixture& Work() {
  static const Fixture f = [] {
    Fixture x;
    x.dir = test_support::FreshTestDir("shadow_cli_test", "work");
    fs::create_directories(x.dir);
    test_support::WriteFile(x.dir / "sc.toml", kScenario);
    test_support::WriteFile(x.dir / "tags.toml", FloatTags());
    const auto r = RunCli("run " + ShellQuoted(x.dir / "sc.toml") + " --out " + ShellQuoted(x.dir / "run") +
                              " --no-report",
                          x.dir);
    if (r.exit_code != 0) throw std::runtime_error("hrsg run failed: " + r.err);
    x.record = x.dir / "run" / "timeseries.csv";
    x.tags = x.dir / "tags.toml";
    return x;
  }();
  return f;
}

/// The replay columns of `record` (a run's timeseries.csv, by default the
/// fixture's) quantised to float32, t = 0, 1, 2, ...
fs::path QuantisedRecord(const fs::path& out, const fs::path& record = Work().record) {
  const Csv c = ReadCsv(record);
  std::ofstream o(out);
  const char* cols[] = {"r_c", "y_meas_c", "x2_meas_c", "t_in_meas_c", "tgt_meas_c", "steam_flow_meas_kg_s",
                        "u_cmd_kg_s"};
  o << "t_s";
  for (const char* col : cols) o << "," << col;
  o << "\n" << std::setprecision(17);
  std::vector<std::vector<double>> v;
  for (const char* col : cols) v.push_back(c.Numbers(col));
  for (size_t k = 0; k < c.rows.size(); ++k) {
    o << k;
    for (const auto& col : v) o << "," << static_cast<double>(static_cast<float>(col[k]));
    o << "\n";
  }
  return out;
}

std::string Shadow(const std::string& url, const fs::path& out, const std::string& more) {
  return "shadow --source " + url + " --tags " + ShellQuoted(Work().tags) + " --out " + ShellQuoted(out) +
         " --quiet " + more;
}

/// Every would-be command and the recorded/held command finite and in [0, 2] kg/s.
void ExpectCommandsFiniteInBounds(const Csv& ts) {
  int checked = 0;
  for (const std::string& h : ts.header) {
    if (!h.ends_with("_u_kg_s") && h != "u_cmd_kg_s") continue;
    for (double v : ts.Numbers(h)) {
      ASSERT_TRUE(std::isfinite(v)) << h;
      ASSERT_GE(v, 0.0) << h;
      ASSERT_LE(v, 2.0) << h;
      ++checked;
    }
  }
  EXPECT_GT(checked, 0);
}

/// "CHANNEL:REASON" of every event in events.csv: a source event's channel,
/// an input_quality event's channel (its from is "y:good").
std::vector<std::string> Reasons(const fs::path& dir) {
  const Csv ev = ReadCsv(dir / "events.csv");
  std::vector<std::string> out;
  for (const auto& row : ev.rows) {
    const std::string& from = row[static_cast<size_t>(ev.Col("from"))];
    out.push_back(from.substr(0, from.find(':')) + ":" + row[static_cast<size_t>(ev.Col("reason"))]);
  }
  return out;
}
bool AnyHas(const std::vector<std::string>& v, const std::string& part) {
  return std::any_of(v.begin(), v.end(), [&](const std::string& s) { return Has(s, part); });
}

/// log-check finds every row: `rows` records, no gap, complete.
void ExpectLogCheck(const fs::path& dir, long rows) {
  const auto r = RunCli("log-check " + ShellQuoted(dir), dir.parent_path());
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_TRUE(Has(r.out, "timeseries.csv: " + std::to_string(rows) + " records")) << r.out;
  EXPECT_TRUE(Has(r.out, "0 gaps")) << r.out;
}

TEST(ShadowCli, AgainstTheServerItMakesTheReplaysDecisionsAndNeverWrites) {
  const Fixture& f = Work();
  ModbusTestServer server(f.record, f.tags, f.dir, {}, 0, "same");
  const fs::path out = f.dir / "same";
  const auto r = RunCli(Shadow(server.url(), out, "--speed 0 --duration-s " + std::to_string(kRows)), f.dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto counts = server.Counts();
  EXPECT_EQ(counts.NonReads(), 0u);
  EXPECT_GT(counts.requests, static_cast<std::uint64_t>(kRows) - 1);
  for (const auto& [fn, n] : counts.by_function) EXPECT_TRUE(fn == 3 || fn == 4) << "function " << fn << ": " << n;
  // The replay of the record as the map quantises it: the same rows, bit for bit.
  const fs::path rep = f.dir / "same_replay";
  const auto q = RunCli("replay " + ShellQuoted(QuantisedRecord(f.dir / "quantised.csv")) + " --out " +
                            ShellQuoted(rep) + " --no-report --kpi-start-s 0",
                        f.dir);
  ASSERT_EQ(q.exit_code, 0) << q.err;
  const Csv a = ReadCsv(out / "timeseries.csv"), b = ReadCsv(rep / "timeseries.csv");
  ASSERT_EQ(a.header, b.header);
  ASSERT_EQ(a.rows.size(), static_cast<size_t>(kRows));
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (size_t k = 0; k < a.rows.size(); ++k) ASSERT_EQ(a.rows[k], b.rows[k]) << "data row " << k;
  const auto alarm = a.Numbers("alarm");
  EXPECT_GT(std::count(alarm.begin(), alarm.end(), 1.0), 10);  // not a trivial run
  // Against the run itself: would-be commands within what float32 inputs change.
  const Csv run = ReadCsv(f.record);
  EXPECT_EQ(a.Column("active"), run.Column("active"));
  ExpectLogCheck(out, kRows);
  // kpis.json's live object; a shadow folder cannot be rerun, and says how to replay it.
  std::ifstream in(out / "kpis.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("live").at("steps").get<long>(), kRows);
  EXPECT_EQ(j.at("live").at("source").at("requests").get<long>(), static_cast<long>(counts.requests));
  const auto rr = RunCli("rerun " + ShellQuoted(out) + " --out " + ShellQuoted(f.dir / "rerun"), f.dir);
  EXPECT_NE(rr.exit_code, 0);
  EXPECT_TRUE(Has(rr.err, "cannot be rerun")) << rr.err;
  EXPECT_TRUE(Has(rr.err, "hrsg replay")) << rr.err;
}

TEST(ShadowCli, ABadTagMapIsRefusedWithFileLineKeyBeforeAnythingIsWritten) {
  const Fixture& f = Work();
  std::string text = FloatTags();
  text += "[tags.y]\nunit_id = 1\n";  // y given twice
  test_support::WriteFile(f.dir / "bad_tags.toml", text);
  const fs::path out = f.dir / "bad";
  const auto r = RunCli("shadow --source modbus://127.0.0.1:1 --tags " + ShellQuoted(f.dir / "bad_tags.toml") +
                            " --out " + ShellQuoted(out),
                        f.dir);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_TRUE(Has(r.err, "bad_tags.toml:")) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

TEST(ShadowCli, SigintFinishesThePeriodCommitsTheLogsAndWritesKpis) {
  // Real time (1 s periods), no duration: SIGINT once two periods are in
  // the log (the .partial file has its header and two rows; polled, so a
  // slow start-up on a loaded machine does not shorten the run), and the
  // handler's flag ends the run at the end of its period.
  const Fixture& f = Work();
  ModbusTestServer server(f.record, f.tags, f.dir, {}, 0, "sigint");
  const fs::path out = f.dir / "sigint";
  const fs::path script = f.dir / "sigint.sh";
  test_support::WriteFile(script, ShellQuoted(HRSG_CLI_PATH) + " " + Shadow(server.url(), out, "--speed 1") +
                                      " > " + ShellQuoted(f.dir / "sigint.out") + " 2> " +
                                      ShellQuoted(f.dir / "sigint.err") + " &\npid=$!\ni=0\nwhile [ $i -lt 600 ]; do\n"
                                      "  n=$(wc -l < " + ShellQuoted(out / "timeseries.csv.partial") +
                                      " 2>/dev/null || echo 0)\n  [ \"$n\" -ge 3 ] && break\n  sleep 0.05; i=$((i+1))\n"
                                      "done\nkill -INT $pid\nwait $pid\nexit $?\n");
  const int status = std::system(("/bin/sh " + ShellQuoted(script)).c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << test_support::Slurp(f.dir / "sigint.err");
  EXPECT_TRUE(fs::exists(out / "timeseries.csv"));
  EXPECT_FALSE(fs::exists(out / "timeseries.csv.partial"));
  std::ifstream in(out / "kpis.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("live").at("stopped").get<std::string>(), "signal");
  const long steps = j.at("live").at("steps").get<long>();
  EXPECT_GE(steps, 2);
  EXPECT_LE(steps, 4);
  ExpectLogCheck(out, steps);
}

/// `hrsg serve` of the fixture's scenario (port 0, its port file) in the
/// background, then `hrsg shadow` against it; the folders and logs are
/// f.dir/NAME_unit (serve's run), f.dir/NAME (the shadow's), NAME_serve.out,
/// NAME.out. The exit status of the shadow, else of serve.
struct Served {
  fs::path unit, out, tags, serve_log, shadow_log;
  int status{-1};
};
Served ServeThenShadow(const std::string& name, const std::string& serve_flags, const std::string& shadow_flags) {
  const Fixture& f = Work();
  Served s{f.dir / (name + "_unit"), f.dir / name, f.dir / (name + "_tags.toml"), f.dir / (name + "_serve.out"),
           f.dir / (name + ".out")};
  const fs::path port = f.dir / (name + ".port"), script = f.dir / (name + ".sh");
  const std::string hrsg = ShellQuoted(HRSG_CLI_PATH);
  test_support::WriteFile(
      script, hrsg + " serve --scenario " + ShellQuoted(f.dir / "sc.toml") + " --modbus 127.0.0.1:0 --port-file " +
                  ShellQuoted(port) + " --tags-out " + ShellQuoted(s.tags) + " --out " + ShellQuoted(s.unit) + " " +
                  serve_flags + " --quiet > " + ShellQuoted(s.serve_log) + " 2>&1 &\n" +
                  "spid=$!\nfor i in $(seq 150); do [ -s " + ShellQuoted(port) + " ] && break; sleep 0.1; done\n" +
                  hrsg + " shadow --source modbus://127.0.0.1:$(cat " + ShellQuoted(port) + ") --tags " +
                  ShellQuoted(s.tags) + " --out " + ShellQuoted(s.out) + " --quiet " + shadow_flags + " > " +
                  ShellQuoted(s.shadow_log) + " 2>&1\nrc=$?\nwait $spid\nsrc=$?\n[ $rc -ne 0 ] && exit $rc\nexit $src\n");
  const int status = std::system(("/bin/sh " + ShellQuoted(script)).c_str());
  s.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return s;
}

TEST(ShadowCli, AgainstHrsgServeItReadsTheServedSamplesInOrderAndNeverWrites) {
  // The simulated unit at 20x (200 s in 10 s), started by the shadow's
  // first connection; the shadow at the same speed for 150 s. Not lock-step:
  // a poll that reads the same sample clock twice is SOURCE_STALE (held),
  // so the claim is the order and the values, not one sample per poll.
  const Served sv = ServeThenShadow("vs_serve", "--speed 20 --wait-client --linger-s 2", "--speed 20 --duration-s 150");
  ASSERT_EQ(sv.status, 0) << test_support::Slurp(sv.shadow_log) << test_support::Slurp(sv.serve_log);
  const fs::path unit = sv.unit, out = sv.out;
  const std::string served = test_support::Slurp(sv.serve_log);
  EXPECT_TRUE(Has(served, " 0 write requests refused")) << served;
  const Csv ts = ReadCsv(out / "timeseries.csv"), rec = ReadCsv(unit / "timeseries.csv");
  ASSERT_EQ(ts.rows.size(), 150u);
  ExpectCommandsFiniteInBounds(ts);
  ExpectLogCheck(out, 150);
  // Every sample the shadow took as present is a served row, as float32
  // gives it, and the rows come in the unit's order.
  const auto y = ts.Numbers("y_meas_c"), x2 = ts.Numbers("x2_meas_c");
  const auto ry = rec.Numbers("y_meas_c"), rx2 = rec.Numbers("x2_meas_c");
  auto f32 = [](double v) { return static_cast<double>(static_cast<float>(v)); };
  size_t j = 0;
  long matched = 0;
  for (size_t k = 0; k < ts.rows.size(); ++k) {
    if (!std::isfinite(y[k])) continue;  // held: not present this period
    while (j < ry.size() && !(f32(ry[j]) == y[k] && f32(rx2[j]) == x2[k])) ++j;
    ASSERT_LT(j, ry.size()) << "shadow row " << k << ": y " << y[k] << " is no later served row";
    ++matched;
  }
  EXPECT_GE(matched, 100) << "most periods read a fresh sample";
}

TEST(ShadowCli, AgainstHrsgServeInLockstepItMakesTheReplaysDecisionsOnTheServedRecord) {
  // hrsg serve --lockstep steps the simulated unit once per read, so the
  // shadow (unpaced, one coalesced read a period) sees every served sample
  // once, whatever the machine's load: its rows are those of `hrsg replay`
  // of serve's own timeseries.csv as the served map (float32) quantises it,
  // bit for bit, and serve counts no write request.
  const Fixture& f = Work();
  const Served sv = ServeThenShadow("lockstep", "--lockstep", "--speed 0 --duration-s " + std::to_string(kRows));
  ASSERT_EQ(sv.status, 0) << test_support::Slurp(sv.shadow_log) << test_support::Slurp(sv.serve_log);
  const fs::path unit = sv.unit, out = sv.out;
  const std::string served = test_support::Slurp(sv.serve_log);
  EXPECT_TRUE(Has(served, " 0 write requests refused")) << served;
  const fs::path rep = f.dir / "lockstep_replay";
  const auto q = RunCli("replay " + ShellQuoted(QuantisedRecord(f.dir / "lockstep_quantised.csv", unit / "timeseries.csv")) +
                            " --out " + ShellQuoted(rep) + " --no-report --kpi-start-s 0",
                        f.dir);
  ASSERT_EQ(q.exit_code, 0) << q.err;
  const Csv a = ReadCsv(out / "timeseries.csv"), b = ReadCsv(rep / "timeseries.csv");
  ASSERT_EQ(a.header, b.header);
  ASSERT_EQ(a.rows.size(), static_cast<size_t>(kRows));
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (size_t k = 0; k < a.rows.size(); ++k) ASSERT_EQ(a.rows[k], b.rows[k]) << "data row " << k;
  const auto alarm = a.Numbers("alarm");
  EXPECT_GT(std::count(alarm.begin(), alarm.end(), 1.0), 10);  // the leak is alarmed: not a trivial run
  ExpectCommandsFiniteInBounds(a);
  ExpectLogCheck(out, kRows);
}

/// A TCP port on 127.0.0.1 with nothing listening on it.
int RefusingPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  close(fd);
  return ntohs(a.sin_port);
}

TEST(ShadowCli, ARefusingPortIsLoggedAndTheRunEndsAtItsDuration) {
  const Fixture& f = Work();
  const fs::path out = f.dir / "refused";
  const auto r = RunCli(Shadow("modbus://127.0.0.1:" + std::to_string(RefusingPort()), out,
                               "--speed 20 --duration-s 20"),
                        f.dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.err, "no complete sample")) << r.err;
  EXPECT_TRUE(AnyHas(Reasons(out), "connection:SOURCE_CONNECT_FAILED"));
  std::ifstream in(out / "kpis.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("live").at("waiting_periods").get<long>(), 20);
  EXPECT_GE(j.at("live").at("source").at("connect_attempts").get<long>(), 2);
  ExpectLogCheck(out, 0);
}

TEST(ShadowCli, AKilledAndRestartedServerIsReconnectedAndTheRunGoesOn) {
  const Fixture& f = Work();
  auto server = std::make_unique<ModbusTestServer>(f.record, f.tags, f.dir, std::vector<std::string>{}, 0, "killed");
  const int port = server->port();
  const fs::path out = f.dir / "killed";
  // 50 ms periods: 150 periods in 7.5 s; the server is down for about 1 s.
  test_support::CliResult r;
  std::thread run([&] { r = RunCli(Shadow(server->url(), out, "--speed 20 --duration-s 150"), f.dir); });
  while (server->Counts().row < 40) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  server->Kill();
  std::this_thread::sleep_for(std::chrono::seconds(1));
  server = std::make_unique<ModbusTestServer>(f.record, f.tags, f.dir, std::vector<std::string>{"--start-row", "41"},
                                              port, "restarted");
  run.join();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto reasons = Reasons(out);
  EXPECT_TRUE(AnyHas(reasons, "connection:SOURCE_DISCONNECTED")) << testing::PrintToString(reasons);
  EXPECT_TRUE(AnyHas(reasons, "connection:SOURCE_CONNECTED"));
  EXPECT_TRUE(AnyHas(reasons, "y:INPUT_GAP"));  // the loop held on the lost data
  const Csv ts = ReadCsv(out / "timeseries.csv");
  EXPECT_EQ(ts.rows.size(), 150u);
  ExpectCommandsFiniteInBounds(ts);
  ExpectLogCheck(out, 150);
  std::ifstream in(out / "kpis.json");
  // At least the one after the kill (a loaded machine's timeouts may add more).
  EXPECT_GE(nlohmann::json::parse(in).at("live").at("source").at("reconnects").get<long>(), 1);
  EXPECT_EQ(server->Counts().NonReads(), 0u);
}

TEST(ShadowCli, AStallTimesOutTheHeldPeriodsAndTheRunGoesOn) {
  const Fixture& f = Work();
  ModbusTestServer server(f.record, f.tags, f.dir, {"--stall-at-row", "20", "--stall-s", "2"}, 0, "stall");
  const fs::path out = f.dir / "stall";
  const auto r = RunCli(Shadow(server.url(), out, "--speed 10 --duration-s 60"), f.dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto reasons = Reasons(out);
  EXPECT_TRUE(AnyHas(reasons, ":SOURCE_TIMEOUT")) << testing::PrintToString(reasons);
  const Csv ts = ReadCsv(out / "timeseries.csv");
  EXPECT_EQ(ts.rows.size(), 60u);
  ExpectCommandsFiniteInBounds(ts);
  ExpectLogCheck(out, 60);
  EXPECT_EQ(server.Counts().NonReads(), 0u);
}

TEST(ShadowCli, ExceptionsAFrozenAndAnOutOfRangeRegisterAreEventsAndNothingInvalidIsProposed) {
  const Fixture& f = Work();
  ModbusTestServer server(f.record, f.tags, f.dir,
                          {"--exception-rows", "10:15", "--exception-code", "2", "--out-of-range", "y:40:60:900",
                           "--freeze", "x2:100"},
                          0, "faults");
  const fs::path out = f.dir / "faults";
  const auto r = RunCli(Shadow(server.url(), out, "--speed 0 --duration-s " + std::to_string(kRows)), f.dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto reasons = Reasons(out);
  EXPECT_TRUE(AnyHas(reasons, ":SOURCE_EXCEPTION")) << testing::PrintToString(reasons);
  EXPECT_TRUE(AnyHas(reasons, "y:SOURCE_OUT_OF_RANGE")) << testing::PrintToString(reasons);
  EXPECT_TRUE(AnyHas(reasons, "y:INPUT_RANGE")) << testing::PrintToString(reasons);
  EXPECT_TRUE(AnyHas(reasons, "x2:INPUT_FROZEN")) << testing::PrintToString(reasons);
  const Csv ts = ReadCsv(out / "timeseries.csv");
  EXPECT_EQ(ts.rows.size(), static_cast<size_t>(kRows));
  EXPECT_EQ(ts.Column("q_y")[50], "bad");
  EXPECT_EQ(ts.Column("q_x2")[150], "frozen");
  ExpectCommandsFiniteInBounds(ts);
  ExpectLogCheck(out, kRows);
  EXPECT_EQ(server.Counts().NonReads(), 0u);
}

}  // namespace
}  // namespace hrsg
