#pragma once
/// @file Progress of long work on stderr (issue 22 item 1): done/total, the
/// rate, the elapsed time and an estimate of the time left.
///
///   campaign: 12/1000 scripts (1.2 %), 0.452 scripts/s, elapsed 26 s, left 36 min 26 s
///
/// Two forms, chosen by whether the stream is a terminal:
///   - terminal: one line, rewritten in place with '\r' (at most every
///     kTerminalIntervalS, and always at the end), ended by a newline by
///     Finish (or by the destructor, so that an error starts on a fresh line);
///   - anything else (a file, a pipe, a CI log): a plain line at Start, then
///     one whenever kPlainIntervalS of wall time have passed since the last,
///     and a final line at Finish. A log then holds a few lines per minute,
///     not one per cell.
/// Progress never writes to stdout: a command's stdout stays its result.
///
/// Thread-safe: studies advance it from their OpenMP workers; every call
/// takes one mutex, held while the line is written. The clock is injectable
/// (seconds, monotonic) so the formatting and the estimate are tested
/// without waiting.

#include <functional>
#include <iosfwd>
#include <memory>
#include <mutex>
#include <string>

namespace hrsg::studies {

/// Plain form: a line every 10 s of wall time at most (a 9-minute campaign
/// logs about 55 lines; a 2-second one only its first and last).
inline constexpr double kPlainIntervalS = 10.0;
/// Terminal form: the line is redrawn at most every 0.25 s, fast enough to
/// look live, slow enough that a study of thousands of short cells does not
/// spend its time redrawing.
inline constexpr double kTerminalIntervalS = 0.25;

class Progress {
 public:
  /// Seconds on a monotonic clock; only differences are used.
  using Clock = std::function<double()>;

  /// `label` starts every line ("campaign", "lstm dataset"); `unit` names
  /// what is counted, plural ("scripts", "runs"). `terminal` picks the form
  /// (above); `clock` defaults to std::chrono::steady_clock.
  Progress(std::string label, std::string unit, std::ostream& out, bool terminal, Clock clock = {});
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  /// Begins (or begins again) counting towards `total` (>= 0) from 0 and
  /// stamps the start time; plain form: writes the first line.
  void Start(long total);
  /// `n` more done (from any thread); writes a line if the interval passed.
  void Advance(long n = 1);
  /// One more done that simulated `sim_days` days (a study's cell,
  /// studies/distributed.h): from then on every line also says the
  /// simulated days per wall-clock second (LineWithDays).
  void AdvanceDays(double sim_days);
  /// Sets the count done, and the total if `total` >= 0 (for work that
  /// reports its own count, and learns its total only once it has begun).
  void Set(long done, long total = -1);
  /// Writes the last line (the count as it is) and, on a terminal, the
  /// newline. Idempotent until the next Start.
  void Finish();

  /// One line, without '\r' or newline: "LABEL: DONE/TOTAL UNIT (P %),
  /// RATE UNIT/s, elapsed T, left T". The rate is done / elapsed (3
  /// significant digits, whole numbers from 100 on); the time
  /// left (total - done) / rate; both "-" until something is done and some
  /// time has passed. With total 0: "LABEL: DONE UNIT, elapsed T".
  static std::string Line(const std::string& label, const std::string& unit, long done, long total, double elapsed_s);
  /// Line(...) followed by ", D sim days/s" (3 significant digits; "-" until
  /// time has passed) when `sim_days` > 0; exactly Line(...) otherwise.
  static std::string LineWithDays(const std::string& label, const std::string& unit, long done, long total,
                                  double elapsed_s, double sim_days);
  /// "42 s", "12 min 05 s", "3 h 07 min" (rounded down to the unit shown).
  static std::string Duration(double seconds);

 private:
  void WriteLocked(bool final_line);  // mu_ held

  std::string label_, unit_;
  std::ostream& out_;
  bool terminal_;
  Clock clock_;
  std::mutex mu_;
  long done_{0}, total_{0};
  double sim_days_{0.0};
  double start_s_{0.0}, last_write_s_{0.0};
  size_t last_width_{0};     // terminal: the length of the line on screen
  bool open_line_{false};    // terminal: a line without its newline yet
  bool finished_{true};
};

/// A Progress on stderr (terminal form if stderr is a terminal, isatty), or
/// nullptr when `quiet`: the commands' `--quiet`.
std::unique_ptr<Progress> StderrProgress(std::string label, std::string unit, bool quiet);

/// Null-safe helpers for the studies, whose options carry a `Progress*`
/// that is null when nobody watches.
inline void ProgressStart(Progress* p, long total) {
  if (p) p->Start(total);
}
inline void ProgressAdvance(Progress* p) {
  if (p) p->Advance();
}
inline void ProgressFinish(Progress* p) {
  if (p) p->Finish();
}

}  // namespace hrsg::studies
