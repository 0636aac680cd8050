#include "supervisor/replay.h"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "estimators/leak_estimator.h"
#include "formats/evidence.h"
#include "supervisor/loop.h"
#include "supervisor/manifest.h"
#include "supervisor/run_log.h"

namespace hrsg::supervisor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string Where(const std::string& path, size_t line) { return path + ":" + std::to_string(line); }

// ---- Checking and aligning: what each row makes the loop do.

/// A data-quality event of the recording (data_rejected, data_gap, data_invalid).
struct DataEvent {
  double t_s;
  const char* kind;
  std::string reason, detail;
};

/// The steps "hold" makes over a gap: no sample on any channel.
struct HeldSteps {
  long count;
  double r_c, u_kg_s;  ///< the setpoint of the last valid row, the last recorded command
};

/// The step on one row's values.
struct RowStep {
  double t_row_s;
  bool regular_axis;  ///< "skip" after the first step: one dt after the previous step, not at t_row_s
  std::optional<double> initial_command;  ///< the first step: the command before it
  plant::Measurements m;
  double r_c, u_kg_s;
  std::optional<double> leak_true_kg_s;
  InputPresence present;
  bool invalid;  ///< its measurements are flagged invalid
};

/// What one row makes the loop do, in this order.
struct RowPlan {
  std::optional<DataEvent> time_event;  ///< the row rejected, or a gap before it
  std::optional<HeldSteps> hold;        ///< the gap held
  std::optional<DataEvent> invalid;     ///< bad cells in the row
  std::optional<RowStep> step;          ///< the row evaluated
};

/// Checks every row against the ones before it (time order, gaps, bad
/// cells) as the gap policy says and places it on the regular time axis;
/// counts rows, gaps and cells in `st`. Knows nothing of the loop.
class RowAligner {
 public:
  /// `cols` names the column of each role; `path` is the recording's.
  RowAligner(const ReplayOptions& opt, double dt, const std::map<std::string, std::string>& cols, std::string path,
             ReplayStats& st)
      : opt_(opt), dt_(dt), cols_(cols), path_(std::move(path)), st_(st), last_r_(opt.setpoint_c) {}

  /// @throws std::runtime_error under "refuse" for a rejected row, a gap or
  /// a bad cell, before anything of the row is done.
  RowPlan Plan(const RecordedRow& row);

 private:
  /// The gap before `row`: its event, the steps "hold" makes over it.
  void PlanGap(const RecordedRow& row, RowPlan& p);
  /// The row's bad cells (setpoint `r` only from its own column): counted,
  /// and their event in `p`. Returns how many.
  int CheckCells(const RecordedRow& row, double r, RowPlan& p);

  const ReplayOptions& opt_;
  const double dt_;
  const std::map<std::string, std::string>& cols_;
  const std::string path_;
  ReplayStats& st_;
  double t_prev_{-std::numeric_limits<double>::infinity()};  // time of the last row not rejected
  bool started_{false};     // a row has been evaluated
  bool after_skip_{false};  // "skip": the next evaluated row follows a gap
  bool have_last_{false};   // a row with no bad cell has been evaluated
  double last_u_{kNaN}, last_r_;
};

RowPlan RowAligner::Plan(const RecordedRow& row) {
  RowPlan p;
  const double tr = row.t_s;
  // Backward or duplicate time: the row is rejected.
  if (!(tr > t_prev_)) {
    std::ostringstream os;
    os << Where(path_, row.line) << ": column '" << cols_.at("t") << "': time " << tr << " s is not after the previous row's " << t_prev_ << " s";
    if (opt_.gaps == GapPolicy::kRefuse) throw std::runtime_error(os.str());
    ++st_.rejected_rows;
    p.time_event = DataEvent{tr, "data_rejected", "time_not_increasing", os.str()};
    return p;
  }
  // Forward jump: a gap.
  if (started_ && tr - t_prev_ > dt_ * (1.0 + opt_.dt_tolerance)) PlanGap(row, p);
  // The row's values; a bad cell invalidates this step.
  const double r = row.r_c.value_or(opt_.setpoint_c);
  const int bad = CheckCells(row, r, p);
  if (bad > 0 && (opt_.gaps == GapPolicy::kSkip || !have_last_ || std::isnan(row.u_kg_s))) {
    t_prev_ = tr;
    return p;  // a step with no valid command to record cannot be evaluated
  }
  RowStep s{.t_row_s = tr,
            .regular_axis = started_ && opt_.gaps == GapPolicy::kSkip,
            .initial_command = std::nullopt,
            .m = row.m,
            .r_c = std::isnan(r) ? last_r_ : r,
            .u_kg_s = row.u_kg_s,
            .leak_true_kg_s = row.leak_true_kg_s,
            .present = AllPresent(),
            .invalid = bad > 0};
  if (!started_) {
    // The command before the first row: the run's own record of it if present.
    const double u0 = row.u_prev_kg_s.value_or(kNaN);
    s.initial_command = std::isfinite(u0) ? u0 : row.u_kg_s;
    started_ = true;
  }
  if (after_skip_) s.present.fill(false);
  after_skip_ = false;
  if (bad == 0) {
    have_last_ = true;
    last_r_ = r;
  }
  last_u_ = row.u_kg_s;
  t_prev_ = tr;
  p.step = s;
  return p;
}

void RowAligner::PlanGap(const RecordedRow& row, RowPlan& p) {
  const double tr = row.t_s;
  const double missing_d = std::round((tr - t_prev_) / dt_) - 1.0;
  const long held_steps = static_cast<long>(std::min(missing_d, static_cast<double>(opt_.max_hold_steps)));
  std::ostringstream os;
  os << Where(path_, row.line) << ": gap of " << (tr - t_prev_) << " s (" << missing_d << " missing steps of "
     << dt_ << " s)";
  if (opt_.gaps == GapPolicy::kHold && missing_d > static_cast<double>(opt_.max_hold_steps))
    os << "; held " << held_steps << " steps (max_hold_steps), then resumed at the next row";
  if (opt_.gaps == GapPolicy::kRefuse) throw std::runtime_error(os.str());
  ++st_.gaps;
  st_.gap_steps += opt_.gaps == GapPolicy::kHold ? held_steps : static_cast<long>(std::min(missing_d, 1e15));
  p.time_event = DataEvent{t_prev_ + dt_, "data_gap", opt_.gaps == GapPolicy::kHold ? "gap_hold" : "gap_skip",
                           os.str()};
  if (opt_.gaps == GapPolicy::kHold && have_last_) p.hold = HeldSteps{held_steps, last_r_, last_u_};
  // Skip: the row after the jump is evaluated on the regular time axis,
  // but flagged GAP (its channels must prove themselves again).
  if (opt_.gaps == GapPolicy::kSkip) after_skip_ = true;
}

int RowAligner::CheckCells(const RecordedRow& row, double r, RowPlan& p) {
  int bad = 0;
  std::string bad_cols;
  for (auto [role, v] : {std::pair{"y", row.m.y_c}, std::pair{"x2", row.m.x2_c}, std::pair{"t_in", row.m.t_in_c},
                         std::pair{"tgt", row.m.t_gt_c}, std::pair{"steam_flow", row.m.steam_flow_kg_s},
                         std::pair{"u", row.u_kg_s}, std::pair{"r", r}}) {
    if (std::isnan(v) && (std::string(role) != "r" || row.r_c)) {
      ++bad;
      bad_cols += (bad_cols.empty() ? "" : ",") + cols_.at(role);
    }
  }
  if (bad == 0) return 0;
  st_.invalid_cells += bad;
  std::ostringstream os;
  os << Where(path_, row.line) << ": invalid cell(s) in column(s) " << bad_cols;
  if (opt_.gaps == GapPolicy::kRefuse) throw std::runtime_error(os.str());
  p.invalid = DataEvent{row.t_s, "data_invalid", opt_.gaps == GapPolicy::kHold ? "invalid_hold" : "invalid_skip",
                        os.str()};
  return bad;
}

// ---- Stepping: the loop over the rows' plans.

/// Runs each row's plan through the loop on the nominal dt, with no plant
/// (the true values are NaN but for a recorded leak and a recorded true y);
/// counts the steps in `st`, and the steps the estimator was offered and
/// rejected.
class ReplayStepper {
 public:
  ReplayStepper(ControlLoop& loop, double dt, ReplayStats& st) : loop_(loop), dt_(dt), st_(st) {
    truth_.y_c = truth_.x2_c = truth_.t_in_c = truth_.t_gt_c = truth_.steam_flow_kg_s = kNaN;
    truth_.valve_flow_kg_s = truth_.spray_kg_s = truth_.leak_kg_s = kNaN;
  }

  /// `y_true_c`: the row's recorded true outlet temperature (a run's own
  /// y_c), NaN if the record has none: the KPIs are then those of the
  /// recorded run itself, not of its noisy, lagged measurement.
  void Apply(const RowPlan& p, double y_true_c) {
    if (p.time_event) Log(*p.time_event);
    if (p.hold) Hold(*p.hold);
    if (p.invalid) Log(*p.invalid);
    if (p.step) Step(*p.step, y_true_c);
  }

  /// A finite true leak was recorded on some row: the fault KPIs have ground truth.
  bool leak_truth_seen() const { return leak_truth_seen_; }
  double last_step_s() const { return t_step_; }

 private:
  void Log(const DataEvent& e) {
    loop_.AddEvent({e.t_s, e.kind, "", "", e.reason, formats::Evidence().Str("detail", e.detail).Text()});
  }

  /// No sample on any channel: the loop flags every channel GAP, the laws
  /// hold, nothing learns and the estimator freezes. Nothing is fabricated:
  /// the values are NaN and marked absent.
  void Hold(const HeldSteps& h) {
    plant::Measurements held;
    held.y_c = held.x2_c = held.t_in_c = held.t_gt_c = held.steam_flow_kg_s = kNaN;
    InputPresence none;
    none.fill(false);
    truth_.y_c = kNaN;
    for (long k = 0; k < h.count; ++k) {
      t_step_ += dt_;
      held.t_s = t_step_;
      loop_.Step(t_step_, dt_, h.r_c, held, truth_, h.u_kg_s, none);
      ++st_.steps;
      ++st_.invalid_steps;
    }
  }

  void Step(const RowStep& s, double y_true_c) {
    if (s.initial_command) loop_.set_initial_command(*s.initial_command);
    t_step_ = s.regular_axis ? t_step_ + dt_ : s.t_row_s;
    plant::Measurements m = s.m;
    m.t_s = t_step_;
    if (s.leak_true_kg_s) truth_.leak_kg_s = *s.leak_true_kg_s;
    if (std::isfinite(truth_.leak_kg_s)) leak_truth_seen_ = true;
    truth_.y_c = y_true_c;
    loop_.Step(t_step_, dt_, s.r_c, m, truth_, s.u_kg_s, s.present);
    ++st_.steps;
    if (s.invalid) ++st_.invalid_steps;
    // Offered: a step whose measurements the replay found valid and present
    // (not held, not flagged, not the first after a skipped gap). The
    // estimator rejecting most of these is what FinishReplay reports.
    const bool offered = !s.invalid && std::all_of(s.present.begin(), s.present.end(), [](bool b) { return b; });
    if (offered) {
      ++st_.estimator_offered_steps;
      if (loop_.estimator_output().status == estimators::EstimatorStatus::kInputInvalid)
        ++st_.estimator_rejected_steps;
    }
  }

  ControlLoop& loop_;
  const double dt_;
  ReplayStats& st_;
  plant::PlantOutputs truth_;
  double t_step_{0.0};  // time of the control step being evaluated
  bool leak_truth_seen_{false};
};

// ---- Setting up and finishing.

/// An older run's files (RunFolderOutputs: kpis.json, manifest.json, logs,
/// log_issues.jsonl, their .partial forms) go before anything else, but never
/// the input: a replay may read DIR/timeseries.csv of its own folder. `hrsg
/// replay` has checked the folder and removed the report already
/// (formats/output_folder.h); this keeps a library caller's folder as clean.
void RemoveOldOutputs(const std::string& path, const ReplayOptions& opt) {
  if (opt.out_dir.empty()) return;
  formats::RemoveOwnOutputs(opt.out_dir, RunFolderOutputs(), {path});
}

/// The gap options' ranges, checked before the recording is read.
void CheckGapOptions(const ReplayOptions& opt) {
  if (!(opt.dt_tolerance >= 0.0 && opt.dt_tolerance <= 1.0))
    throw std::invalid_argument("replay: dt_tolerance must be in [0, 1], got " + std::to_string(opt.dt_tolerance));
  if (opt.max_hold_steps < 0)
    throw std::invalid_argument("replay: max_hold_steps must be >= 0, got " + std::to_string(opt.max_hold_steps));
}

/// The supervisor, exactly as in a simulated run; the law's bounds are the
/// valve's range [0, 2] kg/s.
Supervisor MakeReplaySupervisor(const ReplayOptions& opt) {
  RunOptions ro;
  ro.policy = opt.policy;
  ro.source_dir = opt.source_dir;
  ro.supervisor = opt.supervisor;
  plant::ValveParams valve;
  return MakeSupervisor(ro, opt.seed, valve, ModelFor(opt.estimator_model, opt.source_dir, opt.supervisor.models));
}

/// The loop around `sup`, with the estimator's calibration and the input
/// fallback's settings of `opt`, writing to opt.out_dir. The estimator runs
/// at the record's period `dt` with the same mean time between false alarms
/// in seconds (estimators::ConfigForPeriod; docs/estimator.md "Records
/// sampled slower than the control step"); a period it cannot be adapted to
/// leaves its 1 s design, which rejects every sample: FinishReplay says so.
/// The period used is in st.estimator_period_s.
ControlLoop MakeReplayLoop(Supervisor& sup, const ReplayOptions& opt, double dt, ReplayStats& st) {
  estimators::FallbackConfig fallback;
  estimators::OutletSubstituteConfig substitute;
  ApplyFallbackSpec(opt.fallback, fallback, substitute);
  estimators::LeakEstimatorConfig est = estimators::LeakEstimatorConfigFor(opt.estimator_model);
  if (auto adapted = estimators::ConfigForPeriod(est, dt)) est = *adapted;
  st.estimator_period_s = est.residual.dt_s;
  return ControlLoop(sup, opt.out_dir, est, estimators::DefaultInputQualityConfig(), fallback, substitute);
}

/// The estimator rejected most of what it was offered: an event at the end
/// of the record and a warning. Rule: more than half of the offered steps
/// (ReplayStepper) rejected; a detector that saw less than half the record
/// cannot be read as "no leak".
void ReportEstimatorRejection(ControlLoop& loop, double t_end_s, double dt, ReplayStats& st) {
  if (st.estimator_offered_steps == 0 || 2 * st.estimator_rejected_steps <= st.estimator_offered_steps) return;
  const bool not_adapted = std::abs(st.estimator_period_s - dt) > 1e-9 * dt;
  std::ostringstream why;
  why << "the leak estimator rejected " << st.estimator_rejected_steps << " of " << st.estimator_offered_steps
      << " valid steps (estimator_status input_invalid): no leak alarm can be read from this replay";
  if (not_adapted)
    why << "; the record's period " << dt << " s is outside the " << estimators::kMinAdaptedPeriodS << ".."
        << estimators::kMaxAdaptedPeriodS << " s the estimator can be adapted to, so it kept its "
        << st.estimator_period_s << " s design";
  loop.AddEvent({t_end_s, "estimator_rejecting", "", "", not_adapted ? "period_not_adapted" : "inputs_rejected",
                 formats::Evidence()
                     .Int("offered_steps", st.estimator_offered_steps)
                     .Int("rejected_steps", st.estimator_rejected_steps)
                     .Num("record_period_s", dt)
                     .Num("estimator_period_s", st.estimator_period_s)
                     .Text()});
  st.warnings.push_back(why.str());
}

/// The replay's result: the KPIs and the logs the loop commits (kpis.json
/// last), with the data-quality counts. @throws std::runtime_error if no
/// step could be evaluated (nothing committed).
RunResult FinishReplay(const std::string& path, const ReplayOptions& opt, double dt, ReplayStats st,
                       ControlLoop& loop, const ReplayStepper& stepper) {
  if (st.steps == 0) throw std::runtime_error(path + ": no step could be evaluated");
  ReportEstimatorRejection(loop, stepper.last_step_s(), dt, st);
  st.kpi_window = opt.kpi_window;
  if (opt.kpi_window == "guessed") {
    std::ostringstream os;
    os << "KPI window guessed: from t = " << opt.kpi.from_s
       << " s on the record's time axis (no --kpi-start-s, no manifest.json of the recorded run)";
    st.warnings.push_back(os.str());
  }
  RunResult res;
  res.scenario = std::filesystem::path(path).filename().string();
  res.policy = opt.policy;
  res.plant = "replay";
  res.seed = opt.seed;
  res.steps = st.steps;
  res.replay = st;
  loop.Finish(res);
  res.fault.ground_truth = stepper.leak_truth_seen();
  return res;
}

}  // namespace

namespace {

/// The KPI window recorded in a manifest: a run's scenario's, or a replay's own.
scenarios::KpiSpec ManifestKpiWindow(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot read the manifest");
  nlohmann::json m;
  try {
    m = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(path.string() + ": not a manifest (invalid JSON: " + e.what() + ")");
  }
  const bool replay = m.is_object() && m.value("kind", std::string("run")) == "replay";
  const char* where = replay ? "config.kpi" : "config.scenario.loaded.kpi";
  auto number = [&](const nlohmann::json& j, const char* key) {
    if (!j.is_object() || !j.contains(key) || !j.at(key).is_number())
      throw std::runtime_error(path.string() + ": key '" + where + "." + key + "' missing or not a number");
    return j.at(key).get<double>();
  };
  const nlohmann::json* k = nullptr;
  try {
    k = replay ? &m.at("config").at("kpi") : &m.at("config").at("scenario").at("loaded").at("kpi");
  } catch (const nlohmann::json::exception&) {
    throw std::runtime_error(path.string() + ": key '" + where + "' missing (not a run or replay manifest?)");
  }
  scenarios::KpiSpec kpi;
  kpi.from_s = number(*k, "from_s");
  kpi.band_c = number(*k, "band_c");
  return kpi;
}

}  // namespace

ReplayKpiWindow ResolveReplayKpiWindow(const std::string& data_path, const std::string& manifest_path,
                                       std::optional<double> start_s, std::optional<double> band_c) {
  ReplayKpiWindow w;
  std::filesystem::path m = manifest_path;
  if (m.empty()) {
    const std::filesystem::path d(data_path);
    const std::filesystem::path beside = d.parent_path() / "manifest.json";
    std::error_code ec;
    if (d.filename() == "timeseries.csv" && std::filesystem::is_regular_file(beside, ec)) m = beside;
  }
  std::optional<scenarios::KpiSpec> recorded;
  if (!m.empty() && (!start_s || !band_c)) {
    recorded = ManifestKpiWindow(m);
    w.manifest_path = m.string();
  }
  if (start_s) {
    w.kpi.from_s = *start_s;
    w.source = "option";
  } else if (recorded) {
    w.kpi.from_s = recorded->from_s;
    w.source = "manifest";
  } else {
    w.kpi.from_s = 0.0;
    w.source = "guessed";
  }
  w.kpi.band_c = band_c ? *band_c : recorded ? recorded->band_c : 1.0;
  return w;
}

GapPolicy ParseGapPolicy(const std::string& s) {
  if (s == "hold") return GapPolicy::kHold;
  if (s == "skip") return GapPolicy::kSkip;
  if (s == "refuse") return GapPolicy::kRefuse;
  throw std::invalid_argument("unknown gap policy '" + s + "' (known: hold, skip, refuse)");
}

const char* ToString(GapPolicy g) {
  switch (g) {
    case GapPolicy::kHold: return "hold";
    case GapPolicy::kSkip: return "skip";
    case GapPolicy::kRefuse: return "refuse";
  }
  return "hold";
}

RunResult ReplayRecording(const std::string& path, const ReplayOptions& opt) {
  const auto wall0 = std::chrono::steady_clock::now();
  RemoveOldOutputs(path, opt);
  const std::map<std::string, std::string> cols = ColumnsByRole(opt.columns);
  CheckGapOptions(opt);
  // Streamed: rows are read, aligned and stepped one at a time; only the
  // first kNominalStepRows are read ahead (for the nominal step).
  RecordReader reader(path, cols, opt.time_format);
  const double dt = reader.NominalStep(opt.dt_s);
  Supervisor sup = MakeReplaySupervisor(opt);
  ReplayStats st;
  ControlLoop loop = MakeReplayLoop(sup, opt, dt, st);
  loop.set_kpi_window(opt.kpi, dt);
  // DIR/manifest.json: the data file's SHA-256 and every option, so that
  // `hrsg rerun DIR` repeats this replay bit for bit (T34, supervisor/manifest.h).
  WriteReplayManifest(path, opt);

  st.gap_policy = ToString(opt.gaps);
  RowAligner aligner(opt, dt, cols, reader.path(), st);
  ReplayStepper stepper(loop, dt, st);
  RecordedRow row;
  while (reader.Next(row)) {
    stepper.Apply(aligner.Plan(row), row.y_true_c.value_or(kNaN));
    if (opt.progress && reader.rows() % kProgressSteps == 0) opt.progress(reader.rows(), -1);
  }
  st.rows = reader.rows();
  if (opt.progress) opt.progress(st.rows, -1);

  RunResult res = FinishReplay(path, opt, dt, st, loop, stepper);
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return res;
}

}  // namespace hrsg::supervisor
