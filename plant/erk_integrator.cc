#include "plant/erk_integrator.h"

#include <arkode/arkode_arkstep.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace hrsg::plant {

struct ErkIntegrator::Impl {
  SUNContext ctx{nullptr};
  N_Vector y{nullptr};
  void* mem{nullptr};
  ErkIntegrator::Rhs rhs;
  int n{0};
  double last_step_s{0.0};  // last accepted internal step, the next Reset's first step
  bool initialised{false};
  bool created{false};
  long rhs_evals_before_reset{0};
  long steps_before_reset{0};

  ~Impl() {
    if (mem) ARKStepFree(&mem);
    if (y) N_VDestroy(y);
    if (ctx) SUNContext_Free(&ctx);
  }

  static int RhsThunk(realtype t, N_Vector y, N_Vector ydot, void* user) {
    auto* self = static_cast<Impl*>(user);
    const double* x = N_VGetArrayPointer(y);
    double* d = N_VGetArrayPointer(ydot);
    const int rc = self->rhs(t, x, d);
    if (rc != 0) return rc;
    for (int i = 0; i < self->n; ++i)
      if (!std::isfinite(d[i])) return 1;  // recoverable: ARKODE cuts the step
    return 0;
  }

  long Counter(bool steps) const {
    long v = 0;
    if (!created) return 0;
    if (steps) {
      ARKStepGetNumSteps(mem, &v);
    } else {
      long nfi = 0;
      ARKStepGetNumRhsEvals(mem, &v, &nfi);
    }
    return v;
  }
};

namespace {
IntegratorStatus Check(int flag, const char* call) {
  IntegratorStatus s;
  s.flag = flag;
  if (flag < 0) {
    const char* name = ARKStepGetReturnFlagName(flag);
    s.message = std::string(call) + " failed: " + (name ? name : "unknown flag");
  }
  return s;
}
void Require(int flag, const char* call) {
  if (flag < 0) throw std::runtime_error(Check(flag, call).message);
}
}  // namespace

ErkIntegrator::ErkIntegrator(int n, Rhs rhs, ErkOptions options) : n_(n), impl_(std::make_unique<Impl>()) {
  if (n <= 0) throw std::invalid_argument("ErkIntegrator: n must be positive");
  if (!rhs) throw std::invalid_argument("ErkIntegrator: empty right-hand side");
  auto& m = *impl_;
  m.n = n;
  m.rhs = std::move(rhs);
  Require(SUNContext_Create(nullptr, &m.ctx), "SUNContext_Create");
  m.y = N_VNew_Serial(n, m.ctx);
  if (!m.y) throw std::runtime_error("N_VNew_Serial failed");
  N_VConst(0.0, m.y);
  m.mem = ARKStepCreate(&Impl::RhsThunk, nullptr, 0.0, m.y, m.ctx);
  if (!m.mem) throw std::runtime_error("ARKStepCreate failed");
  m.created = true;
  Require(ARKStepSetUserData(m.mem, &m), "ARKStepSetUserData");
  Require(ARKStepSetTableNum(m.mem, ARKODE_DIRK_NONE, static_cast<ARKODE_ERKTableID>(options.table)),
          "ARKStepSetTableNum");
  Require(ARKStepSStolerances(m.mem, options.rel_tol, options.abs_tol), "ARKStepSStolerances");
  Require(ARKStepSetMaxNumSteps(m.mem, options.max_steps), "ARKStepSetMaxNumSteps");
}

ErkIntegrator::~ErkIntegrator() = default;

IntegratorStatus ErkIntegrator::Reset(double t0, std::span<const double> x0) {
  if (static_cast<int>(x0.size()) != n_) return {-100, "ErkIntegrator::Reset: state size mismatch"};
  auto& m = *impl_;
  double* y = N_VGetArrayPointer(m.y);
  for (int i = 0; i < n_; ++i) {
    if (!std::isfinite(x0[i])) return {-101, "ErkIntegrator::Reset: non-finite initial state"};
  }
  // ARKStepReInit zeroes the counters: keep the running totals.
  m.rhs_evals_before_reset += m.Counter(false);
  m.steps_before_reset += m.Counter(true);
  for (int i = 0; i < n_; ++i) y[i] = x0[i];
  auto s = Check(ARKStepReInit(m.mem, &Impl::RhsThunk, nullptr, t0, m.y), "ARKStepReInit");
  // The carried step, or 0 (ARKODE estimates it) on a fresh or forgotten run.
  if (s.ok()) s = Check(ARKStepSetInitStep(m.mem, m.last_step_s), "ARKStepSetInitStep");
  m.initialised = s.ok();
  return s;
}

void ErkIntegrator::ForgetStep() { impl_->last_step_s = 0.0; }

IntegratorStatus ErkIntegrator::StepTo(double t_out, std::span<double> x_out) {
  auto& m = *impl_;
  if (!m.initialised) return {-102, "ErkIntegrator::StepTo before Reset"};
  if (static_cast<int>(x_out.size()) != n_) return {-100, "ErkIntegrator::StepTo: state size mismatch"};
  auto s = Check(ARKStepSetStopTime(m.mem, t_out), "ARKStepSetStopTime");
  if (!s.ok()) return s;
  realtype t_reached = 0.0;
  s = Check(ARKStepEvolve(m.mem, t_out, m.y, &t_reached, ARK_NORMAL), "ARKStepEvolve");
  if (!s.ok()) return s;
  // The step the error test would take next (not the last one, which the stop
  // time may have cut short).
  double h_next = 0.0;
  if (ARKStepGetCurrentStep(m.mem, &h_next) == ARK_SUCCESS && h_next > 0.0) m.last_step_s = h_next;
  const double* y = N_VGetArrayPointer(m.y);
  for (int i = 0; i < n_; ++i) x_out[i] = y[i];
  return s;
}

long ErkIntegrator::rhs_evaluations() const { return impl_->rhs_evals_before_reset + impl_->Counter(false); }

long ErkIntegrator::internal_steps() const { return impl_->steps_before_reset + impl_->Counter(true); }

}  // namespace hrsg::plant
