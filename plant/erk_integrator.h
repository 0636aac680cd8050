#pragma once
/// @file RAII wrapper of SUNDIALS 6.4 ARKODE's ARKStep as an adaptive explicit
/// Runge-Kutta integrator (Dormand-Prince 5(4) by default), with the same
/// Reset / StepTo contract as CvodeIntegrator.
///
/// For small non-stiff systems whose inputs jump at every control step (the
/// reduced plant): a one-step method has no history to rebuild after a
/// restart, where CVODE's BDF starts again at order 1 with tiny steps, and it
/// needs no Jacobian, Newton iteration or LU. Every ARKODE return flag is
/// checked and turned into an IntegratorStatus.

#include <functional>
#include <memory>
#include <span>

#include "plant/cvode_integrator.h"  // IntegratorStatus

namespace hrsg::plant {

struct ErkOptions {
  double rel_tol{1e-9};   ///< relative tolerance of ARKODE's local error test
  double abs_tol{1e-8};   ///< absolute tolerance, same units as the states
  long max_steps{20000};  ///< internal steps allowed per StepTo
  /// ARKODE ERK Butcher table (ARKODE_ERKTableID); 8 = ARKODE_DORMAND_PRINCE_7_4_5.
  int table{8};
};

class ErkIntegrator {
 public:
  /// xdot = f(t, x). Return 0 on success, > 0 for a recoverable failure
  /// (ARKODE retries with a smaller step), < 0 to stop. Non-finite outputs
  /// are treated as recoverable failures by the wrapper.
  using Rhs = std::function<int(double t, const double* x, double* xdot)>;

  /// @throws std::runtime_error if SUNDIALS cannot allocate or set up.
  ErkIntegrator(int n, Rhs rhs, ErkOptions options = {});
  ~ErkIntegrator();
  ErkIntegrator(const ErkIntegrator&) = delete;
  ErkIntegrator& operator=(const ErkIntegrator&) = delete;

  /// (Re)initialises the solver at t0 with state x0: called at every input
  /// discontinuity. The first internal step is the last accepted step of the
  /// previous interval (ARKODE's own estimate on the first call), which
  /// spares the initial-step heuristic's right-hand sides; the error test
  /// still decides every step.
  IntegratorStatus Reset(double t0, std::span<const double> x0);
  /// Integrates to exactly t_out (stop time set, no overshoot) into x_out.
  IntegratorStatus StepTo(double t_out, std::span<double> x_out);
  /// Forgets the step carried from the last StepTo: the next Reset starts
  /// as on a fresh integrator (a state set from outside, not continued).
  void ForgetStep();

  int size() const { return n_; }
  long rhs_evaluations() const;  ///< cumulative over the integrator's life
  long internal_steps() const;   ///< cumulative over the integrator's life

 private:
  struct Impl;
  int n_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hrsg::plant
