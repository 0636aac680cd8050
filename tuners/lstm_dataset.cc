#include "tuners/lstm_dataset.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <nlopt.hpp>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "tuners/baseline_pi.h"
#include "tuners/lstm_network.h"

namespace hrsg::tuners {
namespace {

// Piecewise-linear signal, held after the last breakpoint.
struct Pwl {
  std::vector<double> t, v;
  void Add(double time, double value) {
    t.push_back(time);
    v.push_back(value);
  }
  double At(double time) const {
    if (time <= t.front()) return v.front();
    if (time >= t.back()) return v.back();
    const auto it = std::upper_bound(t.begin(), t.end(), time);
    const std::size_t k = static_cast<std::size_t>(it - t.begin());
    const double a = (time - t[k - 1]) / (t[k] - t[k - 1]);
    return v[k - 1] + a * (v[k] - v[k - 1]);
  }
};

struct Signals {
  Pwl t_gt, flow, setpoint;
  plant::ExogenousInputs Inputs(double t) const { return {t_gt.At(t), flow.At(t), 0.0}; }
};

std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

// The model's steady valve spray holding the outlet at y_c with these inputs
// [kg/s] (NaN if it does not exist).
double SteadySpray(plant::ReducedPlant& scratch, double t_gt_c, double flow_kg_s, double y_c) {
  try {
    return scratch.InitializeSteady(0.0, {t_gt_c, flow_kg_s, 0.0}, y_c);
  } catch (const std::exception&) {
    return std::numeric_limits<double>::quiet_NaN();
  }
}

Signals MakeSignals(const LstmDatasetConfig& c) {
  std::mt19937_64 rng(c.seed);
  auto u = [&] { return UniformUnit(rng); };
  plant::ReducedPlant scratch(c.plant);
  const double end = c.duration_h * 3600.0;
  Signals s;
  double t = 0.0, tgt = 530.0, flow = c.flow_max_kg_s, r = 515.0;
  s.t_gt.Add(0.0, tgt);
  s.flow.Add(0.0, flow);
  s.setpoint.Add(0.0, r);
  while (t < end) {
    const double t_event = t + 300.0 + 1200.0 * u();
    // A feasible operating point: the steady spray inside the valve's range
    // with a margin for the loop to act (at most 50 draws, else stay).
    double new_tgt = tgt, new_flow = flow;
    for (int draw = 0; draw < 50; ++draw) {
      const double f = c.flow_min_kg_s + (c.flow_max_kg_s - c.flow_min_kg_s) * u();
      const double g = c.t_gt_min_c + (c.t_gt_max_c - c.t_gt_min_c) * u();
      const double spray = SteadySpray(scratch, g, f, 515.0);
      if (std::isfinite(spray) && spray >= 0.15 && spray <= 1.75) {
        new_tgt = g;
        new_flow = f;
        break;
      }
    }
    const double rate_tgt = 0.03 + 0.12 * u();          // degC/s: the paper's 6 MW/min ramp is ~0.1
    const double rate_flow = (0.5 + 2.5 * u()) / 60.0;  // kg/s per s: 0.5-3 kg/s per min
    const double ramp = std::max({60.0, std::abs(new_tgt - tgt) / rate_tgt, std::abs(new_flow - flow) / rate_flow});
    s.t_gt.Add(t_event, tgt);
    s.t_gt.Add(t_event + ramp, new_tgt);
    s.flow.Add(t_event, flow);
    s.flow.Add(t_event + ramp, new_flow);
    if (u() < 0.3) {
      const double new_r = 510.0 + 10.0 * u();
      s.setpoint.Add(t_event, r);
      s.setpoint.Add(t_event + 1.0, new_r);
      r = new_r;
    }
    tgt = new_tgt;
    flow = new_flow;
    t = t_event + ramp;
  }
  return s;
}

struct SegmentStart {
  std::array<double, plant::ReducedPlant::kStates> x{};
  double u_applied{0.0};
};

// Closed loop over `steps` steps from `start` at t0 with fixed gains,
// recording the features into `features` (its columns 0..steps-1).
// False if the plant fails.
bool SimulateSegment(plant::ReducedPlant& plant, const Signals& sig, const LstmDatasetConfig& c, double t0,
                     long steps, const SegmentStart& start, const Gains& gains, std::uint64_t noise_seed,
                     Eigen::Ref<Eigen::MatrixXd> features) {
  plant.SetState(t0, start.x, sig.Inputs(t0), start.u_applied);
  plant::SensorSuite sensors(c.sensors, noise_seed);
  sensors.Initialize(plant.Outputs());
  ControlLaw law(c.law);
  double u_applied = start.u_applied;
  for (long k = 0; k < steps; ++k) {
    const double t = t0 + static_cast<double>(k) * c.dt_s;
    const plant::Measurements m = sensors.Sample(plant.Outputs(), c.dt_s);
    const double e = sig.setpoint.At(t) - m.y_c;
    features.col(k) << e, m.y_c, m.t_gt_c, u_applied, m.steam_flow_kg_s;
    if (k == 0) law.Track(u_applied, e, m.t_gt_c, gains);
    u_applied = law.Step(e, m.t_gt_c, gains, c.dt_s).u_kg_s;
    if (!plant.Advance(u_applied, sig.Inputs(t), c.dt_s).ok()) return false;
  }
  return true;
}

// The cost of LstmTargetConfig at one operating point.
struct TargetObjective {
  const LoopAnalyzer* loop;
  const LstmTargetConfig* c;
  const GainEnvelope* envelope;
  int steps{0};
  double kff{0.0};
  LoopResponses ref{};  // of the projected baseline
  int evaluations{0};
  Gains FromScaled(const double* z) const {
    return {envelope->kp_min + z[0] * (envelope->kp_max - envelope->kp_min),
            envelope->ki_min + z[1] * (envelope->ki_max - envelope->ki_min), kff};
  }
  // The factor of P(g) = k g that scales g back onto the margin if beyond it.
  double ProjectionFactor(const Gains& g) const {
    const double gm = loop->GainMargin(g, 1e-9);
    return gm >= c->gain_margin ? 1.0 : gm / c->gain_margin;
  }
  Gains Project(const Gains& g) const {
    const double k = ProjectionFactor(g);
    return {g.kp * k, g.ki * k, g.kff};
  }
  double Cost(const LoopResponses& r) const {
    return r.iae_disturbance_c_s / ref.iae_disturbance_c_s + c->setpoint_weight * r.iae_setpoint_c_s / ref.iae_setpoint_c_s +
           c->travel_weight * 0.5 *
               (r.travel_disturbance_kg_s / ref.travel_disturbance_kg_s + r.travel_setpoint_kg_s / ref.travel_setpoint_kg_s);
  }
  // J(P(g)) plus kBeyond (1 - k)^2 for gains beyond the margin: without it
  // the cost would be flat along rays outside the admissible set and a
  // start out there could stall on its boundary.
  static constexpr double kBeyond = 10.0;
  double CostAt(const Gains& g) const {
    const double k = ProjectionFactor(g);
    const LoopResponses r =
        loop->StepResponses({g.kp * k, g.ki * k, g.kff}, steps, c->disturbance_kg_s, c->setpoint_step_c);
    const double j = Cost(r) + kBeyond * (1.0 - k) * (1.0 - k);
    return std::isfinite(j) ? j : 1e300;
  }
};

double TargetFn(const std::vector<double>& z, std::vector<double>& /*grad*/, void* data) {
  TargetObjective& o = *static_cast<TargetObjective*>(data);
  ++o.evaluations;
  return o.CostAt(o.FromScaled(z.data()));
}

std::vector<double> ToScaled(const GainEnvelope& e, const Gains& g) {
  auto s = [](double v, double lo, double hi) { return std::clamp((v - lo) / (hi - lo), 0.0, 1.0); };
  return {s(g.kp, e.kp_min, e.kp_max), s(g.ki, e.ki_min, e.ki_max)};
}

// The objective at an operating point, its reference the projected baseline.
TargetObjective MakeObjective(const LstmDatasetConfig& c, const LoopAnalyzer& loop, double kff) {
  TargetObjective obj{&loop, &c.target, &c.envelope, static_cast<int>(std::lround(c.target.horizon_s / c.dt_s)), kff};
  const Gains base = obj.Project(Gains{BaselinePiGains().kp, BaselinePiGains().ki, kff});
  obj.ref = loop.StepResponses(base, obj.steps, c.target.disturbance_kg_s, c.target.setpoint_step_c);
  if (!obj.ref.finite() || !(obj.ref.iae_disturbance_c_s > 0.0) || !(obj.ref.iae_setpoint_c_s > 0.0) ||
      !(obj.ref.travel_disturbance_kg_s > 0.0) || !(obj.ref.travel_setpoint_kg_s > 0.0)) {
    throw std::runtime_error("baseline response not usable at the operating point");
  }
  return obj;
}

LoopAnalyzer MakeLoop(const LstmDatasetConfig& c, const LoopOperatingPoint& op) {
  LoopAnalyzer loop(c.plant.model, c.target.lags);
  if (!loop.SetOperatingPoint(op, c.dt_s)) throw std::runtime_error("operating point not usable for the linearisation");
  return loop;
}

// Step 3 of the file comment for one segment; `scratch` is a plant for the
// steady states of the feedforward.
void ComputeTarget(const LstmDatasetConfig& c, const LoopOperatingPoint& op, double setpoint_c,
                   plant::ReducedPlant& scratch, LstmSegment* seg) {
  seg->op = op;
  const LstmTargetConfig& tc = c.target;
  const GainEnvelope& env = c.envelope;
  // Static feedforward: the steady spray per degree of exhaust at this flow and set-point.
  const double up = SteadySpray(scratch, op.t_gt_c + tc.ff_half_step_c, op.steam_flow_kg_s, setpoint_c);
  const double dn = SteadySpray(scratch, op.t_gt_c - tc.ff_half_step_c, op.steam_flow_kg_s, setpoint_c);
  const double kff_raw = (up - dn) / (2.0 * tc.ff_half_step_c);
  const double kff = std::isfinite(kff_raw) ? std::clamp(kff_raw, env.kff_min, env.kff_max) : BaselinePiGains().kff;

  const LoopAnalyzer loop = MakeLoop(c, op);
  TargetObjective obj = MakeObjective(c, loop, kff);
  const Gains base = obj.Project(Gains{BaselinePiGains().kp, BaselinePiGains().ki, kff});
  seg->cost_baseline = obj.Cost(obj.ref);
  // Two starts: the SIMC baseline and the envelope's centre.
  const Gains centre{0.5 * (env.kp_min + env.kp_max), 0.5 * (env.ki_min + env.ki_max), kff};
  double best_j = std::numeric_limits<double>::infinity();
  Gains best_g = base;
  Gains optima[2];
  double costs[2] = {0.0, 0.0};
  const Gains starts[2] = {base, centre};
  for (int k = 0; k < 2; ++k) {
    nlopt::opt opt(nlopt::LN_BOBYQA, 2);
    opt.set_lower_bounds(std::vector<double>(2, 0.0));
    opt.set_upper_bounds(std::vector<double>(2, 1.0));
    opt.set_min_objective(TargetFn, &obj);
    opt.set_xtol_rel(tc.xtol_rel);
    opt.set_maxeval(tc.max_evaluations);
    opt.set_initial_step(0.05);
    std::vector<double> z = ToScaled(env, starts[k]);
    double f = 0.0;
    int result = 0;
    try {
      result = static_cast<int>(opt.optimize(z, f));
    } catch (const nlopt::roundoff_limited&) {
      result = static_cast<int>(nlopt::ROUNDOFF_LIMITED);
      f = obj.CostAt(obj.FromScaled(z.data()));
    } catch (const std::runtime_error&) {
      result = static_cast<int>(nlopt::FAILURE);
      f = obj.CostAt(obj.FromScaled(z.data()));
    }
    optima[k] = obj.Project(obj.FromScaled(z.data()));
    costs[k] = f;
    if (f < best_j) {
      best_j = f;
      best_g = optima[k];
      seg->nlopt_result = result;
    }
  }
  const std::vector<double> z0 = ToScaled(env, optima[0]), z1 = ToScaled(env, optima[1]);
  seg->restart_spread = std::max(std::abs(z0[0] - z1[0]), std::abs(z0[1] - z1[1]));
  seg->restart_cost_gap = std::abs(costs[0] - costs[1]) / std::min(costs[0], costs[1]);
  seg->gains = best_g;
  seg->cost = best_j;
  seg->evaluations = obj.evaluations;
  seg->gain_margin = loop.GainMargin(best_g);
}

}  // namespace

plant::ReducedPlantParams LstmDatasetPlantDefaults() {
  plant::ReducedPlantParams p;
  p.primary.t_in_nominal_c = 527.6;
  p.primary.gain_per_tgt = 0.21;
  p.primary.gain_per_flow_c_per_kg_s = -0.97;
  return p;
}

LstmSegment ComputeLstmTarget(const LstmDatasetConfig& config, const LoopOperatingPoint& op, double setpoint_c) {
  if (const std::string e = config.Validate(); !e.empty()) throw std::invalid_argument("LstmDatasetConfig: " + e);
  plant::ReducedPlant scratch(config.plant);
  LstmSegment seg;
  ComputeTarget(config, op, setpoint_c, scratch, &seg);
  return seg;
}

double LstmTargetCost(const LstmDatasetConfig& config, const LoopOperatingPoint& op, const Gains& gains) {
  if (const std::string e = config.Validate(); !e.empty()) throw std::invalid_argument("LstmDatasetConfig: " + e);
  const LoopAnalyzer loop = MakeLoop(config, op);
  return MakeObjective(config, loop, gains.kff).CostAt(gains);
}

std::string LstmTargetConfig::Validate() const {
  std::ostringstream err;
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(horizon_s)) err << "horizon_s: " << horizon_s << " (expected > 0 s); ";
  if (!positive(disturbance_kg_s)) err << "disturbance_kg_s: " << disturbance_kg_s << " (expected > 0 kg/s); ";
  if (!positive(setpoint_step_c)) err << "setpoint_step_c: " << setpoint_step_c << " (expected > 0 degC); ";
  if (!(setpoint_weight >= 0.0 && std::isfinite(setpoint_weight))) err << "setpoint_weight: " << setpoint_weight << " (expected >= 0); ";
  if (!(travel_weight >= 0.0 && std::isfinite(travel_weight))) err << "travel_weight: " << travel_weight << " (expected >= 0); ";
  if (!(gain_margin >= 1.0 && std::isfinite(gain_margin))) err << "gain_margin: " << gain_margin << " (expected >= 1); ";
  if (!positive(xtol_rel)) err << "xtol_rel: " << xtol_rel << " (expected > 0); ";
  if (max_evaluations < 10) err << "max_evaluations: " << max_evaluations << " (expected >= 10); ";
  if (!positive(ff_half_step_c)) err << "ff_half_step_c: " << ff_half_step_c << " (expected > 0 degC); ";
  if (const std::string e = lags.Validate(); !e.empty()) err << "lags: " << e << "; ";
  std::string s = err.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

std::string LstmDatasetConfig::Validate() const {
  std::ostringstream err;
  if (!(duration_h > 0.0 && std::isfinite(duration_h))) err << "duration_h: " << duration_h << " (expected > 0); ";
  if (!(dt_s > 0.0 && std::isfinite(dt_s))) err << "dt_s: " << dt_s << " (expected > 0); ";
  if (!(segment_s >= 10.0 * dt_s)) err << "segment_s: " << segment_s << " (expected >= 10 dt_s); ";
  if (!(duration_h * 3600.0 >= segment_s)) err << "duration_h: " << duration_h << " (expected >= one segment); ";
  if (window < 1 || window > std::lround(segment_s / dt_s)) err << "window: " << window << " (expected 1..segment steps); ";
  if (!(flow_min_kg_s > 0.0 && flow_max_kg_s >= flow_min_kg_s && std::isfinite(flow_max_kg_s)))
    err << "flow_min_kg_s/flow_max_kg_s: " << flow_min_kg_s << "/" << flow_max_kg_s << " (expected 0 < min <= max); ";
  if (!(std::isfinite(t_gt_min_c) && std::isfinite(t_gt_max_c) && t_gt_max_c >= t_gt_min_c))
    err << "t_gt_min_c/t_gt_max_c: " << t_gt_min_c << "/" << t_gt_max_c << " (expected min <= max); ";
  if (threads < 0) err << "threads: " << threads << " (expected >= 0); ";
  if (const std::string e = envelope.Validate(); !e.empty()) err << "envelope: " << e << "; ";
  if (!(envelope.kp_max > envelope.kp_min && envelope.ki_max > envelope.ki_min && envelope.kff_max > envelope.kff_min)) {
    err << "envelope: every range must have max > min; ";
  }
  if (const std::string e = target.Validate(); !e.empty()) err << "target." << e << "; ";
  if (const std::string e = sensors.Validate(); !e.empty()) err << "sensors: " << e << "; ";
  std::string s = err.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

LstmDataset GenerateLstmDataset(const LstmDatasetConfig& c, const LstmDatasetProgress& progress) {
  if (const std::string e = c.Validate(); !e.empty()) throw std::invalid_argument("LstmDatasetConfig: " + e);
  const auto wall0 = std::chrono::steady_clock::now();
  const Signals sig = MakeSignals(c);
  const LstmDatasetShape shape = LstmShapeOf(c);
  const long seg_steps = shape.steps_per_segment;
  const int segments = shape.segments;
  const Gains baseline = BaselinePiGains();
  // The operating point of a segment: the middle of its window ends.
  const long op_offset = (static_cast<long>(c.window) - 1 + seg_steps - 1) / 2;

  // Base run under the baseline gains: the state at every segment start and
  // the true outputs at every segment's operating point.
  std::vector<SegmentStart> starts(static_cast<std::size_t>(segments));
  std::vector<LoopOperatingPoint> ops(static_cast<std::size_t>(segments));
  std::vector<double> op_setpoint(static_cast<std::size_t>(segments));
  {
    plant::ReducedPlant plant(c.plant);
    plant::SensorSuite sensors(c.sensors, SplitMix64(c.seed));
    double u_applied = plant.InitializeSteady(0.0, sig.Inputs(0.0), sig.setpoint.At(0.0));
    sensors.Initialize(plant.Outputs());
    ControlLaw law(c.law);
    const long total = static_cast<long>(segments) * seg_steps;
    for (long k = 0; k < total; ++k) {
      const double t = static_cast<double>(k) * c.dt_s;
      const std::size_t s = static_cast<std::size_t>(k / seg_steps);
      if (k % seg_steps == 0) starts[s] = {plant.state(), u_applied};
      if (k % seg_steps == op_offset) {
        const plant::PlantOutputs o = plant.Outputs();
        ops[s] = {o.y_c, o.x2_c, o.t_in_c, o.t_gt_c, o.steam_flow_kg_s, o.spray_kg_s};
        op_setpoint[s] = sig.setpoint.At(t);
      }
      const plant::Measurements m = sensors.Sample(plant.Outputs(), c.dt_s);
      const double e = sig.setpoint.At(t) - m.y_c;
      if (k == 0) law.Track(u_applied, e, m.t_gt_c, baseline);
      u_applied = law.Step(e, m.t_gt_c, baseline, c.dt_s).u_kg_s;
      const plant::IntegratorStatus st = plant.Advance(u_applied, sig.Inputs(t), c.dt_s);
      if (!st.ok()) {
        throw std::runtime_error("GenerateLstmDataset: base run failed at t = " + std::to_string(t) + " s: " + st.message);
      }
    }
  }

  LstmDataset ds;
  ds.steps_per_segment = static_cast<int>(seg_steps);
  ds.dt_s = c.dt_s;
  ds.seed = c.seed;
  ds.segments.resize(static_cast<std::size_t>(segments));
  ds.features.resize(kLstmDatasetFeatures, static_cast<Eigen::Index>(segments) * seg_steps);
  constexpr int kBlock = 32;  // segments per task (progress granularity)
  const int blocks = (segments + kBlock - 1) / kBlock;
  int done = 0;
  std::string error;
#ifdef _OPENMP
  const int threads = c.threads > 0 ? c.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
#endif
  for (int block = 0; block < blocks; ++block) {
    try {
      plant::ReducedPlant plant(c.plant), scratch(c.plant);
      const int first = block * kBlock;
      const int last = std::min(segments, first + kBlock);
      for (int s = first; s < last; ++s) {
        const std::size_t si = static_cast<std::size_t>(s);
        LstmSegment& seg = ds.segments[si];
        seg.start_s = static_cast<double>(s) * static_cast<double>(seg_steps) * c.dt_s;
        try {
          ComputeTarget(c, ops[si], op_setpoint[si], scratch, &seg);
        } catch (const std::exception& e) {
          throw std::runtime_error("segment " + std::to_string(s) + " at t = " + std::to_string(seg.start_s) +
                                   " s: " + e.what());
        }
        Eigen::Ref<Eigen::MatrixXd> cols = ds.features.middleCols(static_cast<Eigen::Index>(s) * seg_steps, seg_steps);
        if (!SimulateSegment(plant, sig, c, seg.start_s, seg_steps, starts[si], seg.gains,
                             SplitMix64(c.seed + 1 + static_cast<std::uint64_t>(s)), cols)) {
          throw std::runtime_error("segment " + std::to_string(s) + ": the plant failed to integrate");
        }
      }
#ifdef _OPENMP
#pragma omp critical(hrsg_lstm_dataset_progress)
#endif
      {
        done += last - first;
        if (progress) progress(done, segments);
      }
    } catch (const std::exception& e) {
#ifdef _OPENMP
#pragma omp critical(hrsg_lstm_dataset_error)
#endif
      if (error.empty()) error = e.what();
    }
  }
  if (!error.empty()) throw std::runtime_error("GenerateLstmDataset: " + error);
  ds.generation_wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return ds;
}

namespace {
constexpr const char* kSegmentColumns =
    "segment,start_s,kp,ki,kff,op_y_c,op_x2_c,op_t_in_c,op_t_gt_c,op_flow_kg_s,op_spray_kg_s,cost,cost_baseline,"
    "gain_margin,restart_spread,restart_cost_gap,evaluations,nlopt_result";
constexpr const char* kFeatureColumns = "segment,e_c,y_c,tgt_c,u_kg_s,flow_kg_s";
}  // namespace

void SaveLstmDataset(const LstmDataset& ds, const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  {
    const std::filesystem::path p = dir / "features.csv";
    std::FILE* f = std::fopen(p.string().c_str(), "w");
    if (f == nullptr) throw std::runtime_error("lstm dataset: cannot write " + p.string());
    std::fprintf(f, "# dt_s=%.17g seed=%llu steps_per_segment=%d\n%s\n", ds.dt_s,
                 static_cast<unsigned long long>(ds.seed), ds.steps_per_segment, kFeatureColumns);
    for (Eigen::Index k = 0; k < ds.features.cols(); ++k) {
      std::fprintf(f, "%ld,%.12g,%.12g,%.12g,%.12g,%.12g\n", static_cast<long>(k / ds.steps_per_segment),
                   ds.features(0, k), ds.features(1, k), ds.features(2, k), ds.features(3, k), ds.features(4, k));
    }
    if (std::fclose(f) != 0) throw std::runtime_error("lstm dataset: write failed: " + p.string());
  }
  const std::filesystem::path p = dir / "segments.csv";
  std::ofstream out(p);
  out << kSegmentColumns << '\n';
  out.precision(17);
  for (std::size_t s = 0; s < ds.segments.size(); ++s) {
    const LstmSegment& g = ds.segments[s];
    out << s << ',' << g.start_s << ',' << g.gains.kp << ',' << g.gains.ki << ',' << g.gains.kff << ',' << g.op.y_c
        << ',' << g.op.x2_c << ',' << g.op.t_in_c << ',' << g.op.t_gt_c << ',' << g.op.steam_flow_kg_s << ','
        << g.op.spray_kg_s << ',' << g.cost << ',' << g.cost_baseline << ',' << g.gain_margin << ','
        << g.restart_spread << ',' << g.restart_cost_gap << ',' << g.evaluations << ',' << g.nlopt_result << '\n';
  }
  if (!out) throw std::runtime_error("lstm dataset: write failed: " + p.string());
}

LstmDataset LoadLstmDataset(const std::filesystem::path& dir) {
  LstmDataset ds;
  const std::filesystem::path sp = dir / "segments.csv";
  std::ifstream seg_in(sp);
  if (!seg_in) throw std::runtime_error("lstm dataset: cannot open " + sp.string());
  std::string line;
  if (!std::getline(seg_in, line) || line != kSegmentColumns) {
    throw std::runtime_error("lstm dataset: " + sp.string() + ":1: expected the columns " + kSegmentColumns);
  }
  long line_no = 1;
  while (std::getline(seg_in, line)) {
    ++line_no;
    if (line.empty()) continue;
    LstmSegment g;
    long idx = 0;
    LoopOperatingPoint& o = g.op;
    if (std::sscanf(line.c_str(), "%ld,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%d,%d", &idx, &g.start_s,
                    &g.gains.kp, &g.gains.ki, &g.gains.kff, &o.y_c, &o.x2_c, &o.t_in_c, &o.t_gt_c, &o.steam_flow_kg_s,
                    &o.spray_kg_s, &g.cost, &g.cost_baseline, &g.gain_margin, &g.restart_spread, &g.restart_cost_gap,
                    &g.evaluations, &g.nlopt_result) != 18 ||
        idx != static_cast<long>(ds.segments.size()) || !g.gains.finite() || !g.op.finite() ||
        std::count(line.begin(), line.end(), ',') != 17) {
      throw std::runtime_error("lstm dataset: " + sp.string() + ":" + std::to_string(line_no) + ": malformed row");
    }
    ds.segments.push_back(g);
  }
  const std::filesystem::path fp = dir / "features.csv";
  std::FILE* f = std::fopen(fp.string().c_str(), "r");
  if (f == nullptr) throw std::runtime_error("lstm dataset: cannot open " + fp.string());
  unsigned long long seed = 0;
  if (std::fscanf(f, "# dt_s=%lf seed=%llu steps_per_segment=%d\n", &ds.dt_s, &seed, &ds.steps_per_segment) != 3 ||
      ds.steps_per_segment < 1 || !(ds.dt_s > 0.0) || !std::isfinite(ds.dt_s)) {
    std::fclose(f);
    throw std::runtime_error("lstm dataset: " + fp.string() + ":1: malformed header");
  }
  ds.seed = seed;
  char header[256];
  if (std::fgets(header, sizeof header, f) == nullptr || std::string(header) != std::string(kFeatureColumns) + "\n") {
    std::fclose(f);
    throw std::runtime_error("lstm dataset: " + fp.string() + ":2: expected the columns " + kFeatureColumns);
  }
  const Eigen::Index cols = static_cast<Eigen::Index>(ds.segments.size()) * ds.steps_per_segment;
  ds.features.resize(kLstmDatasetFeatures, cols);
  for (Eigen::Index k = 0; k < cols; ++k) {
    long s = 0;
    double v[5];
    if (std::fscanf(f, "%ld,%lf,%lf,%lf,%lf,%lf\n", &s, &v[0], &v[1], &v[2], &v[3], &v[4]) != 6 ||
        s != static_cast<long>(k / ds.steps_per_segment)) {
      std::fclose(f);
      throw std::runtime_error("lstm dataset: " + fp.string() + ":" + std::to_string(k + 3) + ": malformed row");
    }
    ds.features.col(k) << v[0], v[1], v[2], v[3], v[4];
  }
  char extra[2];
  const bool trailing = std::fscanf(f, " %1s", extra) == 1;
  std::fclose(f);
  if (trailing) {
    throw std::runtime_error("lstm dataset: " + fp.string() + ":" + std::to_string(cols + 3) +
                             ": more rows than segments.csv has segments");
  }
  if (!ds.features.allFinite()) throw std::runtime_error("lstm dataset: " + fp.string() + ": non-finite feature");
  return ds;
}

LstmDatasetShape LstmShapeOf(const LstmDatasetConfig& c) {
  LstmDatasetShape s;
  const long seg_steps = std::lround(c.segment_s / c.dt_s);
  s.steps_per_segment = static_cast<int>(seg_steps);
  s.segments = static_cast<int>(std::floor(c.duration_h * 3600.0 / c.dt_s / static_cast<double>(seg_steps)));
  return s;
}

std::string LstmSplitProblem(const LstmDatasetShape& shape, int window, int stride, double train_fraction,
                             double val_fraction) {
  if (window < 1 || stride < 1) return "window and stride must be >= 1";
  if (window > shape.steps_per_segment)
    return "window of " + std::to_string(window) + " steps is longer than a segment (" +
           std::to_string(shape.steps_per_segment) + " steps)";
  const int n = shape.segments;
  const int train = static_cast<int>(std::lround(train_fraction * n));
  const int val = static_cast<int>(std::lround(val_fraction * n));
  if (train < 1 || val < 1 || n - train - val < 1)
    return std::to_string(n) + " segments cannot make three splits (train " + std::to_string(train) + ", val " +
           std::to_string(val) + ", test " + std::to_string(n - train - val) + "; each needs at least one)";
  return {};
}

LstmSplits MakeLstmSplits(const LstmDataset& ds, int window, int stride, int inputs, double train_fraction,
                          double val_fraction) {
  if (inputs < 1 || inputs > ds.features.rows())
    throw std::invalid_argument("MakeLstmSplits: inputs " + std::to_string(inputs) + " (expected 1.." +
                                std::to_string(ds.features.rows()) + ")");
  const int n = static_cast<int>(ds.segments.size());
  if (const std::string e = LstmSplitProblem({ds.steps_per_segment, n}, window, stride, train_fraction, val_fraction);
      !e.empty())
    throw std::invalid_argument("MakeLstmSplits: " + e);
  LstmSplits out;
  out.train_segments = static_cast<int>(std::lround(train_fraction * n));
  out.val_segments = static_cast<int>(std::lround(val_fraction * n));
  out.test_segments = n - out.train_segments - out.val_segments;
  auto build = [&](int first, int count) {
    LstmWindowSet set;
    set.window = window;
    const Eigen::Index sps = ds.steps_per_segment;
    set.features = ds.features.middleCols(first * sps, count * sps).topRows(inputs);
    for (int s = 0; s < count; ++s) {
      for (Eigen::Index e = s * sps + window - 1; e < (s + 1) * sps; e += stride) set.ends.push_back(e);
    }
    set.targets.resize(3, set.size());
    for (Eigen::Index k = 0; k < set.size(); ++k) {
      const Gains& g = ds.segments[static_cast<std::size_t>(first + set.ends[static_cast<std::size_t>(k)] / sps)].gains;
      set.targets.col(k) << g.kp, g.ki, g.kff;
    }
    return set;
  };
  out.train = build(0, out.train_segments);
  out.val = build(out.train_segments, out.val_segments);
  out.test = build(out.train_segments + out.val_segments, out.test_segments);
  return out;
}

const formats::OutputSpec& LstmDatasetOutputs() {
  static const formats::OutputSpec spec{.command = "lstm dataset", .names = {"features.csv", "segments.csv"}};
  return spec;
}

}  // namespace hrsg::tuners
