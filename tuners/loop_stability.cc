#include "tuners/loop_stability.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/MatrixFunctions>

namespace hrsg::tuners {

namespace {
bool Positive(double v) { return std::isfinite(v) && v > 0.0; }
}  // namespace

std::string LoopLags::Validate() const {
  std::ostringstream os;
  if (!Positive(valve_tau_s) || valve_tau_s > 600.0)
    os << "valve_tau_s: " << valve_tau_s << " (expected 0 < tau <= 600 s)";
  else if (!Positive(sensor_tau_s) || sensor_tau_s > 600.0)
    os << "sensor_tau_s: " << sensor_tau_s << " (expected 0 < tau <= 600 s)";
  else if (transport_lags < 0 || transport_lags > 8)
    os << "transport_lags: " << transport_lags << " (expected 0..8)";
  else if (transport_lags > 0 && (!Positive(transport_tau_s) || transport_tau_s > 600.0))
    os << "transport_tau_s: " << transport_tau_s << " (expected 0 < tau <= 600 s with transport lags)";
  else if (!Positive(transport_ref_flow_kg_s))
    os << "transport_ref_flow_kg_s: " << transport_ref_flow_kg_s << " (expected > 0 kg/s)";
  return os.str();
}

bool LoopOperatingPoint::finite() const {
  return std::isfinite(y_c) && std::isfinite(x2_c) && std::isfinite(t_in_c) && std::isfinite(t_gt_c) &&
         std::isfinite(steam_flow_kg_s) && std::isfinite(spray_kg_s);
}

bool LoopResponses::finite() const {
  return std::isfinite(iae_disturbance_c_s) && std::isfinite(iae_setpoint_c_s) &&
         std::isfinite(travel_disturbance_kg_s) && std::isfinite(travel_setpoint_kg_s);
}

LoopAnalyzer::LoopAnalyzer(plant::ReducedModelParams model, LoopLags lags) : model_(model), lags_(lags) {
  if (auto err = lags_.Validate(); !err.empty()) throw std::invalid_argument("LoopLags: " + err);
  ad_.setZero();
  bd_.setZero();
}

bool LoopAnalyzer::SetOperatingPoint(const LoopOperatingPoint& op, double dt_s) {
  ready_ = false;
  if (!op.finite() || !Positive(dt_s)) return false;
  plant::ReducedInputs in;
  in.spray_kg_s = std::max(0.0, op.spray_kg_s);
  in.steam_flow_kg_s = op.steam_flow_kg_s;
  in.t_gt_c = op.t_gt_c;
  in.t_in_c = op.t_in_c;
  in.dt_in_dt_c_s = 0.0;
  const plant::ReducedJacobian j = model_.Jacobian({op.y_c, op.x2_c}, in);
  // Continuous (x1, x2, v) with the command as input, augmented for the
  // zero-order hold: exp([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, 1]].
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  m(0, 0) = j.df1_dx1;
  m(0, 1) = j.df1_dx2;
  m(0, 2) = j.df1_ds;
  m(1, 0) = j.df2_dx1;
  m(1, 1) = j.df2_dx2;
  m(1, 2) = j.df2_ds;
  m(2, 2) = -1.0 / lags_.valve_tau_s;
  m(2, 3) = 1.0 / lags_.valve_tau_s;
  const Eigen::Matrix4d e = (m * dt_s).exp();
  if (!e.allFinite()) return false;
  ad_ = e.topLeftCorner<3, 3>();
  bd_ = e.topRightCorner<3, 1>();
  a_tc_ = 1.0 - std::exp(-dt_s / lags_.sensor_tau_s);
  if (lags_.transport_lags > 0) {
    const double w = op.steam_flow_kg_s + in.spray_kg_s;
    if (!(w > 0.0)) return false;
    b_tr_ = 1.0 - std::exp(-dt_s / (lags_.transport_tau_s * lags_.transport_ref_flow_kg_s / w));
  }
  dt_s_ = dt_s;
  ready_ = true;
  return true;
}

LoopAnalyzer::LoopMatrix LoopAnalyzer::ClosedLoopMatrix(const Gains& g, double scale) const {
  const double kp = scale * g.kp, ki = scale * g.ki, dt = dt_s_;
  const int n = states(), im = n - 2, iq = n - 1;
  // du_k = cm dm_k + cq dq_{k-1}
  const double cm = kp + ki * dt, cq = -ki;
  LoopMatrix phi = LoopMatrix::Zero(n, n);
  // (x1, x2, v)_{k+1} = Ad (x1, x2, v)_k + Bd du_k
  phi.topLeftCorner<3, 3>() = ad_;
  phi.block(0, im, 3, 1) = bd_ * cm;
  phi.block(0, iq, 3, 1) = bd_ * cq;
  // Each filter of the cascade x1 -> l_1 -> ... -> l_n -> m takes the new
  // sample of the one before it: row_{k+1} = (1 - gain) row_k + gain prev_{k+1}.
  int prev = 0;
  for (int i = 3; i <= im; ++i) {
    const double gain = i == im ? a_tc_ : b_tr_;
    phi.row(i) = gain * phi.row(prev);
    phi(i, i) += 1.0 - gain;
    prev = i;
  }
  // q_k = q_{k-1} - dt m_k
  phi(iq, im) = -dt;
  phi(iq, iq) = 1.0;
  return phi;
}

double LoopAnalyzer::SpectralRadius(const Gains& g, double scale) const {
  if (!ready_ || !std::isfinite(g.kp) || !std::isfinite(g.ki) || !std::isfinite(scale))
    return std::numeric_limits<double>::infinity();
  const LoopMatrix phi = ClosedLoopMatrix(g, scale);
  Eigen::EigenSolver<LoopMatrix> es(phi, /*computeEigenvectors=*/false);
  if (es.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  return es.eigenvalues().cwiseAbs().maxCoeff();
}

bool LoopAnalyzer::MeetsMargin(const Gains& g, double required) const {
  return StableAt(g, 1.0) && StableAt(g, std::max(1.0, required));
}

double LoopAnalyzer::GainMargin(const Gains& g, double rel_tol, double k_cap) const {
  if (!ready_ || !(g.kp >= 0.0) || !(g.ki > 0.0) || !std::isfinite(g.kp) || !std::isfinite(g.ki)) return 0.0;
  // Bracket [lo stable, hi unstable] from k = 1, up or down by factors of 2.
  double lo = 1.0, hi = 1.0;
  if (StableAt(g, 1.0)) {
    hi = 2.0;
    while (StableAt(g, hi)) {
      lo = hi;
      hi *= 2.0;
      if (hi > k_cap) {
        if (StableAt(g, k_cap)) return k_cap;
        hi = k_cap;
        break;
      }
    }
  } else {
    lo = 0.5;
    while (!StableAt(g, lo)) {
      hi = lo;
      lo *= 0.5;
      if (lo < 1e-6) return 0.0;
    }
  }
  while (hi - lo > rel_tol * lo) {
    const double mid = 0.5 * (lo + hi);
    (StableAt(g, mid) ? lo : hi) = mid;
  }
  return lo;
}

LoopMargins LoopAnalyzer::Assess(const Gains& g) const {
  LoopMargins r;
  if (!ready_ || !g.finite()) return r;
  const LoopMatrix phi = ClosedLoopMatrix(g, 1.0);
  Eigen::EigenSolver<LoopMatrix> es(phi, false);
  if (es.info() != Eigen::Success) return r;
  const auto ev = es.eigenvalues();
  Eigen::Index dom = 0;
  ev.cwiseAbs().maxCoeff(&dom);
  r.ok = true;
  r.spectral_radius = std::abs(ev(dom));
  r.gain_margin = GainMargin(g);
  const std::complex<double> s = std::log(ev(dom)) / dt_s_;
  const double mag = std::abs(s);
  r.dominant_damping = mag > 0.0 ? -s.real() / mag : 1.0;
  r.dominant_period_s = std::abs(s.imag()) > 0.0 ? 2.0 * std::numbers::pi / std::abs(s.imag())
                                                  : std::numeric_limits<double>::infinity();
  return r;
}

LoopResponses LoopAnalyzer::StepResponses(const Gains& g, int steps, double disturbance_kg_s,
                                          double setpoint_step_c) const {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (!ready_ || !std::isfinite(g.kp) || !std::isfinite(g.ki) || steps < 1) return {kNaN, kNaN, kNaN, kNaN};
  const int n_tr = lags_.transport_lags;
  // One probe: the law's order of tuners/control_law.h (integrate e = r - m,
  // then output u = -(Kp e + Ki q), reverse acting), the ZOH step of (x1, x2,
  // v), the transport cascade and the thermocouple filter on the new sample.
  auto run = [&](double d, double dr, double* iae, double* travel) {
    Eigen::Vector3d xv = Eigen::Vector3d::Zero();
    double lag[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    double m = 0.0, q = 0.0, u_prev = 0.0, sum_abs = 0.0, tv = 0.0;
    for (int k = 0; k < steps; ++k) {
      const double e = dr - m;
      q += dt_s_ * e;
      const double u = -(g.kp * e + g.ki * q);
      tv += std::abs(u - u_prev);
      u_prev = u;
      xv = ad_ * xv + bd_ * (u + d);
      double prev = xv(0);
      for (int i = 0; i < n_tr; ++i) {
        lag[i] = (1.0 - b_tr_) * lag[i] + b_tr_ * prev;
        prev = lag[i];
      }
      m = (1.0 - a_tc_) * m + a_tc_ * prev;
      sum_abs += std::abs(dr - xv(0));
    }
    *iae = sum_abs * dt_s_;
    *travel = tv;
  };
  LoopResponses r;
  run(disturbance_kg_s, 0.0, &r.iae_disturbance_c_s, &r.travel_disturbance_kg_s);
  run(0.0, setpoint_step_c, &r.iae_setpoint_c_s, &r.travel_setpoint_kg_s);
  return r;
}

}  // namespace hrsg::tuners
