#include "supervisor/run_log.h"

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

void JsonEscape(std::string& out, std::string_view s) {
  out += '"';
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
      out += buf;
    } else {
      out += c;
    }
  }
  out += '"';
}

/// Records a DROPOUT or ERROR: stderr and one strict-JSON line appended to
/// DIR/log_issues.jsonl (best effort: the disk may be what failed).
void RecordIssue(const std::filesystem::path& file, const std::string& json_fields, const std::string& text) {
  g_issues.fetch_add(1);
  std::cerr << "hrsg: log: " << file.string() << ": " << text << "\n";
  std::string line = "{\"file\":";
  JsonEscape(line, file.filename().string());
  line += ',';
  line += json_fields;
  line += "}\n";
  const FileOps& ops = CurrentFileOps();
  const std::filesystem::path issues = file.parent_path() / "log_issues.jsonl";
  const int fd = ops.open(issues.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (fd < 0) return;
  WriteAll(ops, fd, line.data(), line.size());
  ops.close(fd);
}

}  // namespace

void AppendNumber(std::string& out, double v) {
  if (const char* name = NonFiniteName(v)) {
    out += name;
    return;
  }
  char buf[32];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  if (ec != std::errc()) {
    out += "NaN";
    return;
  }
  out.append(buf, ptr);
}

const char* NonFiniteName(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "Infinity" : "-Infinity";
  return nullptr;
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
      partial_path_(final_path.string() + ".partial"),
      policy_(policy),
      ops_(&CurrentFileOps()),
      width_(header.size() + 1) {
  if (policy_.flush_rows == 0) policy_.flush_rows = 1;
  if (policy_.queue_rows < policy_.flush_rows) policy_.queue_rows = policy_.flush_rows;
  fd_ = ops_->open(partial_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd_ < 0) throw std::runtime_error("cannot open " + partial_path_.string() + " for writing: " + std::strerror(errno));
  // The header goes straight to the file: a file that exists has its header.
  std::string head = "seq";
  for (const auto& h : header) {
    head += ',';
    line_.clear();
    cells_ = 1;  // Str() must not add a leading comma
    Str(h);
    head += line_.substr(1);
  }
  head += '\n';
  line_.clear();
  cells_ = 0;
  if (const int err = WriteAll(*ops_, fd_, head.data(), head.size()); err != 0) {
    ops_->close(fd_);
    fd_ = -1;
    std::error_code ec;
    std::filesystem::remove(partial_path_, ec);
    throw std::runtime_error("write failed: " + partial_path_.string() + ": " + std::strerror(err));
  }
  if (policy_.async) writer_ = std::thread([this] { WriterLoop(); });
}

CsvStream::~CsvStream() {
  if (fd_ >= 0) Abort();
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
  AppendNumber(line_, v);
  return *this;
}

CsvStream& CsvStream::Str(std::string_view s) {
  Cell();
  if (s.find_first_of(",\"\r\n") == std::string_view::npos) {
    line_ += s;
    return *this;
  }
  line_ += '"';
  for (char c : s) {
    if (c == '"') line_ += '"';
    line_ += c;
  }
  line_ += '"';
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
  if (status_.failed) {
    ++status_.lost_to_error;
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
  if (!policy_.async) {
    if (queue_.size() >= policy_.flush_rows) {
      std::vector<std::string> batch;
      batch.swap(queue_);
      lock.unlock();
      WriteBatch(batch);
      ReportDropouts(false);
    }
    return;
  }
  if (queue_.size() == policy_.flush_rows) cv_.notify_one();
}

void CsvStream::WriterLoop() {
  const auto period = std::chrono::duration<double>(policy_.flush_seconds > 0.0 ? policy_.flush_seconds : 1e9);
  std::vector<std::string> batch;
  std::unique_lock lock(mu_);
  while (true) {
    cv_.wait_for(lock, period, [this] { return stop_ || queue_.size() >= policy_.flush_rows; });
    if (!queue_.empty()) {
      batch.swap(queue_);
      lock.unlock();
      WriteBatch(batch);
      batch.clear();
      ReportDropouts(false);
      lock.lock();
    }
    if (stop_ && queue_.empty()) return;
  }
}

void CsvStream::WriteBatch(std::vector<std::string>& batch) {
  if (batch.empty()) return;
  {
    std::lock_guard lock(mu_);
    if (status_.failed) {
      status_.lost_to_error += batch.size();
      return;
    }
  }
  std::string buf;
  size_t total = 0;
  for (const auto& l : batch) total += l.size();
  buf.reserve(total);
  for (const auto& l : batch) buf += l;
  if (const int err = WriteAll(*ops_, fd_, buf.data(), buf.size()); err != 0) {
    Fail("write", err, batch.size());
    return;
  }
  std::lock_guard lock(mu_);
  status_.written += batch.size();
}

void CsvStream::Fail(const char* what, int err, std::uint64_t lost) {
  std::string text;
  std::uint64_t first_lost = 0;
  {
    std::lock_guard lock(mu_);
    status_.lost_to_error += lost;
    if (status_.failed) return;
    status_.failed = true;
    status_.error = ErrnoText(what, err);
    text = status_.error;
    first_lost = status_.written + status_.dropped + 1;
  }
  std::string j = "\"type\":\"ERROR\",\"op\":\"";
  j += what;
  j += "\",\"errno\":" + std::to_string(err) + ",\"error\":";
  JsonEscape(j, std::strerror(err));
  j += ",\"first_lost_seq\":" + std::to_string(first_lost);
  RecordIssue(final_path_, j, text + " (file marked failed; later records are counted as lost, not retried)");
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
    std::string j = "\"type\":\"DROPOUT\",\"first_seq\":" + std::to_string(d.first_seq) +
                    ",\"count\":" + std::to_string(d.count) + ",\"duration_s\":";
    AppendNumber(j, d.duration_s);
    RecordIssue(final_path_, j, "DROPOUT: " + std::to_string(d.count) + " records from seq " +
                                    std::to_string(d.first_seq) + " lost (writer queue full)");
  }
}

LogStatus CsvStream::status() const {
  std::lock_guard lock(mu_);
  return status_;
}

void CsvStream::Commit() {
  if (fd_ < 0) throw std::runtime_error("CsvStream::Commit: " + partial_path_.string() + " is not open");
  StopWriter();
  ReportDropouts(true);
  if (!status_.failed && policy_.fsync && ops_->fsync(fd_) != 0) Fail("fsync", errno ? errno : EIO, 0);
  const int closed = ops_->close(fd_);
  const int close_err = errno;
  fd_ = -1;
  if (closed != 0 && !status_.failed) Fail("close", close_err ? close_err : EIO, 0);
  const LogStatus st = status();
  if (st.failed)
    throw std::runtime_error("write failed: " + partial_path_.string() + ": " + st.error + "; " +
                             std::to_string(st.lost_to_error) + " of " + std::to_string(st.records) +
                             " records lost; the partial file is kept");
  std::filesystem::rename(partial_path_, final_path_);
  if (policy_.fsync) {
    if (const int err = FsyncFolder(*ops_, final_path_); err != 0)
      throw std::runtime_error("fsync of the folder of " + final_path_.string() + " failed: " + std::strerror(err));
  }
}

void CsvStream::Abort() {
  StopWriter();
  if (fd_ >= 0) ops_->close(fd_);
  fd_ = -1;
  std::error_code ec;
  std::filesystem::remove(partial_path_, ec);
}

void WriteFileAtomically(const std::filesystem::path& path, std::string_view text) {
  const FileOps& ops = CurrentFileOps();
  const std::filesystem::path partial = path.string() + ".partial";
  const int fd = ops.open(partial.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) throw std::runtime_error("cannot open " + partial.string() + " for writing: " + std::strerror(errno));
  int err = WriteAll(ops, fd, text.data(), text.size());
  const bool sync = DefaultLogPolicy().fsync;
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
