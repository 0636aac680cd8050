#pragma once
/// @file The reduced model run as a plant: the paper's two states plus the
/// primary superheater that feeds the desuperheater and the valve actuator.
///
/// States: [x1, x2, T_in, u_v]
///   dT_in/dt = (T_in,ss(T_gt, m_s) - T_in) / tau_p,
///   T_in,ss  = t_in_nominal + a_gt (T_gt - 530) + a_m (m_s - 65)
///   (x1, x2) per ReducedModel with s = u_v + f and dT_in/dt from above,
///   du_v/dt per ValveRate.
/// Integrated by default with ARKODE's explicit Dormand-Prince 5(4) pair
/// (adaptive, plant/erk_integrator.h), re-initialised at the start of every
/// control step because every input is held and may jump; CVODE's BDF with
/// the analytic dense Jacobian remains selectable (ReducedPlantParams::
/// integrator) and is the tight-tolerance reference of the tests. The system
/// is not stiff at the control step: its time constants are 3 s (valve),
/// 25 s (desuperheater), 90 s (final superheater) and 120 s (primary
/// superheater), so an explicit method's stability limit (~3.3 / |lambda| =
/// 10 s for DP5) is far above the steps its error test takes (~0.1-1 s).

#include <array>
#include <memory>

#include "plant/cvode_integrator.h"
#include "plant/erk_integrator.h"
#include "plant/plant.h"
#include "plant/reduced_model.h"

namespace hrsg::plant {

/// Primary superheater lumped as a first-order lag on a linear steady map.
struct PrimarySuperheaterParams {
  /// DSH inlet temperature at the nominal point (T_gt 530 degC, 65 kg/s) [degC]:
  /// a 20 degC margin below the setpoint, the primary stage's outlet.
  double t_in_nominal_c{495.0};
  /// Sensitivity to exhaust temperature [degC/degC]: the primary superheater
  /// sits downstream of the final one on the gas path and sees a tempered
  /// swing; 0.10.
  double gain_per_tgt{0.10};
  /// Sensitivity to steam flow [degC per kg/s]: more steam, same heat, lower
  /// outlet; -0.5.
  double gain_per_flow_c_per_kg_s{-0.5};
  /// Lag [s]: the primary stage's metal and steam hold-up, 120 s.
  double tau_s{120.0};
  std::string Validate() const;
  double SteadyInlet(double t_gt_c, double steam_flow_kg_s) const {
    return t_in_nominal_c + gain_per_tgt * (t_gt_c - 530.0) + gain_per_flow_c_per_kg_s * (steam_flow_kg_s - 65.0);
  }
};

/// Which integrator advances the reduced plant.
enum class ReducedIntegrator {
  kErk,  ///< ARKODE ARKStep, explicit Dormand-Prince 5(4), `erk` options (default)
  kBdf,  ///< CVODE BDF, Newton with the analytic dense Jacobian, `cvode` options
};

struct ReducedPlantParams {
  ReducedModelParams model;
  PrimarySuperheaterParams primary;
  ValveParams valve;
  ReducedIntegrator integrator{ReducedIntegrator::kErk};
  /// DP5 with rel_tol 1e-9, abs_tol 1e-8 (degC, kg/s), the first step of each
  /// control step the last one the error test chose: 21 right-hand sides per
  /// 1 s step against BDF's 36 at rel_tol 1e-10, and 15x closer to a
  /// rel_tol 1e-13 BDF reference over a 4000 s closed-loop-like command
  /// sequence (max 9e-8 against 1.4e-6 degC; tests/plant/
  /// reduced_plant_test.cc, ReducedPlantIntegration.*). A one-step method
  /// does not restart at order 1, so its local errors do not pile up the way
  /// BDF's do below.
  ErkOptions erk{.rel_tol = 1e-9, .abs_tol = 1e-8};
  /// BDF (integrator kBdf): tighter than the CvodeOptions defaults: the solver restarts at every 1 s
  /// control step at order 1, and the local errors then add up step after
  /// step (rel_tol 1e-7 drifts ~3e-3 degC from a fine reference in 200 s);
  /// 1e-10 keeps the drift ~1e-5 degC at ~2x the right-hand-side evaluations
  /// (tests/plant/reduced_plant_test.cc).
  CvodeOptions cvode{.rel_tol = 1e-10, .abs_tol = 1e-8};
};

class ReducedPlant final : public Plant {
 public:
  static constexpr int kStates = 4;
  enum Index { kX1 = 0, kX2 = 1, kTin = 2, kValve = 3 };

  /// @throws std::invalid_argument naming the field if params are invalid.
  explicit ReducedPlant(ReducedPlantParams params = {});

  std::string_view name() const override { return "reduced"; }
  double InitializeSteady(double t0_s, const ExogenousInputs& in, double y_target_c) override;
  IntegratorStatus Advance(double u_cmd_kg_s, const ExogenousInputs& in, double dt_s) override;
  PlantOutputs Outputs() const override;
  const ValveParams& valve() const override { return params_.valve; }

  const ReducedModel& model() const { return model_; }
  const std::array<double, kStates>& state() const { return x_; }
  /// Sets the full state (tests, replay of a known condition).
  void SetState(double t_s, const std::array<double, kStates>& x, const ExogenousInputs& in, double u_cmd_kg_s);
  /// Right-hand side for the held inputs (exposed for tests and benchmarks).
  void Rhs(const double* x, double* xdot) const;
  /// Right-hand sides evaluated by the integrator so far (ERK stages, or
  /// CVODE's count, which excludes its Jacobian: that one is analytic).
  long rhs_evaluations() const { return erk_ ? erk_->rhs_evaluations() : bdf_->rhs_evaluations(); }

 private:
  void Jac(const double* x, double* jac) const;

  ReducedPlantParams params_;
  ReducedModel model_;
  std::unique_ptr<ErkIntegrator> erk_;   // integrator kErk
  std::unique_ptr<CvodeIntegrator> bdf_; // integrator kBdf
  std::array<double, kStates> x_{};
  double t_s_{0.0};
  ExogenousInputs held_{};
  double u_cmd_held_{0.0};
};

}  // namespace hrsg::plant
