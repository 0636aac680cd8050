// The contract every tuner honours (tuners/tuner.h), run over every tuner id
// of the registry (supervisor::TunerIds(), built by supervisor::MakeTuners)
// through the common interface tuners::GainTuner only. No tuner is special-
// cased: a new registry entry is covered by adding nothing.
//
// What tuner.h (and the registry) promise, and what is asserted here:
//   C1  Propose never throws; a shipped tuner's DoPropose does not throw on
//       any observation either (threw() stays false, exception_count() 0,
//       last_exception() empty), so it is never failed by an exception.
//   C2  every proposal is finite and inside the envelope the registry pairs
//       it with (GainEnvelope::Contains, exact: learners clamp to the box),
//       or it is flagged: health() kFailed or threw(), which the supervisor
//       rejects. health() reports kFailed only while threw() holds.
//   C3  deterministic for a seed: two instances built from the same context
//       and fed the same observations propose bit-identical gains and go
//       through the same health states.
//   C4  NaN and +-Inf in any observation field (valid false, as the run
//       loop marks it, and valid true, a source that cannot provide the
//       field) make no tuner throw nor propose non-finite or out-of-envelope
//       gains unflagged; after the bad samples, finite in-envelope unflagged
//       proposals go on.
//   C5  learning tuners do not learn from an invalid observation: what an
//       observation with valid false carries does not reach any later
//       proposal (two instances fed different contents there propose the
//       same bits afterwards).
//   C6  finite but absurd measurements (valid true) give finite in-envelope
//       proposals or flagged ones, never an exception.
//   C7  name() is the registry id.
// The interface has no Track or reset: a tuner sees the applied command in
// every Observation instead (tuner.h), which C3/C5 exercise; LstmTuner's own
// Reset() is not part of it and is tested in lstm_tuner_test.cc.
// No timing is asserted (the time budget is the supervisor's, tested there).
// TunerContractSelfCheck shows the checks fail on tuners that break C1/C2.
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "estimators/leak_estimator.h"
#include "supervisor/tuner_registry.h"
#include "tests/support/closed_loop.h"
#include "tests/support/fixtures.h"
#include "tuners/gains.h"
#include "tuners/tuner.h"

namespace hrsg::tuners {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::uint64_t kSeed = 7;

supervisor::TunerContext Context() {
  supervisor::TunerContext c;
  c.seed = kSeed;
  return c;
}

/// The tuner `id` as the registry builds it, with its envelope.
supervisor::TunerEntry Make(const std::string& id) {
  std::vector<supervisor::TunerEntry> all = supervisor::MakeTuners(Context());
  const std::vector<std::string> ids = supervisor::TunerIds();
  for (size_t i = 0; i < ids.size(); ++i)
    if (ids[i] == id) return std::move(all.at(i));
  ADD_FAILURE() << "no tuner '" << id << "' in the registry";
  return {};
}

/// Observations of a run: a 0.2 kg/s leak at 300 s and an exhaust ramp
/// 530 -> 550 degC over 100-400 s, the reduced plant under the PI baseline
/// with the leak estimator, each observation built as the run loop builds it
/// (test_support::RunClosedLoop). Every tuner sees them in shadow mode, as
/// the supervisor feeds the tuners that are not in control.
const std::vector<Observation>& LoopObservations() {
  static const std::vector<Observation> obs = [] {
    scenarios::Scenario sc = test_support::SteadyScenario(600.0, kSeed);
    sc.exhaust_temp_c = scenarios::Schedule({{0.0, 530.0}, {100.0, 530.0}, {400.0, 550.0}});
    test_support::AddLeak(sc, 300.0, 0.2);
    std::vector<Observation> v;
    for (const auto& r : test_support::RunClosedLoop(sc, {.estimator = estimators::LeakEstimatorConfig{}}))
      v.push_back(r.obs);
    return v;
  }();
  return obs;
}

/// Bits of a proposal, so that two NaN proposals compare equal and -0 != +0.
std::array<std::uint64_t, 3> Bits(const Gains& g) {
  return {std::bit_cast<std::uint64_t>(g.kp), std::bit_cast<std::uint64_t>(g.ki), std::bit_cast<std::uint64_t>(g.kff)};
}

std::string Show(const Gains& g) {
  std::ostringstream os;
  os.precision(17);
  os << "{kp " << g.kp << ", ki " << g.ki << ", kff " << g.kff << "}";
  return os.str();
}

/// C1 + C2 for one proposal; true if it held (so loops can stop at the first break).
bool Honours(const GainTuner& t, const GainEnvelope& env, const Gains& g, const std::string& where) {
  bool ok = true;
  const bool flagged = t.threw() || t.health() == TunerHealth::kFailed;
  if (!flagged && !(g.finite() && env.Contains(g))) {
    ADD_FAILURE() << where << ": unflagged proposal " << Show(g) << " is "
                  << (g.finite() ? "outside the envelope: " + env.Violation(g) : std::string("not finite"));
    ok = false;
  }
  if (t.health() == TunerHealth::kFailed && !t.threw()) {
    ADD_FAILURE() << where << ": health kFailed while threw() is false (tuner.h: kFailed only while threw() holds)";
    ok = false;
  }
  if (t.threw() || t.exception_count() != 0 || !t.last_exception().empty()) {
    ADD_FAILURE() << where << ": DoPropose threw: " << t.last_exception() << " (" << t.exception_count() << " times)";
    ok = false;
  }
  return ok;
}

/// Field `f` of an observation by index (the channels C4 corrupts).
struct Field {
  const char* name;
  double Observation::*member;
};
const std::vector<Field>& Fields() {
  static const std::vector<Field> f{
      {"dt_s", &Observation::dt_s},
      {"r_c", &Observation::r_c},
      {"y_c", &Observation::y_c},
      {"e_c", &Observation::e_c},
      {"x2_c", &Observation::x2_c},
      {"t_in_c", &Observation::t_in_c},
      {"t_gt_c", &Observation::t_gt_c},
      {"steam_flow_kg_s", &Observation::steam_flow_kg_s},
      {"u_applied_kg_s", &Observation::u_applied_kg_s},
      {"leak_estimate_kg_s", &Observation::leak_estimate_kg_s},
      {"leak_sigma_kg_s", &Observation::leak_sigma_kg_s},
  };
  return f;
}

class TunerContract : public ::testing::TestWithParam<std::string> {};

// C7: the registry's ids are the tuners' names, in the registry's order.
TEST_P(TunerContract, NameIsTheRegistryId) {
  const supervisor::TunerEntry e = Make(GetParam());
  ASSERT_NE(e.tuner, nullptr);
  EXPECT_EQ(e.tuner->name(), GetParam());
  EXPECT_TRUE(e.envelope.Validate().empty()) << e.envelope.Validate();
}

// C1, C2 over a closed-loop run with a load ramp and a leak.
TEST_P(TunerContract, ProposalsAreFiniteAndInsideTheEnvelopeOrFlagged) {
  supervisor::TunerEntry e = Make(GetParam());
  ASSERT_NE(e.tuner, nullptr);
  int unflagged = 0;
  for (const Observation& o : LoopObservations()) {
    const Gains g = e.tuner->Propose(o);
    if (!Honours(*e.tuner, e.envelope, g, "t " + std::to_string(o.t_s))) return;
    unflagged += !(e.tuner->threw() || e.tuner->health() == TunerHealth::kFailed);
  }
  // On these nominal observations no shipped tuner has a reason to flag itself.
  EXPECT_EQ(unflagged, static_cast<int>(LoopObservations().size()));
  EXPECT_NE(e.tuner->health(), TunerHealth::kFailed);
}

// C3: same seed, same observations: the same bits and the same health.
TEST_P(TunerContract, SameSeedAndObservationsGiveBitIdenticalProposals) {
  supervisor::TunerEntry a = Make(GetParam()), b = Make(GetParam());
  ASSERT_NE(a.tuner, nullptr);
  ASSERT_NE(b.tuner, nullptr);
  ASSERT_NE(a.tuner.get(), b.tuner.get());
  long differing = 0;
  for (const Observation& o : LoopObservations()) {
    const Gains ga = a.tuner->Propose(o), gb = b.tuner->Propose(o);
    if (Bits(ga) != Bits(gb) && differing++ == 0)
      ADD_FAILURE() << "t " << o.t_s << ": " << Show(ga) << " vs " << Show(gb);
    EXPECT_EQ(a.tuner->health(), b.tuner->health()) << "t " << o.t_s;
    EXPECT_EQ(a.tuner->health_detail(), b.tuner->health_detail()) << "t " << o.t_s;
  }
  EXPECT_EQ(differing, 0);
}

// C4: every field NaN, +Inf, -Inf for 5 steps, with valid false (the run
// loop's marking) and valid true, one tuner through all 66 episodes, each
// followed by 40 good steps (more than the LSTM's window of 30).
TEST_P(TunerContract, NonFiniteObservationFieldsNeitherThrowNorGiveUnflaggedBadGains) {
  supervisor::TunerEntry e = Make(GetParam());
  ASSERT_NE(e.tuner, nullptr);
  const std::vector<Observation>& good = LoopObservations();
  size_t k = 0;
  auto next = [&] { return good[k++ % good.size()]; };
  for (int i = 0; i < 60; ++i) ASSERT_TRUE(Honours(*e.tuner, e.envelope, e.tuner->Propose(next()), "warm-up"));
  for (const Field& f : Fields())
    for (double bad : {kNaN, kInf, -kInf})
      for (bool valid : {false, true}) {
        std::ostringstream where;
        where << f.name << " = " << bad << (valid ? " (valid)" : " (invalid)");
        for (int i = 0; i < 5; ++i) {
          Observation o = next();
          o.*f.member = bad;
          if (f.member == &Observation::y_c || f.member == &Observation::r_c) o.e_c = o.r_c - o.y_c;  // as the loop derives e
          o.valid = valid;
          Gains g;
          EXPECT_NO_THROW(g = e.tuner->Propose(o)) << where.str();
          if (!Honours(*e.tuner, e.envelope, g, where.str() + ", bad step " + std::to_string(i))) return;
        }
        for (int i = 0; i < 40; ++i) {
          const Gains g = e.tuner->Propose(next());
          if (!Honours(*e.tuner, e.envelope, g, where.str() + ", good step " + std::to_string(i) + " after it")) return;
        }
        // Back to business: not flagged after the good steps.
        EXPECT_FALSE(e.tuner->threw()) << where.str();
        EXPECT_NE(e.tuner->health(), TunerHealth::kFailed) << where.str();
      }
}

// C5: 20 invalid observations carrying different (finite) contents in two
// instances; every later proposal the same bits.
TEST_P(TunerContract, WhatAnInvalidObservationCarriesDoesNotReachLaterProposals) {
  supervisor::TunerEntry a = Make(GetParam()), b = Make(GetParam());
  ASSERT_NE(a.tuner, nullptr);
  ASSERT_NE(b.tuner, nullptr);
  const std::vector<Observation>& obs = LoopObservations();
  const size_t split = 320;  // after the leak's onset, mid-ramp
  for (size_t i = 0; i < split; ++i) {
    a.tuner->Propose(obs[i]);
    b.tuner->Propose(obs[i]);
  }
  for (int i = 0; i < 20; ++i) {
    Observation oa = obs[split], ob = obs[split];
    oa.valid = ob.valid = false;
    // Two different stories the bad samples tell: hot and rising, cold and falling.
    oa.y_c = 530.0 + i, ob.y_c = 500.0 - i;
    oa.e_c = oa.r_c - oa.y_c, ob.e_c = ob.r_c - ob.y_c;
    oa.x2_c += 20.0, ob.x2_c -= 20.0;
    oa.t_gt_c += 15.0, ob.t_gt_c -= 15.0;
    oa.steam_flow_kg_s *= 1.3, ob.steam_flow_kg_s *= 0.7;
    oa.u_applied_kg_s = 1.9, ob.u_applied_kg_s = 0.1;
    ASSERT_TRUE(Honours(*a.tuner, a.envelope, a.tuner->Propose(oa), "invalid a"));
    ASSERT_TRUE(Honours(*b.tuner, b.envelope, b.tuner->Propose(ob), "invalid b"));
  }
  long differing = 0;
  for (size_t i = split + 1; i < obs.size(); ++i) {
    const Gains ga = a.tuner->Propose(obs[i]), gb = b.tuner->Propose(obs[i]);
    if (Bits(ga) != Bits(gb) && differing++ == 0)
      ADD_FAILURE() << "t " << obs[i].t_s << ", after the invalid samples: " << Show(ga) << " vs " << Show(gb);
  }
  EXPECT_EQ(differing, 0);
}

// C6: finite but absurd measurements, marked valid.
TEST_P(TunerContract, AbsurdFiniteObservationsGiveInEnvelopeOrFlaggedProposals) {
  supervisor::TunerEntry e = Make(GetParam());
  ASSERT_NE(e.tuner, nullptr);
  const std::vector<Observation>& good = LoopObservations();
  for (int i = 0; i < 60; ++i) e.tuner->Propose(good[static_cast<size_t>(i)]);
  const double absurd[] = {0.0, -273.15, 1.0e6, -1.0e6, 1.0e300, -1.0e300, 5e-324};
  int step = 60;
  for (const Field& f : Fields())
    for (double v : absurd) {
      Observation o = good[static_cast<size_t>(step++) % good.size()];
      o.*f.member = v;
      Gains g;
      EXPECT_NO_THROW(g = e.tuner->Propose(o));
      std::ostringstream where;
      where << f.name << " = " << v;
      if (!Honours(*e.tuner, e.envelope, g, where.str())) return;
    }
}

std::string IdName(const ::testing::TestParamInfo<std::string>& info) { return info.param; }

INSTANTIATE_TEST_SUITE_P(AllTuners, TunerContract, ::testing::ValuesIn(supervisor::TunerIds()), IdName);

// The instantiation covers what the registry builds, in its order.
TEST(TunerContractCoverage, EveryRegisteredTunerIsCovered) {
  const std::vector<supervisor::TunerEntry> all = supervisor::MakeTuners(Context());
  const std::vector<std::string> ids = supervisor::TunerIds();
  ASSERT_EQ(all.size(), ids.size());
  for (size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(all[i].tuner->name(), ids[i]);
  EXPECT_GE(ids.size(), 6u);
}

// The check can fail: tuners that break C1 or C2 are caught by it.
class OutOfEnvelopeTuner final : public GainTuner {
 public:
  std::string_view name() const override { return "out_of_envelope"; }
  TunerHealth health() const override { return TunerHealth::kOk; }

 protected:
  Gains DoPropose(const Observation&) override { return {1.0e6, 1.0e-3, 0.02}; }
};

class FailedWithoutThrowingTuner final : public GainTuner {
 public:
  std::string_view name() const override { return "failed_without_throwing"; }
  TunerHealth health() const override { return TunerHealth::kFailed; }

 protected:
  Gains DoPropose(const Observation&) override { return {kNaN, kNaN, kNaN}; }
};

class ThrowingTuner final : public GainTuner {
 public:
  std::string_view name() const override { return "throwing"; }
  TunerHealth health() const override { return threw_ ? TunerHealth::kFailed : TunerHealth::kOk; }

 protected:
  Gains DoPropose(const Observation&) override { throw std::runtime_error("diverged"); }
};

TEST(TunerContractSelfCheck, CatchesABrokenTuner) {
  const GainEnvelope env;
  const Observation o = test_support::NominalObservation();
  OutOfEnvelopeTuner out;
  EXPECT_NONFATAL_FAILURE(Honours(out, env, out.Propose(o), "self-check"), "outside the envelope");
  FailedWithoutThrowingTuner failed;
  EXPECT_NONFATAL_FAILURE(Honours(failed, env, failed.Propose(o), "self-check"), "kFailed while threw() is false");
  ThrowingTuner throwing;
  EXPECT_NONFATAL_FAILURE(Honours(throwing, env, throwing.Propose(o), "self-check"), "DoPropose threw: diverged");
  // A flagged non-finite proposal is allowed (the supervisor rejects it), but a throw is not.
  FixedGainTuner fine("fine", {0.1, 1.0e-3, 0.02});
  EXPECT_TRUE(Honours(fine, env, fine.Propose(o), "self-check"));
}

}  // namespace
}  // namespace hrsg::tuners
