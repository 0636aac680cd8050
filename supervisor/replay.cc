#include "supervisor/replay.h"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <vector>

#include "formats/evidence.h"
#include "plant/csv_table.h"
#include "supervisor/loop.h"
#include "supervisor/manifest.h"
#include "supervisor/run_log.h"

namespace hrsg::supervisor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Parses a cell strictly: optional surrounding blanks, a complete number,
/// finite. Anything else (empty, "NaN", "1,5", text, 1e400) is NaN.
double ParseCell(const std::string& text) {
  size_t b = 0, e = text.size();
  while (b < e && (text[b] == ' ' || text[b] == '\t' || text[b] == '\r')) ++b;
  while (e > b && (text[e - 1] == ' ' || text[e - 1] == '\t' || text[e - 1] == '\r')) --e;
  if (b == e) return kNaN;
  const char* first = text.data() + b;
  if (*first == '+') ++first;
  double v = 0.0;
  auto [ptr, ec] = std::from_chars(first, text.data() + e, v);
  if (ec != std::errc() || ptr != text.data() + e || !std::isfinite(v)) return kNaN;
  return v;
}

std::string Where(const plant::CsvTable& t, size_t row) { return t.path() + ":" + std::to_string(t.FileLine(row)); }

}  // namespace

std::map<std::string, std::string> DefaultReplayColumns() {
  return {{"t", "t_s"},
          {"r", "r_c"},
          {"y", "y_meas_c"},
          {"x2", "x2_meas_c"},
          {"t_in", "t_in_meas_c"},
          {"tgt", "tgt_meas_c"},
          {"steam_flow", "steam_flow_meas_kg_s"},
          {"u", "u_cmd_kg_s"},
          {"u_prev", "u_prev_kg_s"},
          {"leak_true", "leak_true_kg_s"}};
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
  if (!opt.out_dir.empty()) {
    std::error_code ec;
    std::filesystem::remove(std::filesystem::path(opt.out_dir) / "kpis.json", ec);
    // An older run's logs and log_issues.jsonl too (as in RunScenario), but
    // never the input: a replay may read DIR/timeseries.csv of its own folder.
    RemoveOldRunLogs(opt.out_dir, path);
  }
  // ---- Columns by role; every required one must exist.
  auto cols = DefaultReplayColumns();
  for (const auto& [role, name] : opt.columns) {
    if (!cols.count(role)) {
      std::string known;
      for (const auto& [k, v] : cols) known += (known.empty() ? "" : ", ") + k;
      throw std::invalid_argument("replay: unknown column role '" + role + "' (known: " + known + ")");
    }
    cols[role] = name;
  }
  if (!(opt.dt_tolerance >= 0.0 && opt.dt_tolerance <= 1.0))
    throw std::invalid_argument("replay: dt_tolerance must be in [0, 1], got " + std::to_string(opt.dt_tolerance));
  if (opt.max_hold_steps < 0)
    throw std::invalid_argument("replay: max_hold_steps must be >= 0, got " + std::to_string(opt.max_hold_steps));
  const plant::CsvTable table = plant::CsvTable::Read(path);
  std::map<std::string, size_t> idx;
  for (const char* role : {"t", "y", "x2", "t_in", "tgt", "steam_flow", "u"}) {
    const size_t c = table.Column(cols[role]);
    if (c == plant::CsvTable::npos)
      throw std::runtime_error(path + ": missing column '" + cols[role] + "' (role " + role +
                               "; map it with --column " + role + "=NAME)");
    idx[role] = c;
  }
  for (const char* role : {"r", "u_prev", "leak_true"})
    if (const size_t c = table.Column(cols[role]); c != plant::CsvTable::npos) idx[role] = c;
  if (table.rows() < 2) throw std::runtime_error(path + ": needs at least 2 data rows, has " + std::to_string(table.rows()));

  // ---- Time axis: every row's time must be a number; the nominal step.
  std::vector<double> t(table.rows());
  for (size_t r = 0; r < table.rows(); ++r) {
    t[r] = ParseCell(table.Cell(r, idx["t"]));
    if (std::isnan(t[r]))
      throw std::runtime_error(Where(table, r) + ": column '" + cols["t"] + "': time is not a finite number: '" +
                               table.Cell(r, idx["t"]) + "'");
  }
  double dt = opt.dt_s;
  if (dt <= 0.0) {
    std::vector<double> diffs;
    for (size_t r = 1; r < t.size(); ++r)
      if (t[r] > t[r - 1]) diffs.push_back(t[r] - t[r - 1]);
    if (diffs.empty()) throw std::runtime_error(path + ": time never increases");
    std::nth_element(diffs.begin(), diffs.begin() + diffs.size() / 2, diffs.end());
    dt = diffs[diffs.size() / 2];
  }
  if (!(dt > 0.0) || !std::isfinite(dt)) throw std::runtime_error(path + ": cannot determine a positive time step");

  // ---- The supervisor and the loop, exactly as in a simulated run.
  RunOptions ro;
  ro.policy = opt.policy;
  ro.source_dir = opt.source_dir;
  ro.supervisor = opt.supervisor;
  plant::ValveParams valve;  // the law's bounds: the valve's range [0, 2] kg/s
  Supervisor sup = MakeSupervisor(ro, opt.seed, valve, ModelFor(opt.estimator_model, opt.source_dir));
  estimators::FallbackConfig fallback;
  estimators::OutletSubstituteConfig substitute;
  ApplyFallbackSpec(opt.fallback, fallback, substitute);
  ControlLoop loop(sup, opt.out_dir, estimators::LeakEstimatorConfigFor(opt.estimator_model),
                   estimators::DefaultInputQualityConfig(), fallback, substitute);
  // DIR/manifest.json: the data file's SHA-256 and every option, so that
  // `hrsg rerun DIR` repeats this replay bit for bit (T34, supervisor/manifest.h).
  WriteReplayManifest(path, opt);

  RunResult res;
  res.scenario = std::filesystem::path(path).filename().string();
  res.policy = opt.policy;
  res.plant = "replay";
  res.seed = opt.seed;
  ReplayStats st;
  st.rows = static_cast<long>(table.rows());
  st.gap_policy = ToString(opt.gaps);

  plant::PlantOutputs truth;
  truth.y_c = truth.x2_c = truth.t_in_c = truth.t_gt_c = truth.steam_flow_kg_s = kNaN;
  truth.valve_flow_kg_s = truth.spray_kg_s = truth.leak_kg_s = kNaN;

  bool have_last = false;
  double last_u = kNaN, last_r = opt.setpoint_c, t_prev = -std::numeric_limits<double>::infinity();
  double t_step = 0.0;  // time of the control step being evaluated
  bool started = false;
  bool after_skip = false;  // "skip": this row follows a gap

  auto event = [&](double at, const char* kind, const std::string& reason, const std::string& detail) {
    loop.AddEvent({at, kind, "", "", reason, formats::Evidence().Str("detail", detail).Text()});
  };

  for (size_t row = 0; row < table.rows(); ++row) {
    const double tr = t[row];
    // Backward or duplicate time: the row is rejected.
    if (!(tr > t_prev)) {
      std::ostringstream os;
      os << Where(table, row) << ": time " << tr << " s is not after the previous row's " << t_prev << " s";
      if (opt.gaps == GapPolicy::kRefuse) throw std::runtime_error(os.str());
      ++st.rejected_rows;
      event(tr, "data_rejected", "time_not_increasing", os.str());
      continue;
    }
    // Forward jump: a gap.
    if (started && tr - t_prev > dt * (1.0 + opt.dt_tolerance)) {
      const double missing_d = std::round((tr - t_prev) / dt) - 1.0;
      const long held_steps = static_cast<long>(std::min(missing_d, static_cast<double>(opt.max_hold_steps)));
      std::ostringstream os;
      os << Where(table, row) << ": gap of " << (tr - t_prev) << " s (" << missing_d << " missing steps of " << dt
         << " s)";
      if (opt.gaps == GapPolicy::kHold && missing_d > static_cast<double>(opt.max_hold_steps))
        os << "; held " << held_steps << " steps (max_hold_steps), then resumed at the next row";
      if (opt.gaps == GapPolicy::kRefuse) throw std::runtime_error(os.str());
      ++st.gaps;
      st.gap_steps += opt.gaps == GapPolicy::kHold ? held_steps : static_cast<long>(std::min(missing_d, 1e15));
      event(t_prev + dt, "data_gap", opt.gaps == GapPolicy::kHold ? "gap_hold" : "gap_skip", os.str());
      if (opt.gaps == GapPolicy::kHold && have_last) {
        // No sample on any channel: the loop flags every channel GAP, the laws
        // hold, nothing learns and the estimator freezes. Nothing is
        // fabricated: the values are NaN and marked absent.
        plant::Measurements held;
        held.y_c = held.x2_c = held.t_in_c = held.t_gt_c = held.steam_flow_kg_s = kNaN;
        InputPresence none;
        none.fill(false);
        for (long k = 0; k < held_steps; ++k) {
          t_step += dt;
          held.t_s = t_step;
          loop.Step(t_step, dt, last_r, held, truth, last_u, none);
          ++st.steps;
          ++st.invalid_steps;
        }
      }
      // Skip: the row after the jump is evaluated on the regular time axis,
      // but flagged GAP (its channels must prove themselves again).
      if (opt.gaps == GapPolicy::kSkip) after_skip = true;
    }
    // The row's values; a bad cell invalidates this step.
    auto cell = [&](const char* role) { return ParseCell(table.Cell(row, idx[role])); };
    plant::Measurements m;
    m.y_c = cell("y");
    m.x2_c = cell("x2");
    m.t_in_c = cell("t_in");
    m.t_gt_c = cell("tgt");
    m.steam_flow_kg_s = cell("steam_flow");
    const double u = cell("u");
    const double r = idx.count("r") ? cell("r") : opt.setpoint_c;
    int bad = 0;
    std::string bad_cols;
    for (auto [role, v] : {std::pair{"y", m.y_c}, std::pair{"x2", m.x2_c}, std::pair{"t_in", m.t_in_c},
                           std::pair{"tgt", m.t_gt_c}, std::pair{"steam_flow", m.steam_flow_kg_s},
                           std::pair{"u", u}, std::pair{"r", r}}) {
      if (std::isnan(v) && (std::string(role) != "r" || idx.count("r"))) {
        ++bad;
        bad_cols += (bad_cols.empty() ? "" : ",") + cols[role];
      }
    }
    if (bad > 0) {
      st.invalid_cells += bad;
      std::ostringstream os;
      os << Where(table, row) << ": invalid cell(s) in column(s) " << bad_cols;
      if (opt.gaps == GapPolicy::kRefuse) throw std::runtime_error(os.str());
      event(tr, "data_invalid", opt.gaps == GapPolicy::kHold ? "invalid_hold" : "invalid_skip", os.str());
      if (opt.gaps == GapPolicy::kSkip || !have_last || std::isnan(u)) {
        t_prev = tr;
        continue;  // a step with no valid command to record cannot be evaluated
      }
      ++st.invalid_steps;
    }
    if (!started) {
      // The command before the first row: the run's own record of it if present.
      const double u0 = idx.count("u_prev") ? cell("u_prev") : kNaN;
      loop.set_initial_command(std::isfinite(u0) ? u0 : u);
      t_step = tr;
      started = true;
    } else {
      t_step = opt.gaps == GapPolicy::kSkip ? t_step + dt : tr;
    }
    m.t_s = t_step;
    if (idx.count("leak_true")) truth.leak_kg_s = cell("leak_true");
    InputPresence present = AllPresent();
    if (after_skip) present.fill(false);
    after_skip = false;
    loop.Step(t_step, dt, std::isnan(r) ? last_r : r, m, truth, u, present);
    ++st.steps;
    if (bad == 0) {
      have_last = true;
      last_r = r;
    }
    last_u = u;
    t_prev = tr;
  }
  if (st.steps == 0) throw std::runtime_error(path + ": no step could be evaluated");
  res.steps = st.steps;
  res.replay = st;
  loop.Finish(opt.kpi, dt, res);
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return res;
}

}  // namespace hrsg::supervisor
