#include "supervisor/run_log.h"

#include "formats/evidence.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <stdexcept>
#include <system_error>

namespace hrsg::supervisor {
namespace {

int PosixOpen(const char* path, int flags, int mode) { return ::open(path, flags | O_CLOEXEC, mode); }
ssize_t PosixWrite(int fd, const void* data, std::size_t size) { return ::write(fd, data, size); }
int PosixFsync(int fd) { return ::fsync(fd); }
int PosixClose(int fd) { return ::close(fd); }
const FileOps kPosix{PosixOpen, PosixWrite, PosixFsync, PosixClose};

std::atomic<const FileOps*> g_ops{&kPosix};
std::mutex g_policy_mu;
LogPolicy g_policy;
std::atomic<std::uint64_t> g_issues{0};

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string ErrnoText(const char* what, int err) {
  std::string s = what;
  s += ": ";
  s += std::strerror(err);
  return s;
}

/// Writes all of `data` (retrying short writes and EINTR). Returns 0 or errno.
int WriteAll(const FileOps& ops, int fd, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ops.write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno ? errno : EIO;
    }
    if (n == 0) return EIO;
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return 0;
}

/// fsync of the folder holding `path`, so that a rename survives a crash. Returns 0 or errno.
int FsyncFolder(const FileOps& ops, const std::filesystem::path& path) {
  std::filesystem::path dir = path.parent_path();
  if (dir.empty()) dir = ".";
  const int fd = ops.open(dir.c_str(), O_RDONLY | O_DIRECTORY, 0);
  if (fd < 0) return errno ? errno : EIO;
  const int rc = ops.fsync(fd) == 0 ? 0 : (errno ? errno : EIO);
  ops.close(fd);
  return rc;
}

/// Writes one issue to stderr and, as one strict-JSON line, appends it to
/// DIR/log_issues.jsonl (best effort: the disk may be what failed).
void RecordIssue(const std::filesystem::path& dir, const std::string& json_line, const std::string& text) {
  g_issues.fetch_add(1);
  std::cerr << "hrsg: log: " << text << "\n";
  const std::string line = json_line + "\n";
  const FileOps& ops = CurrentFileOps();
  const std::filesystem::path issues = dir / "log_issues.jsonl";
  const int fd = ops.open(issues.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (fd < 0) return;
  WriteAll(ops, fd, line.data(), line.size());
  ops.close(fd);
}

/// The seq number a row starts with (0 if it has none).
std::uint64_t SeqOf(const std::string& row) {
  std::uint64_t seq = 0;
  std::from_chars(row.data(), row.data() + row.size(), seq);
  return seq;
}

int Errno() { return errno ? errno : EIO; }

}  // namespace

std::string LogIssueJson(const LogIssue& is) {
  const auto count = [](auto n) { return static_cast<std::int64_t>(n); };
  formats::Evidence j;
  j.Str("file", is.file).Str("type", is.type).Str("cause", is.cause);
  if (is.type == "DROPOUT") {
    j.Int("first_seq", count(is.first_lost_seq)).Int("count", count(is.records_lost)).Num("duration_s", is.duration_s);
  } else {
    if (!is.op.empty()) j.Str("op", is.op).Int("errno", is.err).Str("error", is.error);
    j.Str("kept_as", is.kept_as)
        .Int("records_kept", count(is.records_kept))
        .Str("replacement", is.replacement)
        .Int("first_lost_seq", count(is.first_lost_seq));
  }
  return j.Int("records_lost", count(is.records_lost)).Text();
}

std::filesystem::path LogSegmentPath(const std::filesystem::path& final_path, int index) {
  if (index <= 0) return final_path;
  const std::string ext = final_path.extension().string();
  const std::string stem = final_path.stem().string();
  return final_path.parent_path() / (stem + "." + std::to_string(index) + ext);
}

bool IsRunLogFileName(const std::string& filename) {
  if (filename == "log_issues.jsonl") return true;
  std::string_view n = filename;
  if (n.ends_with(".partial")) n.remove_suffix(8);
  else if (n.ends_with(kFailedSuffix)) n.remove_suffix(std::strlen(kFailedSuffix));
  for (std::string_view base : {std::string_view("timeseries."), std::string_view("events.")}) {
    if (!n.starts_with(base)) continue;
    std::string_view rest = n.substr(base.size());
    if (rest == "csv") return true;
    // NAME.k.csv with k >= 1 digits
    if (!rest.ends_with(".csv")) continue;
    rest.remove_suffix(4);
    if (!rest.empty() && rest.find_first_not_of("0123456789") == std::string_view::npos) return true;
  }
  return false;
}

void RemoveOldRunLogs(const std::filesystem::path& dir, const std::filesystem::path& keep) {
  std::error_code ec;
  if (dir.empty() || !std::filesystem::is_directory(dir, ec)) return;
  std::vector<std::filesystem::path> doomed;
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (IsRunLogFileName(it->path().filename().string()) && it->is_regular_file(ec)) doomed.push_back(it->path());
  for (const auto& p : doomed) {
    std::error_code e2;
    if (!keep.empty() && std::filesystem::equivalent(p, keep, e2)) continue;
    std::filesystem::remove(p, e2);
  }
}

const FileOps& PosixFileOps() { return kPosix; }
void SetFileOpsForTesting(const FileOps* ops) { g_ops.store(ops ? ops : &kPosix); }
const FileOps& CurrentFileOps() { return *g_ops.load(); }

void SetDefaultLogPolicy(const LogPolicy& policy) {
  std::lock_guard lock(g_policy_mu);
  g_policy = policy;
}
LogPolicy DefaultLogPolicy() {
  std::lock_guard lock(g_policy_mu);
  return g_policy;
}

std::uint64_t LogIssueCount() { return g_issues.load(); }

// ---------------------------------------------------------------- CsvStream

CsvStream::CsvStream(const std::filesystem::path& final_path, const std::vector<std::string>& header)
    : CsvStream(final_path, header, DefaultLogPolicy()) {}

CsvStream::CsvStream(const std::filesystem::path& final_path, const std::vector<std::string>& header,
                     const LogPolicy& policy)
    : final_path_(final_path),
      seg_path_(final_path),
      partial_path_(final_path.string() + ".partial"),
      policy_(policy),
      ops_(&CurrentFileOps()),
      width_(header.size() + 1) {
  if (policy_.flush_rows == 0) policy_.flush_rows = 1;
  if (policy_.queue_rows < policy_.flush_rows) policy_.queue_rows = policy_.flush_rows;
  if (policy_.max_replacement_files < 0) policy_.max_replacement_files = 0;
  head_ = "seq";
  for (const auto& h : header) {
    head_ += ',';
    line_.clear();
    cells_ = 1;  // Str() must not add a leading comma
    Str(h);
    head_ += line_.substr(1);
  }
  head_ += '\n';
  line_.clear();
  cells_ = 0;
  // The first file must open: a stream that cannot start is a configuration
  // error, refused before the first step (no replacement is tried).
  fd_ = ops_->open(partial_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd_ < 0) throw std::runtime_error("cannot open " + partial_path_.string() + " for writing: " + std::strerror(errno));
  // The header goes straight to the file: a file that exists has its header.
  if (const int err = WriteAll(*ops_, fd_, head_.data(), head_.size()); err != 0) {
    ops_->close(fd_);
    fd_ = -1;
    std::error_code ec;
    std::filesystem::remove(partial_path_, ec);
    throw std::runtime_error("write failed: " + partial_path_.string() + ": " + std::strerror(err));
  }
  seg_bytes_ = head_.size();
  status_.file = seg_path_.filename().string();
  if (policy_.async) writer_ = std::thread([this] { WriterLoop(); });
}

CsvStream::~CsvStream() {
  if (!finished_) Abort();
}

void CsvStream::Cell() {
  if (cells_ == 0) {
    // The record's sequence number, first.
    line_ += std::to_string(rows_ + 1);
    cells_ = 1;
  }
  line_ += ',';
  ++cells_;
}

CsvStream& CsvStream::Num(double v) {
  Cell();
  formats::AppendNumber(line_, v);
  return *this;
}

CsvStream& CsvStream::Str(std::string_view s) {
  Cell();
  formats::AppendCsvField(line_, s);
  return *this;
}

void CsvStream::EndRow() {
  if (cells_ != width_) {
    const size_t have = cells_ == 0 ? 0 : cells_ - 1;
    line_.clear();
    cells_ = 0;
    throw std::runtime_error(partial_path_.string() + ": row " + std::to_string(rows_ + 1) + " has " +
                             std::to_string(have) + " cells, header has " + std::to_string(width_ - 1));
  }
  line_ += '\n';
  ++rows_;
  cells_ = 0;
  std::string row;
  row.swap(line_);
  line_.reserve(row.size());
  Enqueue(std::move(row));
}

void CsvStream::Enqueue(std::string&& line) {
  std::unique_lock lock(mu_);
  ++status_.records;
  if (!status_.usable) {
    // No file left (every replacement failed): counted, reported on Sync().
    NoteUnreportedLoss(rows_);
    ++status_.lost_to_error;
    // Size rotation tries a new file when the rows lost would have filled
    // one, as Rotate() requests do: a log rotated by size alone (no caller
    // of Rotate) must not stay dead after one transient full disk.
    if (policy_.rotate_bytes > 0 && (lost_bytes_ += line.size()) >= policy_.rotate_bytes) {
      lost_bytes_ = 0;
      lock.unlock();
      Rotate();
    }
    return;
  }
  if (queue_.size() >= policy_.queue_rows) {
    // Full: drop the row rather than wait for the disk.
    const double now = Now();
    if (!in_dropout_) {
      in_dropout_ = true;
      dropout_t0_ = now;
      status_.dropouts.push_back({static_cast<std::uint64_t>(rows_), 0, 0.0});
    }
    Dropout& d = status_.dropouts.back();
    ++d.count;
    d.duration_s = now - dropout_t0_;
    ++status_.dropped;
    return;
  }
  // The queue has room again: a dropout is over (the writer thread records it).
  in_dropout_ = false;
  queue_.push_back(std::move(line));
  if (!policy_.async || !writer_.joinable()) {
    // Synchronous policy (or after Sync() stopped the writer: rows wait for Commit).
    if (!policy_.async && queue_.size() >= policy_.flush_rows) {
      std::vector<std::string> batch;
      batch.swap(queue_);
      queued_rotations_ = 0;
      lock.unlock();
      WriteBatch(batch);
      ReportDropouts(false);
    }
    return;
  }
  if (queue_.size() == policy_.flush_rows) cv_.notify_one();
}

// Under mu_. Rows still queued when the last file failed are counted by the
// writer after later rows were already counted by Enqueue: the issue names the
// smallest unreported lost seq, whichever order they were counted in.
void CsvStream::NoteUnreportedLoss(std::uint64_t seq) {
  if (status_.lost_to_error == reported_lost_ || seq < first_unreported_lost_seq_) first_unreported_lost_seq_ = seq;
}

void CsvStream::WriterLoop() {
  const auto period = std::chrono::duration<double>(policy_.flush_seconds > 0.0 ? policy_.flush_seconds : 1e9);
  std::vector<std::string> batch;
  std::unique_lock lock(mu_);
  while (true) {
    cv_.wait_for(lock, period,
                 [this] { return stop_ || queue_.size() >= policy_.flush_rows || queued_rotations_ > 0; });
    if (!queue_.empty()) {
      batch.swap(queue_);
      queued_rotations_ = 0;
      lock.unlock();
      WriteBatch(batch);
      batch.clear();
      ReportDropouts(false);
      lock.lock();
    }
    if (stop_ && queue_.empty()) return;
  }
}

// Runs in the one thread that writes (the writer thread; the caller's under
// the synchronous policy, on Sync() and on Commit()): fd_ and the segment
// state are touched only here, status_ under mu_.
void CsvStream::WriteBatch(std::vector<std::string>& batch) {
  const std::size_t n = batch.size();
  std::size_t i = 0;
  while (i < n) {
    if (batch[i].empty()) {
      // A Rotate() request: every row before it is written, none after it.
      RotateSegment();
      ++i;
      continue;
    }
    std::size_t j = i;
    if (policy_.rotate_bytes == 0) {
      while (j < n && !batch[j].empty()) ++j;
    } else {
      // The file reached the size with its last row: committed before this one.
      if (fd_ >= 0 && seg_records_ > 0 && seg_bytes_ >= policy_.rotate_bytes) RotateSegment();
      // Rows up to the one that makes the file reach the size (at least one).
      std::uint64_t bytes = seg_bytes_;
      do {
        bytes += batch[j++].size();
      } while (j < n && !batch[j].empty() && bytes < policy_.rotate_bytes);
    }
    WriteRows(batch, i, j);
    i = j;
  }
}

void CsvStream::WriteRows(const std::vector<std::string>& batch, std::size_t first, std::size_t last) {
  if (first >= last) return;
  const std::uint64_t n = last - first;
  const std::uint64_t seq0 = SeqOf(batch[first]);
  if (fd_ < 0) {
    std::lock_guard lock(mu_);
    NoteUnreportedLoss(seq0);
    status_.lost_to_error += n;
    return;
  }
  std::string buf;
  size_t total = 0;
  for (std::size_t k = first; k < last; ++k) total += batch[k].size();
  buf.reserve(total);
  for (std::size_t k = first; k < last; ++k) buf += batch[k];
  while (true) {
    const int err = WriteAll(*ops_, fd_, buf.data(), buf.size());
    if (err == 0) {
      if (seg_records_ == 0) seg_first_seq_ = seq0;
      seg_records_ += n;
      seg_bytes_ += buf.size();
      std::lock_guard lock(mu_);
      status_.written += n;
      return;
    }
    // The file failed: it is never written again. The rows are still here:
    // they go to the replacement, if one opens.
    if (!Replace("write", err, seq0, n)) return;
  }
}

void CsvStream::RotateSegment() {
  std::vector<LogIssue> raised;
  if (fd_ >= 0) {
    if (seg_records_ == 0) return;  // nothing in it yet: no empty files
    // 1. The file is made durable, closed and renamed into place. A failed
    //    fsync or close is a write error (T32): Replace() fails the file and
    //    its replacement is the next file.
    if (policy_.fsync && ops_->fsync(fd_) != 0) {
      Replace("fsync", Errno(), 0, 0);
      return;
    }
    if (ops_->close(fd_) != 0) {
      const int err = Errno();
      fd_ = -1;
      Replace("close", err, 0, 0);
      return;
    }
    fd_ = -1;
    const auto issue = [&](const char* cause, const char* op, int err, const std::filesystem::path& kept) {
      LogIssue is;
      is.type = "ERROR";
      is.cause = cause;
      is.op = op;
      is.err = err;
      is.error = std::strerror(err);
      is.file = seg_path_.filename().string();
      is.kept_as = kept.filename().string();
      is.records_kept = seg_records_;
      raised.push_back(std::move(is));
    };
    std::error_code ec;
    std::filesystem::rename(partial_path_, seg_path_, ec);
    if (ec) {
      issue(log_cause::kRenameError, "rename", ec.value(), partial_path_);
    } else if (policy_.fsync) {
      if (const int err = FsyncFolder(*ops_, seg_path_); err != 0)
        issue(log_cause::kFsyncError, "fsync_folder", err, seg_path_);
    }
    std::lock_guard lock(mu_);
    ++status_.rotations;
  } else {
    // No usable file since every replacement failed: the records lost so
    // far are reported, and a new file is tried with a new budget.
    ReportRemainingLoss();
  }
  // 2. The next file, header first, seq continuing; the T32 budget is per file.
  replacement_attempts_ = 0;
  const bool ok = TryOpenNext(raised) || OpenReplacement(raised);
  {
    std::lock_guard lock(mu_);
    status_.usable = ok;
    lost_bytes_ = 0;
    status_.file = ok ? seg_path_.filename().string() : std::string();
  }
  for (auto& r : raised) {
    r.replacement = ok ? seg_path_.filename().string() : std::string();
    Raise(std::move(r));
  }
}

int CsvStream::OpenSegment(const char** op) {
  seg_path_ = LogSegmentPath(final_path_, segment_);
  partial_path_ = seg_path_.string() + ".partial";
  *op = "open";
  fd_ = ops_->open(partial_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd_ < 0) return Errno();
  *op = "write";
  if (const int err = WriteAll(*ops_, fd_, head_.data(), head_.size()); err != 0) return err;
  seg_records_ = 0;
  seg_bytes_ = head_.size();
  return 0;
}

bool CsvStream::Replace(const char* op, int err, std::uint64_t pending_first_seq, std::uint64_t pending) {
  std::vector<LogIssue> raised;
  // 1. The failed file: closed, never written again, kept as NAME.failed.
  //    Its records are kept only if they are known durable: after a failed
  //    write, one fsync says so (it writes nothing); after a failed fsync
  //    they are not (the kernel may have dropped the dirty pages).
  LogIssue is;
  is.type = "ERROR";
  is.op = op;
  is.cause = std::strcmp(op, "fsync") == 0 ? log_cause::kFsyncError
             : std::strcmp(op, "close") == 0 ? log_cause::kCloseError
                                             : log_cause::kWriteError;
  is.err = err;
  is.error = std::strerror(err);
  is.file = seg_path_.filename().string();
  bool durable = std::strcmp(op, "fsync") != 0;
  if (fd_ >= 0) {  // (a failed close on rotation has closed it: fsynced before, durable)
    if (durable && policy_.fsync && seg_records_ > 0 && ops_->fsync(fd_) != 0) durable = false;
    ops_->close(fd_);
    fd_ = -1;
  }
  const std::filesystem::path failed = seg_path_.string() + kFailedSuffix;
  std::error_code ec;
  std::filesystem::rename(partial_path_, failed, ec);
  is.kept_as = (ec ? partial_path_ : failed).filename().string();
  is.records_kept = durable ? seg_records_ : 0;
  const std::uint64_t lost_kept = durable ? 0 : seg_records_;
  {
    std::lock_guard lock(mu_);
    status_.failed = true;
    if (status_.error.empty()) status_.error = ErrnoText(op, err);
    status_.failed_files.push_back(is.kept_as);
    status_.written -= lost_kept;
    status_.lost_to_error += lost_kept;
    reported_lost_ += lost_kept;
  }
  if (lost_kept > 0) is.first_lost_seq = seg_first_seq_;
  is.records_lost = lost_kept;
  raised.push_back(is);
  // 2. A replacement: the next file name, the header, the same seq numbers.
  //    An index is used up only by a file that exists: a failed open creates
  //    nothing, and the next attempt takes the same name, so the chain on
  //    disk has no missing index (log_reader.h). The bound counts attempts.
  const bool ok = OpenReplacement(raised);
  {
    std::lock_guard lock(mu_);
    status_.usable = ok;
    status_.file = ok ? seg_path_.filename().string() : std::string();
    if (!ok) {
      // The batch in hand is lost, and every later record (reported on Sync()).
      status_.lost_to_error += pending;
      reported_lost_ += pending;
    }
  }
  // Each failure of the chain names the file that finally took its place.
  for (auto& r : raised) r.replacement = ok ? seg_path_.filename().string() : std::string();
  if (!ok && pending > 0) {
    LogIssue& last = raised.front();
    if (last.records_lost == 0) last.first_lost_seq = pending_first_seq;
    last.records_lost += pending;
  }
  for (auto& r : raised) Raise(std::move(r));
  return ok;
}

bool CsvStream::OpenReplacement(std::vector<LogIssue>& raised) {
  while (replacement_attempts_ < policy_.max_replacement_files) {
    ++replacement_attempts_;
    if (TryOpenNext(raised)) return true;
  }
  return false;
}

bool CsvStream::TryOpenNext(std::vector<LogIssue>& raised) {
  ++segment_;
  const char* what = "open";
  const int e = OpenSegment(&what);
  if (e == 0) return true;
  if (fd_ < 0) --segment_;  // nothing was created under that name
  LogIssue r;
  r.type = "ERROR";
  r.op = what;
  r.cause = std::strcmp(what, "open") == 0 ? log_cause::kOpenError : log_cause::kWriteError;
  r.err = e;
  r.error = std::strerror(e);
  r.file = seg_path_.filename().string();
  if (fd_ >= 0) {
    ops_->close(fd_);
    fd_ = -1;
    std::error_code ec;
    std::filesystem::rename(partial_path_, seg_path_.string() + kFailedSuffix, ec);
    r.kept_as = ec ? partial_path_.filename().string() : seg_path_.filename().string() + kFailedSuffix;
    std::lock_guard lock(mu_);
    status_.failed_files.push_back(r.kept_as);
  }
  raised.push_back(std::move(r));
  return false;
}

void CsvStream::Raise(LogIssue issue) {
  std::string text = issue.file + ": ";
  if (issue.type == "DROPOUT") {
    text += "DROPOUT: " + std::to_string(issue.records_lost) + " records from seq " +
            std::to_string(issue.first_lost_seq) + " lost (writer queue full)";
  } else if (issue.cause == log_cause::kRenameError || issue.op == "fsync_folder") {
    text += ErrnoText(issue.op.c_str(), issue.err) + " on rotation (its " + std::to_string(issue.records_kept) +
            " records are kept in " + issue.kept_as + "; the log goes on in " +
            (issue.replacement.empty() ? std::string("no file: none could be opened") : issue.replacement) + ")";
  } else if (issue.cause == log_cause::kRecordsLost) {
    text += std::to_string(issue.records_lost) + " more records from seq " + std::to_string(issue.first_lost_seq) +
            " lost: no usable file left";
  } else {
    text += ErrnoText(issue.op.c_str(), issue.err) + " (file marked failed, kept as " +
            (issue.kept_as.empty() ? std::string("nothing") : issue.kept_as) + ", never written again; " +
            (issue.replacement.empty() ? std::string("no replacement could be opened")
                                       : "replaced by " + issue.replacement) +
            "; " + std::to_string(issue.records_lost) + " records lost)";
  }
  const std::string json = LogIssueJson(issue);
  {
    std::lock_guard lock(mu_);
    issues_.push_back(std::move(issue));
  }
  issue_count_.fetch_add(1, std::memory_order_release);
  RecordIssue(final_path_.parent_path(), json, text);
}

std::vector<LogIssue> CsvStream::issues(std::size_t first) const {
  std::lock_guard lock(mu_);
  if (first >= issues_.size()) return {};
  return {issues_.begin() + static_cast<std::ptrdiff_t>(first), issues_.end()};
}

void CsvStream::StopWriter() {
  if (writer_.joinable()) {
    {
      std::lock_guard lock(mu_);
      stop_ = true;
    }
    cv_.notify_one();
    writer_.join();
  }
  std::vector<std::string> rest;
  {
    std::lock_guard lock(mu_);
    rest.swap(queue_);
    queued_rotations_ = 0;
  }
  WriteBatch(rest);
}

void CsvStream::ReportDropouts(bool all) {
  std::vector<Dropout> todo;
  {
    std::lock_guard lock(mu_);
    const std::size_t closed = status_.dropouts.size() - ((in_dropout_ && !all) ? 1 : 0);
    for (; reported_dropouts_ < closed; ++reported_dropouts_) todo.push_back(status_.dropouts[reported_dropouts_]);
  }
  for (const Dropout& d : todo) {
    LogIssue is;
    is.type = "DROPOUT";
    is.cause = log_cause::kDropout;
    {
      std::lock_guard lock(mu_);
      is.file = status_.file.empty() ? seg_path_.filename().string() : status_.file;
    }
    is.first_lost_seq = d.first_seq;
    is.records_lost = d.count;
    is.duration_s = d.duration_s;
    Raise(std::move(is));
  }
}

void CsvStream::ReportRemainingLoss() {
  LogIssue is;
  {
    std::lock_guard lock(mu_);
    if (status_.lost_to_error <= reported_lost_) return;
    is.records_lost = status_.lost_to_error - reported_lost_;
    is.first_lost_seq = first_unreported_lost_seq_;
    reported_lost_ = status_.lost_to_error;
  }
  is.type = "ERROR";
  is.cause = log_cause::kRecordsLost;
  is.file = final_path_.filename().string();
  Raise(std::move(is));
}

LogStatus CsvStream::status() const {
  std::lock_guard lock(mu_);
  return status_;
}

void CsvStream::Sync() {
  if (finished_) throw std::runtime_error("CsvStream::Sync: " + final_path_.string() + " is already closed");
  StopWriter();
  ReportDropouts(true);
  // A failed fsync fails the file; its replacement (header only) is fsynced in turn.
  while (fd_ >= 0 && policy_.fsync && ops_->fsync(fd_) != 0) Replace("fsync", Errno(), 0, 0);
  ReportRemainingLoss();
}

void CsvStream::Commit() {
  Sync();
  finished_ = true;
  const LogStatus st = status();
  if (fd_ < 0)
    throw std::runtime_error("write failed: " + final_path_.string() + ": " + st.error + "; no usable file left (" +
                             std::to_string(st.failed_files.size()) + " failed files kept); " +
                             std::to_string(st.Lost()) + " of " + std::to_string(st.records) + " records lost");
  const int closed = ops_->close(fd_);
  const int close_err = Errno();
  fd_ = -1;
  if (closed != 0) {
    LogIssue is;
    is.type = "ERROR";
    is.cause = log_cause::kCloseError;
    is.op = "close";
    is.err = close_err;
    is.error = std::strerror(close_err);
    is.file = seg_path_.filename().string();
    is.kept_as = partial_path_.filename().string();
    {
      std::lock_guard lock(mu_);
      status_.failed = true;
      status_.usable = false;
      if (status_.error.empty()) status_.error = ErrnoText("close", close_err);
    }
    Raise(is);
    throw std::runtime_error("close failed: " + partial_path_.string() + ": " + std::strerror(close_err) +
                             "; the partial file is kept");
  }
  std::filesystem::rename(partial_path_, seg_path_);
  if (policy_.fsync) {
    if (const int err = FsyncFolder(*ops_, seg_path_); err != 0)
      throw std::runtime_error("fsync of the folder of " + seg_path_.string() + " failed: " + std::strerror(err));
  }
}

void CsvStream::Rotate() {
  if (finished_) return;
  std::unique_lock lock(mu_);
  queue_.emplace_back();  // the marker: a row is never empty (it ends with '\n')
  ++queued_rotations_;
  if (!policy_.async) {
    std::vector<std::string> batch;
    batch.swap(queue_);
    queued_rotations_ = 0;
    lock.unlock();
    WriteBatch(batch);
    ReportDropouts(false);
    return;
  }
  // The writer thread rotates (or, after Sync() stopped it, Commit() does).
  if (writer_.joinable()) cv_.notify_one();
}

void CsvStream::Abort() {
  finished_ = true;
  StopWriter();
  if (fd_ >= 0) {
    ops_->close(fd_);
    fd_ = -1;
    std::error_code ec;
    std::filesystem::remove(partial_path_, ec);
  }
}

void WriteFileAtomically(const std::filesystem::path& path, std::string_view text, Durability durability) {
  const FileOps& ops = CurrentFileOps();
  const std::filesystem::path partial = path.string() + ".partial";
  const int fd = ops.open(partial.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) throw std::runtime_error("cannot open " + partial.string() + " for writing: " + std::strerror(errno));
  int err = WriteAll(ops, fd, text.data(), text.size());
  const bool sync = durability == Durability::kPolicy && DefaultLogPolicy().fsync;
  if (err == 0 && sync && ops.fsync(fd) != 0) err = errno ? errno : EIO;
  if (ops.close(fd) != 0 && err == 0) err = errno ? errno : EIO;
  if (err != 0) {
    std::error_code ec;
    std::filesystem::remove(partial, ec);
    throw std::runtime_error("write failed: " + partial.string() + ": " + std::strerror(err));
  }
  std::filesystem::rename(partial, path);
  if (sync) {
    if (const int e = FsyncFolder(ops, path); e != 0)
      throw std::runtime_error("fsync of the folder of " + path.string() + " failed: " + std::strerror(e));
  }
}

}  // namespace hrsg::supervisor
