#include "studies/progress.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <sstream>

namespace hrsg::studies {
namespace {

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

Progress::Progress(std::string label, std::string unit, std::ostream& out, bool terminal, Clock clock)
    : label_(std::move(label)), unit_(std::move(unit)), out_(out), terminal_(terminal),
      clock_(clock ? std::move(clock) : Clock(SteadySeconds)) {}

Progress::~Progress() {
  // An exception left the study: end the rewritten line so that the error
  // message the command prints next starts on a line of its own.
  std::lock_guard<std::mutex> lock(mu_);
  if (open_line_) {
    out_ << '\n';
    out_.flush();
  }
}

std::string Progress::Duration(double s) {
  if (!std::isfinite(s) || s < 0.0) return "-";
  const long t = static_cast<long>(std::floor(s));
  std::ostringstream os;
  if (t < 60) {
    os << t << " s";
  } else if (t < 3600) {
    os << t / 60 << " min " << std::setw(2) << std::setfill('0') << t % 60 << " s";
  } else {
    os << t / 3600 << " h " << std::setw(2) << std::setfill('0') << (t % 3600) / 60 << " min";
  }
  return os.str();
}

std::string Progress::Line(const std::string& label, const std::string& unit, long done, long total, double elapsed_s) {
  std::ostringstream os;
  os << label << ": " << done;
  if (total <= 0) {
    os << " " << unit << ", elapsed " << Duration(elapsed_s);
    return os.str();
  }
  os << "/" << total << " " << unit << " (" << std::fixed << std::setprecision(1)
     << 100.0 * static_cast<double>(done) / static_cast<double>(total) << " %), " << std::defaultfloat;
  // A rate needs both a count and a time; before that, nothing honest can be said.
  const bool known = done > 0 && elapsed_s > 0.0;
  const double rate = known ? static_cast<double>(done) / elapsed_s : 0.0;
  if (known && rate >= 100.0) os << std::fixed << std::setprecision(0) << rate << std::defaultfloat << " " << unit << "/s";
  else if (known) os << std::setprecision(3) << rate << " " << unit << "/s";
  else os << "- " << unit << "/s";
  os << ", elapsed " << Duration(elapsed_s) << ", left ";
  // (total - done) / rate, written so that whole numbers stay exact.
  if (known) os << Duration(static_cast<double>(std::max(0L, total - done)) * elapsed_s / static_cast<double>(done));
  else os << "-";
  return os.str();
}

std::string Progress::LineWithDays(const std::string& label, const std::string& unit, long done, long total,
                                   double elapsed_s, double sim_days) {
  std::string line = Line(label, unit, done, total, elapsed_s);
  if (!(sim_days > 0.0)) return line;
  std::ostringstream os;
  os << ", ";
  if (elapsed_s > 0.0) os << std::setprecision(3) << sim_days / elapsed_s;
  else os << "-";
  os << " sim days/s";
  return line + os.str();
}

void Progress::Start(long total) {
  std::lock_guard<std::mutex> lock(mu_);
  total_ = std::max(0L, total);
  done_ = 0;
  sim_days_ = 0.0;
  start_s_ = clock_();
  last_write_s_ = start_s_;
  finished_ = false;
  WriteLocked(false);
}

void Progress::Advance(long n) {
  std::lock_guard<std::mutex> lock(mu_);
  done_ += n;
  const double now = clock_();
  if (now - last_write_s_ >= (terminal_ ? kTerminalIntervalS : kPlainIntervalS)) WriteLocked(false);
}

void Progress::AdvanceDays(double sim_days) {
  std::lock_guard<std::mutex> lock(mu_);
  ++done_;
  sim_days_ += sim_days;
  const double now = clock_();
  if (now - last_write_s_ >= (terminal_ ? kTerminalIntervalS : kPlainIntervalS)) WriteLocked(false);
}

void Progress::Set(long done, long total) {
  std::lock_guard<std::mutex> lock(mu_);
  done_ = done;
  if (total >= 0) total_ = total;
  const double now = clock_();
  if (now - last_write_s_ >= (terminal_ ? kTerminalIntervalS : kPlainIntervalS)) WriteLocked(false);
}

void Progress::Finish() {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  WriteLocked(true);
  finished_ = true;
}

void Progress::WriteLocked(bool final_line) {
  const double now = clock_();
  last_write_s_ = now;
  const std::string line = LineWithDays(label_, unit_, done_, total_, now - start_s_, sim_days_);
  if (terminal_) {
    // Pad over the rest of a longer previous line.
    out_ << '\r' << line;
    if (line.size() < last_width_) out_ << std::string(last_width_ - line.size(), ' ');
    last_width_ = line.size();
    open_line_ = !final_line;
    if (final_line) out_ << '\n';
  } else {
    out_ << line << '\n';
  }
  out_.flush();
}

std::unique_ptr<Progress> StderrProgress(std::string label, std::string unit, bool quiet) {
  if (quiet) return nullptr;
  return std::make_unique<Progress>(std::move(label), std::move(unit), std::cerr, ::isatty(STDERR_FILENO) == 1);
}

}  // namespace hrsg::studies
