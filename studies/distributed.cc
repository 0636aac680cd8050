#include "studies/distributed.h"

#include <omp.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "formats/json_rule.h"
#include "studies/campaign.h"
#include "studies/cells.h"
#include "supervisor/manifest.h"
#include "supervisor/run_log.h"

#if HRSG_HAVE_MPI
#include <mpi.h>
#endif

namespace hrsg::studies {
namespace {

MpiWorld g_world;
CellAccounting g_accounting;

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// What rank 0 says if it is told to stop (SIGTERM: Open MPI aborting the job
// after a rank died, Slurm at the time limit) while cells run: a line naming
// them, kept ready in one of two buffers (the other being rewritten), so the
// handler only calls write(2).
constexpr size_t kLostBufferBytes = 4096;
char g_lost_text[2][kLostBufferBytes];
std::atomic<size_t> g_lost_len[2];
std::atomic<int> g_lost_current{-1};

extern "C" void OnTerminate(int sig) {
  const int k = g_lost_current.load();
  if (k >= 0) {
    const ssize_t n = ::write(STDERR_FILENO, g_lost_text[k], g_lost_len[k].load());
    (void)n;
  }
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

/// Keeps `text` ready for OnTerminate (cut at the buffer's size).
void SetLostText(const std::string& text) {
  const int next = g_lost_current.load() == 0 ? 1 : 0;
  const size_t n = std::min(text.size(), kLostBufferBytes);
  std::memcpy(g_lost_text[next], text.data(), n);
  g_lost_len[next].store(n);
  g_lost_current.store(next);
}

#if HRSG_HAVE_MPI
bool g_mpi_started = false;

/// Launched by mpirun (Open MPI), or by srun / another PMI launcher.
bool StartedByLauncher() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"})
    if (std::getenv(v) != nullptr) return true;
  return false;
}

// Message tags: a worker thread's request (carrying its last cell's result),
// rank 0's answer (the next cell, or -1: stop), a worker rank's last word.
constexpr int kTagRequest = 1;
constexpr int kTagTask = 2;
constexpr int kTagDone = 3;

/// A worker's request: the cell it finished (-1: none yet), its wall time,
/// whether it succeeded, then its text or error.
struct Request {
  std::int64_t index{-1};
  double busy_s{0.0};
  double rss_mib{0.0};
  bool ok{true};
  std::string text;
};

// The message: index, busy_s, rss_mib (native bytes: every rank runs the
// same binary), one byte ok, then the text.
constexpr size_t kHead = sizeof(std::int64_t) + 2 * sizeof(double) + 1;

std::string Pack(const Request& r) {
  std::string m(kHead, '\0');
  std::memcpy(m.data(), &r.index, sizeof r.index);
  std::memcpy(m.data() + 8, &r.busy_s, sizeof r.busy_s);
  std::memcpy(m.data() + 16, &r.rss_mib, sizeof r.rss_mib);
  m[24] = r.ok ? 1 : 0;
  return m + r.text;
}

Request Unpack(const std::string& m) {
  Request r;
  if (m.size() < kHead) throw std::runtime_error("RunCells: a worker's message is truncated");
  std::memcpy(&r.index, m.data(), sizeof r.index);
  std::memcpy(&r.busy_s, m.data() + 8, sizeof r.busy_s);
  std::memcpy(&r.rss_mib, m.data() + 16, sizeof r.rss_mib);
  r.ok = m[24] != 0;
  r.text = m.substr(kHead);
  return r;
}

#endif

std::string ReadWhole(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error(p.string() + ": cannot be read");
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

std::string ManifestText(const CellRunOptions& opt, const std::vector<CellSpec>& cells) {
  std::string all = opt.config + "\n";
  for (const auto& c : cells) all += c.stem + "\n";
  std::ostringstream os;
  os << "study = " << opt.study << "\nconfig_sha256 = " << supervisor::Sha256Hex(all) << "\ncells = " << cells.size()
     << "\n";
  return os.str();
}

/// The value of `key` in a manifest ("key = value" lines), or "".
std::string ManifestValue(const std::string& text, const std::string& key, int& line_no) {
  std::istringstream is(text);
  std::string line;
  line_no = 0;
  while (std::getline(is, line)) {
    ++line_no;
    if (line.rfind(key + " = ", 0) == 0) return line.substr(key.size() + 3);
  }
  line_no = 0;
  return "";
}

/// Checks OUT/cells against the study and reads the cells that have a file.
void LoadForResume(const std::filesystem::path& out_dir, const std::filesystem::path& dir, const CellRunOptions& opt,
                   const std::vector<CellSpec>& cells, std::vector<CellOutcome>& out, std::vector<bool>& have) {
  const std::filesystem::path manifest = out_dir / kStudyManifest;
  if (!std::filesystem::exists(manifest))
    throw std::runtime_error(opt.study + " --resume: " + manifest.string() +
                             " does not exist: there is no study of hrsg " + opt.study + " to resume in " +
                             opt.out_dir.string());
  const std::string want = ManifestText(opt, cells), got = ReadWhole(manifest);
  for (const char* key : {"study", "config_sha256", "cells"}) {
    int line_want = 0, line_got = 0;
    const std::string a = ManifestValue(want, key, line_want), b = ManifestValue(got, key, line_got);
    if (a != b)
      throw std::runtime_error(opt.study + " --resume: " + manifest.string() + ":" + std::to_string(line_got) +
                               ": key '" + key + "' is '" + b + "', this study's is '" + a +
                               "' (the cells are of another study or configuration; run without --resume)");
  }
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < cells.size(); ++i) index[cells[i].stem] = i;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    const std::filesystem::path p = e.path();
    if (p.extension() != ".json") continue;  // a .partial file of a killed write
    const auto it = index.find(p.stem().string());
    if (it == index.end())
      throw std::runtime_error(opt.study + " --resume: " + p.string() + " is not a cell of this study");
    std::string text = ReadWhole(p);
    if (!text.empty() && text.back() == '\n') text.pop_back();
    if (!nlohmann::ordered_json::accept(text))
      throw std::runtime_error(opt.study + " --resume: " + p.string() +
                               ": not a cell file (not JSON; remove it and --resume runs that cell again)");
    if (opt.check) try {
        opt.check(text, p.string());
      } catch (const std::exception& ex) {
        throw std::runtime_error(opt.study + " --resume: " + ex.what() +
                                 " (remove the file and --resume runs that cell again)");
      }
    out[it->second].text = std::move(text);
    have[it->second] = true;
  }
}

/// Everything RunCells shares between its threads (one mutex).
class Pool {
 public:
  Pool(const std::vector<CellSpec>& cells, const CellRunOptions& opt, std::filesystem::path dir, int ranks)
      : cells_(cells), opt_(opt), dir_(std::move(dir)), running_file_(dir_.empty() ? dir_ : opt.out_dir / kRunningCells),
        out_(cells.size()) {
    g_accounting = {};
    g_accounting.busy_s.assign(static_cast<size_t>(ranks), 0.0);
    g_accounting.cells.assign(static_cast<size_t>(ranks), 0);
  }

  std::vector<CellOutcome>& outcomes() { return out_; }

  /// Queues the cells not in `have`, longest first (ties in cell order).
  void Queue(const std::vector<bool>& have) {
    for (size_t i = 0; i < cells_.size(); ++i)
      if (!have[i]) queue_.push_back(i);
      else ++g_accounting.resumed;
    std::stable_sort(queue_.begin(), queue_.end(),
                     [this](size_t a, size_t b) { return cells_[a].sim_s > cells_[b].sim_s; });
  }
  size_t pending() const { return queue_.size(); }

  /// The next cell for `rank`, or -1; marks it running.
  std::int64_t Next(int rank) {
    std::lock_guard<std::mutex> lock(mu_);
    if (next_ >= queue_.size()) return -1;
    const size_t i = queue_[next_++];
    running_[i] = rank;
    WriteRunningLocked();
    return static_cast<std::int64_t>(i);
  }

  /// Cell `i` ended on `rank` after `busy_s`: its outcome recorded and, if
  /// it succeeded, its cell file committed.
  void Complete(size_t i, int rank, CellOutcome outcome, double busy_s) {
    std::string write_error;
    if (outcome.ok() && !dir_.empty()) try {
        WriteCell(dir_, cells_[i].stem, outcome.text);
      } catch (const std::exception& ex) {
        write_error = ex.what();
      }
    std::lock_guard<std::mutex> lock(mu_);
    out_[i] = std::move(outcome);
    if (!write_error.empty() && first_write_error_.empty()) first_write_error_ = write_error;
    running_.erase(i);
    WriteRunningLocked();
    g_accounting.busy_s[static_cast<size_t>(rank)] += busy_s;
    ++g_accounting.cells[static_cast<size_t>(rank)];
    g_accounting.sim_days += cells_[i].sim_s / 86400.0;
    if (opt_.progress) opt_.progress->AdvanceDays(cells_[i].sim_s / 86400.0);
  }

  /// Runs cells on this thread of `rank` until none is left.
  void RunLocal(const CellFunction& run, int rank) {
    for (std::int64_t i = Next(rank); i >= 0; i = Next(rank)) {
      const double t0 = Now();
      CellOutcome o;
      try {
        o.text = run(static_cast<size_t>(i));
      } catch (const std::exception& ex) {  // nothing may leave an OpenMP region
        o.error = ex.what();
        if (o.error.empty()) o.error = "failed";
      }
      o.rss_mib = ResidentMiB();
      Complete(static_cast<size_t>(i), rank, std::move(o), Now() - t0);
    }
  }

  /// The end: cells.running removed (nothing runs), a write error thrown.
  void Finish() {
    if (!running_file_.empty()) std::filesystem::remove(running_file_);
    if (!first_write_error_.empty()) throw std::runtime_error(opt_.study + ": " + first_write_error_);
  }

 private:
  void WriteRunningLocked() {
    if (dir_.empty()) return;
    std::string text, lost;
    for (const auto& [i, rank] : running_) {
      text += cells_[i].stem + " " + std::to_string(rank) + "\n";
      lost += (lost.empty() ? " " : ", ") + cells_[i].stem + " (rank " + std::to_string(rank) + ")";
    }
    SetLostText(running_.empty() ? std::string()
                                 : opt_.study + ": stopped with " + std::to_string(running_.size()) +
                                       " cells running, lost (--resume runs them again):" + lost + "\n");
    try {
      // Twice per cell under the pool's lock: renamed, not fsynced (it is a
      // diagnostic; --resume runs every missing cell whatever it says).
      supervisor::WriteFileAtomically(running_file_, text, supervisor::Durability::kNoSync);
    } catch (const std::exception& ex) {
      if (first_write_error_.empty()) first_write_error_ = ex.what();
    }
  }

  const std::vector<CellSpec>& cells_;
  const CellRunOptions& opt_;
  std::filesystem::path dir_, running_file_;
  std::vector<CellOutcome> out_;
  std::vector<size_t> queue_;
  size_t next_{0};
  std::map<size_t, int> running_;
  std::string first_write_error_;
  std::mutex mu_;
};

/// Reports the cells a stopped study lost (cells.running), on stderr.
void ReportLostCells(const std::filesystem::path& out_dir, const CellRunOptions& opt) {
  const std::filesystem::path p = out_dir / kRunningCells;
  if (!std::filesystem::exists(p)) return;
  std::istringstream is(ReadWhole(p));
  std::string stem, lost;
  int rank = 0, n = 0;
  while (is >> stem >> rank) {
    lost += (n++ ? ", " : " ") + stem + " (rank " + std::to_string(rank) + ")";
  }
  if (n > 0)
    std::cerr << opt.study << " --resume: " << n << " cell" << (n == 1 ? " was" : "s were")
              << " running when the study stopped and " << (n == 1 ? "is" : "are") << " run again:" << lost << "\n";
  std::filesystem::remove(p);
}

void WriteAccounting(const CellRunOptions& opt, int threads) {
  const CellAccounting& a = g_accounting;
  const int ranks = static_cast<int>(a.busy_s.size());
  if (opt.progress) {
    std::ostringstream os;
    os << opt.study << ": " << ranks << (ranks == 1 ? " rank" : " ranks") << " x " << threads << " threads, "
       << std::accumulate(a.cells.begin(), a.cells.end(), 0L) << " cells run, " << a.resumed << " resumed, "
       << std::setprecision(3) << a.sim_days << " simulated days in " << Progress::Duration(a.wall_s) << "; busy";
    for (int r = 0; r < ranks; ++r)
      os << (r ? ", " : " ") << "rank " << r << " " << std::fixed << std::setprecision(1) << a.busy_s[static_cast<size_t>(r)]
         << " s / " << a.cells[static_cast<size_t>(r)] << " cells" << std::defaultfloat;
    os << "; load imbalance (max/mean busy) " << std::setprecision(3) << a.imbalance() << "\n";
    std::cerr << os.str();
  }
  if (opt.out_dir.empty()) return;
  nlohmann::ordered_json j;
  j["study"] = opt.study;
  j["ranks"] = ranks;
  j["threads_per_rank"] = threads;
  j["cells_run"] = std::accumulate(a.cells.begin(), a.cells.end(), 0L);
  j["cells_resumed"] = a.resumed;
  j["wall_s"] = a.wall_s;
  j["simulated_days"] = a.sim_days;
  j["simulated_days_per_s"] = a.wall_s > 0.0 ? a.sim_days / a.wall_s : 0.0;
  j["busy_s"] = a.busy_s;
  j["cells_per_rank"] = a.cells;
  j["load_imbalance"] = formats::NumberJson(a.imbalance());
  supervisor::WriteFileAtomically(opt.out_dir / kAccountingFile, formats::DumpJson(j, 2) + "\n");
}

#if HRSG_HAVE_MPI
/// A worker rank: `threads` threads each asking rank 0 for cells until told
/// to stop; then the rank's last word, MPI's end and the process's.
[[noreturn]] void ServeAsWorker(const CellFunction& run, int threads) {
  std::mutex mpi_mu;  // MPI_THREAD_SERIALIZED: one thread in MPI at a time
#pragma omp parallel num_threads(threads)
  {
    Request done;
    for (;;) {
      const std::string msg = Pack(done);
      std::int64_t next = -1;
      {
        std::lock_guard<std::mutex> lock(mpi_mu);
        MPI_Send(msg.data(), static_cast<int>(msg.size()), MPI_CHAR, 0, kTagRequest, MPI_COMM_WORLD);
        MPI_Recv(&next, 1, MPI_INT64_T, 0, kTagTask, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      }
      if (next < 0) break;
      const double t0 = Now();
      done = {next, 0.0, 0.0, true, {}};
      try {
        done.text = run(static_cast<size_t>(next));
      } catch (const std::exception& ex) {
        done.ok = false;
        done.text = ex.what();
        if (done.text.empty()) done.text = "failed";
      }
      done.busy_s = Now() - t0;
      done.rss_mib = ResidentMiB();
    }
  }
  MPI_Send(nullptr, 0, MPI_CHAR, 0, kTagDone, MPI_COMM_WORLD);
  FinalizeMpi();
  std::exit(0);
}

/// Rank 0's scheduler (the main thread): answers every worker request with
/// the next cell (or -1), recording the result it carries, until every
/// worker rank has said it is done.
void Schedule(Pool& pool) {
  int done_ranks = 0;
  while (done_ranks < g_world.size - 1) {
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st);
    if (!flag) {
      // Open MPI's blocking receive spins; polling with a short sleep leaves
      // rank 0's core to its own cells.
      std::this_thread::sleep_for(std::chrono::microseconds(500));
      continue;
    }
    int count = 0;
    MPI_Get_count(&st, MPI_CHAR, &count);
    std::string msg(static_cast<size_t>(count), '\0');
    MPI_Recv(msg.data(), count, MPI_CHAR, st.MPI_SOURCE, st.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (st.MPI_TAG == kTagDone) {
      ++done_ranks;
      continue;
    }
    const Request r = Unpack(msg);
    if (r.index >= 0) {
      CellOutcome o;
      if (r.ok) o.text = r.text;
      else o.error = r.text;
      o.rss_mib = r.rss_mib;
      pool.Complete(static_cast<size_t>(r.index), st.MPI_SOURCE, std::move(o), r.busy_s);
    }
    const std::int64_t next = pool.Next(st.MPI_SOURCE);
    MPI_Send(&next, 1, MPI_INT64_T, st.MPI_SOURCE, kTagTask, MPI_COMM_WORLD);
  }
}
#endif

}  // namespace

void InitMpi(int* argc, char*** argv) {
#if HRSG_HAVE_MPI
  if (g_mpi_started || !StartedByLauncher()) return;
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_SERIALIZED, &provided);
  g_mpi_started = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &g_world.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &g_world.size);
  if (provided < MPI_THREAD_SERIALIZED && g_world.rank == 0)
    std::cerr << "hrsg: this MPI library does not allow threads to call it in turn (MPI_THREAD_SERIALIZED); "
                 "run with --threads 1\n";
  if (g_world.rank != 0 && std::freopen("/dev/null", "w", stdout) == nullptr)
    std::cerr << "hrsg: rank " << g_world.rank << ": cannot silence stdout\n";
#else
  (void)argc;
  (void)argv;
#endif
}

void FinalizeMpi() {
#if HRSG_HAVE_MPI
  if (!g_mpi_started) return;
  g_mpi_started = false;
  std::cout.flush();
  MPI_Finalize();
#endif
}

void AbortMpi(int status) {
#if HRSG_HAVE_MPI
  if (!g_mpi_started || g_world.size < 2) return;
  std::cout.flush();
  std::cerr.flush();
  MPI_Abort(MPI_COMM_WORLD, status);
#else
  (void)status;
#endif
}

MpiWorld World() { return g_world; }

double CellAccounting::imbalance() const {
  if (busy_s.empty()) return std::nan("");
  const double mean = std::accumulate(busy_s.begin(), busy_s.end(), 0.0) / static_cast<double>(busy_s.size());
  if (!(mean > 0.0)) return std::nan("");
  return *std::max_element(busy_s.begin(), busy_s.end()) / mean;
}

CellAccounting LastAccounting() { return g_accounting; }

std::vector<CellOutcome> RunCells(const std::vector<CellSpec>& cells, const CellFunction& run,
                                  const CellRunOptions& opt) {
  {
    std::set<std::string> stems;
    for (const auto& c : cells)
      if (!stems.insert(c.stem).second)
        throw std::invalid_argument(opt.study + ": two cells are named '" + c.stem + "'");
  }
  const int threads = opt.threads > 0 ? opt.threads : omp_get_max_threads();
#if HRSG_HAVE_MPI
  if (g_world.rank != 0) ServeAsWorker(run, threads);
#endif
  const double t0 = Now();
  std::filesystem::path dir;
  std::vector<CellOutcome> loaded(cells.size());
  std::vector<bool> have(cells.size(), false);
  // Rank 0 must answer the workers even if the study cannot start here
  // (a resume that does not match): they are told to stop, then it throws.
  std::exception_ptr setup_error;
  try {
    if (!opt.out_dir.empty()) {
      if (opt.resume) {
        dir = opt.out_dir / kCellsFolder;
        LoadForResume(opt.out_dir, dir, opt, cells, loaded, have);
        ReportLostCells(opt.out_dir, opt);
      } else {
        std::filesystem::remove(opt.out_dir / kRunningCells);
        dir = ResetCells(opt.out_dir);
        supervisor::WriteFileAtomically(opt.out_dir / kStudyManifest, ManifestText(opt, cells));
      }
      std::filesystem::remove(opt.out_dir / kAccountingFile);
    }
  } catch (...) {
    setup_error = std::current_exception();
  }
  Pool work(cells, opt, setup_error ? std::filesystem::path() : dir, g_world.size);
  if (!setup_error) {
    for (size_t i = 0; i < cells.size(); ++i)
      if (have[i]) work.outcomes()[i] = std::move(loaded[i]);
    work.Queue(have);
  } else {
    work.Queue(std::vector<bool>(cells.size(), true));  // nothing to hand out
  }
  if (opt.progress) {
    opt.progress->Start(static_cast<long>(work.pending()));
  }
  // Told to stop while cells run, rank 0 names them on stderr first.
  const auto previous_handler = opt.out_dir.empty() ? SIG_DFL : std::signal(SIGTERM, OnTerminate);
  if (g_world.size == 1) {
#pragma omp parallel num_threads(threads)
    work.RunLocal(run, 0);
  } else {
#if HRSG_HAVE_MPI
    // Thread 0 (the main thread, the only one to call MPI here) schedules;
    // the others run cells of their own.
#pragma omp parallel num_threads(threads + 1)
    {
      if (omp_get_thread_num() == 0) Schedule(work);
      else work.RunLocal(run, 0);
    }
#endif
  }
  if (!opt.out_dir.empty()) std::signal(SIGTERM, previous_handler);
  g_lost_current.store(-1);
  if (opt.progress) opt.progress->Finish();
  if (setup_error) std::rethrow_exception(setup_error);
  work.Finish();
  g_accounting.wall_s = Now() - t0;
  WriteAccounting(opt, threads);
  return std::move(work.outcomes());
}

}  // namespace hrsg::studies
