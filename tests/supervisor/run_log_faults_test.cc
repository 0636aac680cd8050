// Logs that lose nothing (issue 9; reliability tests T31-T33, T36, T37):
// sequence numbers, output bytes independent of the writer policy, write and
// fsync errors injected through the file-layer seam, a stalled disk, the
// tolerant reader on every truncation of a file, strict JSON with non-finite
// values in every logged field.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "plant/csv_table.h"
#include "supervisor/log_reader.h"
#include "supervisor/loop.h"
#include "supervisor/manifest.h"
#include "supervisor/run_log.h"
#include "supervisor/runner.h"

namespace hrsg::supervisor {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string Read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

class LogFaults : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("hrsg_run_log_faults_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    SetFileOpsForTesting(nullptr);
    fs::remove_all(dir_);
  }
  fs::path dir_;
};

/// Writes `rows` deterministic rows (numbers, text with quotes/newlines, non-finite values).
void WriteRows(CsvStream& csv, int rows) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(515.0, 3.0);
  for (int i = 0; i < rows; ++i) {
    const double v = i % 97 == 0 ? kNaN : i % 89 == 0 ? -kInf : n(rng);
    csv.Num(i).Num(v).Str(i % 13 == 0 ? "quote \"x\",\nnewline" : "pi");
    csv.EndRow();
  }
}

TEST_F(LogFaults, RecordsCarrySequenceNumbersAndBytesDoNotDependOnTheWriterPolicy) {
  LogPolicy sync;
  sync.async = false;
  sync.flush_rows = 1;
  LogPolicy async_small;
  async_small.flush_rows = 7;
  async_small.flush_seconds = 0.001;
  std::vector<std::string> texts;
  for (const LogPolicy& p : {LogPolicy{}, sync, async_small}) {
    const fs::path f = dir_ / ("p" + std::to_string(texts.size()) + ".csv");
    CsvStream csv(f, {"t_s", "y_c", "active"}, p);
    WriteRows(csv, 5000);
    csv.Commit();
    EXPECT_EQ(csv.status().written, 5000u);
    EXPECT_EQ(csv.status().dropped, 0u);
    texts.push_back(Read(f));
  }
  EXPECT_EQ(texts[0], texts[1]);
  EXPECT_EQ(texts[0], texts[2]);
  const LogFileReport r = ReadLogFile(dir_ / "p0.csv");
  EXPECT_TRUE(r.has_seq);
  EXPECT_EQ(r.records, 5000u);
  EXPECT_EQ(r.first_seq, 1u);
  EXPECT_EQ(r.last_seq, 5000u);
  EXPECT_TRUE(r.gaps.empty());
  EXPECT_FALSE(r.truncated_tail);
  EXPECT_TRUE(r.Consistent());
  // The strict reader agrees, and seq is the data row number.
  const plant::CsvTable t = plant::CsvTable::Read((dir_ / "p0.csv").string());
  ASSERT_EQ(t.rows(), 5000u);
  EXPECT_EQ(t.names()[0], "seq");
  for (size_t i = 0; i < t.rows(); i += 499) EXPECT_EQ(t.Cell(i, 0), std::to_string(i + 1));
}

// ------------------------------------------------------------ the seam

struct Injector {
  static inline std::atomic<int> writes{0}, fail_after{-1}, err{ENOSPC}, fsync_err{0}, writes_after_failure{0};
  static inline std::atomic<bool> failed{false}, gate_closed{false};
  static inline std::string target;  // only paths containing this fail
  static inline std::atomic<int> target_fd{-1};
  static void Reset() {
    writes = 0;
    fail_after = -1;
    err = ENOSPC;
    fsync_err = 0;
    writes_after_failure = 0;
    failed = false;
    gate_closed = false;
    target_fd = -1;
  }
  static int Open(const char* path, int flags, int mode) {
    const int fd = PosixFileOps().open(path, flags, mode);
    if (std::string(path).find(target) != std::string::npos && fd >= 0) target_fd = fd;
    return fd;
  }
  static ssize_t Write(int fd, const void* data, std::size_t size) {
    if (fd == target_fd) {
      while (gate_closed) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      if (failed) ++writes_after_failure;
      if (fail_after >= 0 && writes++ >= fail_after) {
        failed = true;
        errno = err;
        return -1;
      }
    }
    return PosixFileOps().write(fd, data, size);
  }
  static int Fsync(int fd) {
    if (fd == target_fd && fsync_err != 0) {
      errno = fsync_err;
      return -1;
    }
    return PosixFileOps().fsync(fd);
  }
  static int Close(int fd) { return PosixFileOps().close(fd); }
};
const FileOps kInjected{Injector::Open, Injector::Write, Injector::Fsync, Injector::Close};

TEST_F(LogFaults, WriteErrorIsFatalForThatFileRecordedAndCountedNeverRetried) {
  for (int e : {ENOSPC, EIO}) {
    SCOPED_TRACE(e);
    Injector::Reset();
    Injector::target = "timeseries.csv";
    Injector::err = e;
    Injector::fail_after = 3;  // the header, then two batches succeed
    SetFileOpsForTesting(&kInjected);
    const std::uint64_t issues0 = LogIssueCount();
    const fs::path f = dir_ / "timeseries.csv";
    LogPolicy p;
    p.async = false;  // batches of exactly 100 rows, so the failure point is exact
    p.flush_rows = 100;
    CsvStream csv(f, {"t_s", "y_c", "active"}, p);
    CsvStream other(dir_ / "events.csv", {"t_s"}, p);  // a healthy file beside it
    // The "control loop": every EndRow returns, quickly, whatever the disk does.
    for (int i = 0; i < 3000; ++i) {
      csv.Num(i).Num(1.0).Str("pi");
      ASSERT_NO_THROW(csv.EndRow());
      other.Num(i);
      other.EndRow();
    }
    EXPECT_THROW(csv.Commit(), std::runtime_error);
    other.Commit();
    const LogStatus st = csv.status();
    EXPECT_TRUE(st.failed);
    EXPECT_NE(st.error.find(std::strerror(e)), std::string::npos) << st.error;
    EXPECT_EQ(st.records, 3000u);
    EXPECT_EQ(st.written + st.lost_to_error, st.records) << "every record is written or counted lost";
    EXPECT_EQ(st.written, 200u);
    EXPECT_EQ(Injector::writes_after_failure.load(), 0) << "no retry on a failed file";
    EXPECT_GT(LogIssueCount(), issues0);
    // The partial file is kept as evidence and parses up to the failure; no final file.
    EXPECT_FALSE(fs::exists(f));
    const LogFileReport r = ReadLogFile(dir_ / "timeseries.csv.partial");
    EXPECT_TRUE(r.Consistent());
    EXPECT_EQ(r.records, 200u);
    // The error record is strict JSON.
    bool found = false;
    std::ifstream is(dir_ / "log_issues.jsonl");
    for (std::string l; std::getline(is, l);) {
      const nlohmann::json j = nlohmann::json::parse(l);
      if (j.at("type") == "ERROR" && j.at("file") == "timeseries.csv") {
        found = true;
        EXPECT_EQ(j.at("errno"), e);
        EXPECT_EQ(j.at("first_lost_seq"), 201);
      }
    }
    EXPECT_TRUE(found);
    EXPECT_EQ(ReadLogFile(dir_ / "events.csv").records, 3000u);
    SetFileOpsForTesting(nullptr);
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
}

TEST_F(LogFaults, FsyncErrorOnCommitIsFatalAndTheFileIsNotRenamed) {
  Injector::Reset();
  Injector::target = "kpis_like.csv";
  Injector::fsync_err = EIO;
  SetFileOpsForTesting(&kInjected);
  CsvStream csv(dir_ / "kpis_like.csv", {"a"});
  csv.Num(1.0);
  csv.EndRow();
  try {
    csv.Commit();
    ADD_FAILURE() << "an fsync error was ignored";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("fsync"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir_ / "kpis_like.csv"));
  EXPECT_TRUE(fs::exists(dir_ / "kpis_like.csv.partial"));
  EXPECT_TRUE(csv.status().failed);
}

TEST_F(LogFaults, StalledDiskNeverBlocksTheLoopAndDropoutsAreCountedExactly) {
  Injector::Reset();
  Injector::target = "timeseries.csv";
  SetFileOpsForTesting(&kInjected);
  LogPolicy p;
  p.flush_rows = 10;
  p.queue_rows = 200;
  CsvStream csv(dir_ / "timeseries.csv", {"t_s", "y_c"}, p);  // header written before the stall
  Injector::gate_closed = true;                                // the disk stalls
  double worst_s = 0.0;
  for (int i = 0; i < 5000; ++i) {
    if (i == 4000) Injector::gate_closed = false;  // ... and recovers
    if (i >= 4000) std::this_thread::sleep_for(std::chrono::microseconds(20));
    const auto t0 = std::chrono::steady_clock::now();
    csv.Num(i).Num(515.0);
    csv.EndRow();
    worst_s = std::max(worst_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  csv.Commit();
  const LogStatus st = csv.status();
  EXPECT_LT(worst_s, 0.05) << "a row waited for the disk";
  EXPECT_GT(st.dropped, 3000u);
  ASSERT_FALSE(st.dropouts.empty());
  std::uint64_t sum = 0;
  for (const auto& d : st.dropouts) {
    sum += d.count;
    EXPECT_GE(d.duration_s, 0.0);
  }
  EXPECT_EQ(sum, st.dropped);
  EXPECT_EQ(st.written + st.dropped, 5000u);
  // The gaps in seq are exactly the dropped records, and DROPOUT records say so.
  const LogFileReport r = ReadLogFile(dir_ / "timeseries.csv");
  EXPECT_EQ(r.LostInside(), st.dropped);
  EXPECT_EQ(r.records, st.written);
  std::uint64_t reported = 0;
  std::ifstream is(dir_ / "log_issues.jsonl");
  for (std::string l; std::getline(is, l);) {
    const nlohmann::json j = nlohmann::json::parse(l);
    ASSERT_EQ(j.at("type"), "DROPOUT");
    reported += j.at("count").get<std::uint64_t>();
    EXPECT_TRUE(j.at("duration_s").is_number());
  }
  EXPECT_EQ(reported, st.dropped);
}

// ------------------------------------------------------------ tolerant reader

TEST_F(LogFaults, EveryTruncationOfALogParsesUpToTheFinalPartialRecord) {
  const fs::path f = dir_ / "events.csv";
  {
    CsvStream csv(f, {"t_s", "kind", "evidence"});
    for (int i = 0; i < 12; ++i) {
      csv.Num(i * 0.5).Str(i % 3 ? "switch" : "alarm").Str(i % 2 ? "{\"a\":[1,2],\n\"b\":\"x,y\"}" : "{}");
      csv.EndRow();
    }
    csv.Commit();
  }
  const std::string full = Read(f);
  const LogFileReport whole = ReadLogFile(f);
  ASSERT_EQ(whole.records, 12u);
  ASSERT_TRUE(whole.Consistent());
  std::uint64_t prev_records = 0;
  for (size_t cut = 0; cut <= full.size(); ++cut) {
    const fs::path p = dir_ / "cut.csv.partial";
    std::ofstream(p, std::ios::binary) << full.substr(0, cut);
    const LogFileReport r = ReadLogFile(p);
    ASSERT_TRUE(r.bad_lines.empty()) << "cut " << cut;
    ASSERT_TRUE(r.gaps.empty()) << "cut " << cut;
    const bool at_record_end = cut == full.size() || (cut > 0 && full[cut - 1] == '\n' && r.truncated_tail == false);
    if (cut > 0 && full[cut - 1] != '\n') {
      ASSERT_TRUE(r.truncated_tail) << "cut " << cut;
    }
    if (at_record_end && !r.header.empty()) {
      ASSERT_FALSE(r.truncated_tail);
    }
    ASSERT_GE(r.records, prev_records) << "records only grow with the prefix";
    ASSERT_LE(r.records, prev_records + 1);
    if (!r.header.empty() && r.records > 0) {
      ASSERT_EQ(r.last_seq, r.records);
    }
    prev_records = r.records;
  }
  EXPECT_EQ(prev_records, 12u);
}

// ------------------------------------------------------------ T37

TEST_F(LogFaults, NonFiniteValuesInEveryLoggedFieldKeepEveryLineStrictlyParseable) {
  RunOptions opt;
  opt.plant = "reduced";
  opt.out_dir = (dir_ / "run").string();
  Supervisor sup = MakeSupervisor(opt, 3, plant::ValveParams{}, {});
  {
    ControlLoop loop(sup, opt.out_dir, estimators::LeakEstimatorConfigFor("reduced"));
    loop.set_initial_command(0.5);
    const double bad[] = {kNaN, kInf, -kInf};
    for (int k = 0; k < 400; ++k) {
      plant::Measurements m{static_cast<double>(k), 515.0, 420.0, 480.0, 530.0, 65.0};
      plant::PlantOutputs truth{static_cast<double>(k), 515.0, 420.0, 480.0, 530.0, 65.0, 0.5, 0.0, 0.5};
      const double b = bad[k % 3];
      if (k % 50 >= 20 && k % 50 < 30) {  // 10 bad steps in 50, a different field each time
        switch ((k / 50) % 6) {
          case 0: m.y_c = b; break;
          case 1: m.x2_c = b; break;
          case 2: m.t_in_c = b; break;
          case 3: m.t_gt_c = b; break;
          case 4: m.steam_flow_kg_s = b; break;
          default: truth.leak_kg_s = b; truth.y_c = b; break;
        }
      }
      loop.Step(static_cast<double>(k), 1.0, k % 100 == 99 ? kNaN : 515.0, m, truth, std::nullopt);
    }
    RunResult res;
    loop.Finish(scenarios::KpiSpec{}, 1.0, res);
  }
  const fs::path run = opt.out_dir;
  // CSV: strict RFC 4180; every numeric-looking cell is a number or exactly NaN/Infinity/-Infinity.
  const plant::CsvTable ts = plant::CsvTable::Read((run / "timeseries.csv").string());
  ASSERT_EQ(ts.rows(), 400u);
  int non_finite = 0;
  const std::set<std::string> names{"NaN", "Infinity", "-Infinity"};
  for (size_t r = 0; r < ts.rows(); ++r)
    for (size_t c = 0; c < ts.names().size(); ++c) {
      const std::string& cell = ts.Cell(r, c);
      if (plant::ParseNumericToken(cell).value) continue;
      if (names.count(cell)) {
        ++non_finite;
        continue;
      }
      // Otherwise a text column (tuner id, status): never a C-library spelling of a non-finite number.
      for (const char* bad : {"nan", "inf", "-nan", "NAN", "INF"}) ASSERT_NE(cell, bad) << ts.Where(r, c);
    }
  EXPECT_GT(non_finite, 40) << "the injected values were logged";
  // JSON: every evidence cell of events.csv and kpis.json pass a strict parser.
  const plant::CsvTable ev = plant::CsvTable::Read((run / "events.csv").string());
  const size_t col = ev.Column("evidence");
  ASSERT_NE(col, plant::CsvTable::npos);
  for (size_t r = 0; r < ev.rows(); ++r)
    if (!ev.Cell(r, col).empty()) {
      ASSERT_TRUE(nlohmann::json::accept(ev.Cell(r, col))) << ev.Where(r, col) << ": " << ev.Cell(r, col);
    }
  ASSERT_TRUE(nlohmann::json::accept(Read(run / "kpis.json")));
  // The manifest writes a non-finite number as a string.
  scenarios::Scenario sc;
  sc.name = "nonfinite";
  sc.duration_s = 10.0;
  sc.kpi.band_c = kNaN;
  sc.kpi.from_s = kInf;
  const nlohmann::json m = nlohmann::json::parse(RunManifestJson(sc, opt));
  EXPECT_EQ(m.at("config").at("scenario").at("loaded").at("kpi").at("band_c"), "NaN");
  EXPECT_EQ(m.at("config").at("scenario").at("loaded").at("kpi").at("from_s"), "Infinity");
}

}  // namespace
}  // namespace hrsg::supervisor
