#include "supervisor/predictor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace hrsg::supervisor {

std::string LookaheadOptions::Validate() const {
  std::ostringstream os;
  if (!std::isfinite(horizon_s) || horizon_s <= 0.0 || horizon_s > 3600.0)
    os << "horizon_s: " << horizon_s << " (expected 0 < horizon_s <= 3600 s)";
  else if (!std::isfinite(valve_tau_s) || valve_tau_s <= 0.0) os << "valve_tau_s: " << valve_tau_s << " (expected > 0)";
  else if (!std::isfinite(lambda_u) || lambda_u < 0.0) os << "lambda_u: " << lambda_u << " (expected >= 0)";
  return os.str();
}

LookaheadResult Lookahead(const plant::ReducedModel& model, const LookaheadStart& s, tuners::ControlLaw law,
                          const tuners::Gains& g, double dt_s, const LookaheadOptions& opt) {
  LookaheadResult res;
  if (!std::isfinite(dt_s) || !(dt_s > 0.0)) {
    res.finite = false;
    res.cost = std::numeric_limits<double>::infinity();
    return res;
  }
  dt_s = std::max(dt_s, opt.horizon_s / 2000.0);
  plant::ReducedState x{s.y_c, s.x2_c};
  double u_v = s.u_applied_kg_s, u_prev = s.u_applied_kg_s;
  const int steps = std::max(1, static_cast<int>(std::lround(opt.horizon_s / dt_s)));
  const double a = std::min(1.0, dt_s / opt.valve_tau_s);
  res.y_min_c = res.y_max_c = x.x1_c;
  res.x2_min_c = x.x2_c;
  double sse = 0.0, moves = 0.0;
  for (int k = 0; k < steps; ++k) {
    const double e = s.r_c - x.x1_c;
    const double u = law.Step(e, s.t_gt_c, g, dt_s).u_kg_s;
    moves += (u - u_prev) * (u - u_prev);
    u_prev = u;
    u_v += a * (u - u_v);
    plant::ReducedInputs in{u_v + s.leak_kg_s, s.steam_flow_kg_s, s.t_gt_c, s.t_in_c, 0.0};
    const plant::ReducedState d = model.Derivatives(x, in);
    x.x1_c += dt_s * d.x1_c;
    x.x2_c += dt_s * d.x2_c;
    if (!std::isfinite(x.x1_c) || !std::isfinite(x.x2_c)) {
      res.finite = false;
      res.cost = std::numeric_limits<double>::infinity();
      return res;
    }
    res.y_min_c = std::min(res.y_min_c, x.x1_c);
    res.y_max_c = std::max(res.y_max_c, x.x1_c);
    res.x2_min_c = std::min(res.x2_min_c, x.x2_c);
    sse += (s.r_c - x.x1_c) * (s.r_c - x.x1_c) * dt_s;
  }
  res.cost = sse / (steps * dt_s) + opt.lambda_u * moves;
  return res;
}

}  // namespace hrsg::supervisor
