// CvodeIntegrator (core/include/storesep/core/cvode_integrator.hpp): the data
// grid it shares with Adams-Moulton, events (roots and known-time events) that
// no step straddles, the closed-form ejector cases, restart from a snapshot,
// and errors a user can read.
#include "storesep/core/cvode_integrator.hpp"

#include <fmt/core.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/units.hpp"
#include "support/configs.hpp"
#include "support/run.hpp"
#include "support/test_sources.hpp"
#include "support/vector_sink.hpp"

namespace storesep::core {
namespace {

std::string Sci(double v) { return fmt::format("{:.3e}", v); }

using storesep::testing::RunAll;
using storesep::testing::TwoThousandPoundStore;
using storesep::testing::VectorSink;
using storesep::testing::ZeroAero;
using ::testing::HasSubstr;

RunConfig Cvode(RunConfig c, IntegratorMethod m = IntegratorMethod::kCvodeAdams) {
  c.integration.method = m;
  return c;
}

// A one-dimensional fall along Z_I in the 21-state layout, for tests that need
// to see every right-hand-side evaluation: wdot = a1 before the event, a2
// after it; zdot = w. The event function is t - t_c (kTime), or z - z_c with
// the switch latched by the test after the event point (kLatched, like
// Commit) or taken from the state itself at every evaluation (kStateSwitched,
// like a piston force that is zero once the stroke reaches the cutoff).
enum class Switch { kTime, kLatched, kStateSwitched };

class FallSystem final : public IntegratedSystem {
 public:
  FallSystem(Switch mode, double a1, double a2, double t_c, double z_c)
      : mode_(mode), a1_(a1), a2_(a2), t_c_(t_c), z_c_(z_c) {}
  void Derivative(double t, const StateVector& P, const Coefficients&, StateVector* Pdot) override {
    evaluation_times.push_back(t);
    Pdot->setZero();
    bool after = latched;
    if (mode_ == Switch::kTime) after = t >= t_c_;
    if (mode_ == Switch::kStateSwitched) after = P(state::kZI) >= z_c_;
    (*Pdot)(state::kW) = after ? a2_ : a1_;
    (*Pdot)(state::kZI) = P(state::kW);
  }
  AeroSample Sample(double, const StateVector&) override { return {}; }
  int EventCount() const override { return 1; }
  void Events(double t, const StateVector& P, double* g) override {
    g[0] = mode_ == Switch::kTime ? t - t_c_ : (latched ? 1.0 : P(state::kZI) - z_c_);
  }
  bool latched = false;
  std::vector<double> evaluation_times;

 private:
  Switch mode_;
  double a1_, a2_, t_c_, z_c_;
};

CvodeOptions FallOptions() {
  CvodeOptions o;
  o.dt_s = 0.001;
  o.kint = 10;
  return o;
}

// Free fall through the whole integrator: CVODE integrates the constant
// acceleration essentially exactly (the tolerance is CVODE's error at rtol
// 1e-10 on positions of order 16 ft, plus round-off).
TEST(CvodeIntegratorTest, FreeFallMatchesExactSolutionWithAdamsAndBdf) {
  for (IntegratorMethod m : {IntegratorMethod::kCvodeAdams, IntegratorMethod::kCvodeBdf}) {
    RunConfig c = TwoThousandPoundStore();
    c.flight.dive_deg = 30.0;
    c.flight.bank_deg = -20.0;
    const auto points = RunAll(Cvode(c, m), ZeroAero{});
    const double g = kGravity_fps2, gm = DegToRad(30.0), ph = DegToRad(-20.0);
    const Vec3 a(g * std::sin(gm), g * std::cos(gm) * std::sin(ph),
                 g * std::cos(gm) * std::cos(ph));
    double worst = 0.0;
    for (const auto& p : points) {
      const double t = p[Column::kT];
      const Vec3 x(p[Column::kX], p[Column::kY], p[Column::kZ]);
      worst = std::max(worst, (x - 0.5 * a * t * t).cwiseAbs().maxCoeff());
    }
    EXPECT_LT(worst, 1e-9) << IntegratorMethodName(m);
    EXPECT_EQ(points.back()[Column::kT], 1.0) << IntegratorMethodName(m);
  }
}

// The output grid is the Adams-Moulton data grid, bit for bit (both compute
// t0 + n dt/2 from an integer n): 0, D/2, D, 3D/2, 2D, 3D, ... for D = K_int dt.
TEST(CvodeIntegratorTest, DataPointsFallOnTheAdamsMoultonGridExactly) {
  for (int kint : {1, 10}) {
    RunConfig c = TwoThousandPoundStore();
    c.integration.kint = kint;
    c.initial.t_s = 0.1;
    c.termination.t_final_s = 0.35;
    const auto am = RunAll(c, ZeroAero{});
    const auto cv = RunAll(Cvode(c), ZeroAero{});
    ASSERT_EQ(am.size(), cv.size()) << "K_int " << kint;
    for (std::size_t i = 0; i < am.size(); ++i) {
      EXPECT_EQ(am[i][Column::kT], cv[i][Column::kT]) << "K_int " << kint << " point " << i;
      EXPECT_EQ(cv[i][Column::kDataPoint], 1.0);
    }
  }
}

// A known-time event (t - t_c): CVODE stops just below t_c, no evaluation of
// the right-hand side lies after t_c (nor at it, but for the one that gives
// Pdot_event at the event point), the point is at t_c exactly, and the
// trajectory is the exact one.
TEST(CvodeIntegratorTest, TimeEventStopsExactlyAtTheCutoffWithoutEvaluatingPastIt) {
  const double a1 = 200.0, a2 = 32.174, t_c = 0.0503;  // t_c off the data grid
  FallSystem sys(Switch::kTime, a1, a2, t_c, 0.0);
  CvodeIntegrator cv(&sys, FallOptions(), 0.0, StateVector::Zero());
  double t_event = std::numeric_limits<double>::quiet_NaN();
  while (cv.t() < 0.2) {
    sys.evaluation_times.clear();
    ASSERT_EQ(cv.Step(), StepStatus::kOk);
    if (cv.at_event()) {
      t_event = cv.t();
      // Every evaluation before t_c, but the one at the event point itself
      // (Pdot_event, with the flags as before the commit).
      int at_event = 0;
      for (double t : sys.evaluation_times) {
        EXPECT_LE(t, t_c);
        if (t == t_c) ++at_event;
      }
      EXPECT_EQ(at_event, 1);
      EXPECT_FALSE(cv.at_data_point());
      EXPECT_NEAR(cv.Pdot_left()(state::kW), a1, 1e-6);
    }
  }
  EXPECT_EQ(t_event, t_c);
  EXPECT_EQ(cv.events(), 1);
  const double t = cv.t(), wc = a1 * t_c, zc = 0.5 * a1 * t_c * t_c;
  EXPECT_NEAR(cv.P()(state::kW), wc + a2 * (t - t_c), 1e-9);
  EXPECT_NEAR(cv.P()(state::kZI), zc + wc * (t - t_c) + 0.5 * a2 * (t - t_c) * (t - t_c), 1e-9);
}

// Several known-time events through the whole model: the two pistons' time
// cutoffs and a delayed thrust onset each give an event point at exactly its
// time, in order.
TEST(CvodeIntegratorTest, EveryTimeEventOfTheModelLandsExactly) {
  RunConfig c = TwoThousandPoundStore();
  c.ejector.mode = EjectMode::kTime;
  c.ejector.x_fe_ft = 3.41;
  c.ejector.dx_ae_ft = 1.65;
  c.ejector.forward.poly1_lb = {2400.0, 0, 0, 0, 0, 0};
  c.ejector.aft.poly1_lb = {9600.0, 0, 0, 0, 0, 0};
  c.ejector.forward.cutoff = 0.0503;
  c.ejector.aft.cutoff = 0.0707;
  c.thrust.mode = ThrustMode::kTimeDelay;
  c.thrust.delay_s = 0.1234;
  c.thrust.poly1_lb = {500.0, 0, 0, 0, 0, 0};
  c.integration.record_every_step = true;
  std::vector<double> events;
  for (const TrajectoryPoint& p : RunAll(Cvode(c), ZeroAero{})) {
    if (p[Column::kDataPoint] == 0.0) events.push_back(p[Column::kT]);
  }
  EXPECT_THAT(events, ::testing::ElementsAre(0.0503, 0.0707, 0.1234));
}

// A state event, with the switch latched after the event point (as Commit
// latches E1FLAG) or taken from the state at every evaluation: the root is
// located to the accuracy of the trajectory itself (z error / zdot, about
// 1e-11 s at rtol 1e-10), the interval that ended at the root is integrated
// again so that no step straddles the switch (the pre-event derivative at
// the event point is exactly a1), and the next Step restarts from the event.
TEST(CvodeIntegratorTest, StateEventIsLocatedWithoutAStepAcrossTheSwitch) {
  for (Switch mode : {Switch::kLatched, Switch::kStateSwitched}) {
    const double a1 = 200.0, a2 = 32.174, z_c = 0.33;
    const double t_c = std::sqrt(2.0 * z_c / a1);
    FallSystem sys(mode, a1, a2, 0.0, z_c);
    CvodeIntegrator cv(&sys, FallOptions(), 0.0, StateVector::Zero());
    double t_event = std::numeric_limits<double>::quiet_NaN();
    while (cv.t() < 0.2) {
      ASSERT_EQ(cv.Step(), StepStatus::kOk);
      if (cv.at_event()) {
        t_event = cv.t();
        EXPECT_EQ(cv.Pdot_left()(state::kW), a1);
        EXPECT_GE(cv.P()(state::kZI), z_c);  // the point is past the criterion
        sys.latched = true;                  // what Commit does
      }
    }
    EXPECT_NEAR(t_event, t_c, 1e-10);
    EXPECT_EQ(cv.events(), 1);
    const double t = cv.t(), wc = a1 * t_c;
    EXPECT_NEAR(cv.P()(state::kW), wc + a2 * (t - t_c), 1e-8);
    EXPECT_NEAR(cv.P()(state::kZI), z_c + wc * (t - t_c) + 0.5 * a2 * (t - t_c) * (t - t_c), 1e-8);
    RecordProperty(mode == Switch::kLatched ? "latched_event_error_s" : "switched_event_error_s",
                   Sci(std::abs(t_event - t_c)));
  }
}

// Ejector-augmented gravity release with both pistons at the cg and constant
// force F, cutoff by stroke (EJECT = 2) and by time (EJECT = 1): the closed
// form is z = (g + F/m) t^2 / 2 up to the cutoff, t_c = sqrt(2 stroke / (g + F/m)),
// then free fall. CVODE's event lands on t_c to 1e-9 s (the acceptance
// criterion; measured about 1e-15 s) and its trajectory is the exact one.
TEST(CvodeIntegratorTest, EjectorCutoffEventLandsOnTheClosedFormTime) {
  for (EjectMode mode : {EjectMode::kStroke, EjectMode::kTime}) {
    RunConfig c = TwoThousandPoundStore();
    c.ejector.mode = mode;
    c.ejector.x_fe_ft = c.store.x_cg_ft;  // X_E1 = 0
    c.ejector.dx_ae_ft = 0.0;             // X_E2 = 0
    c.ejector.forward.poly1_lb = c.ejector.aft.poly1_lb = {6000.0, 0, 0, 0, 0, 0};
    const double m = 2000.0 / kGravity_fps2, a = kGravity_fps2 + 12000.0 / m, stroke = 0.33;
    const double t_c = std::sqrt(2.0 * stroke / a);
    c.ejector.forward.cutoff = c.ejector.aft.cutoff = mode == EjectMode::kStroke ? stroke : t_c;
    c.integration.record_every_step = true;  // event points are recorded
    const auto points = RunAll(Cvode(c), ZeroAero{});
    std::vector<double> events;
    for (const auto& p : points) {
      if (p[Column::kDataPoint] == 0.0) events.push_back(p[Column::kT]);
    }
    ASSERT_EQ(events.size(), 1u) << "both pistons cut off at the same root";
    EXPECT_NEAR(events[0], t_c, 1e-9);
    RecordProperty(mode == EjectMode::kStroke ? "stroke_event_error_s" : "time_event_error_s",
                   Sci(std::abs(events[0] - t_c)));
    const TrajectoryPoint& last = points.back();
    const double t = last[Column::kT], vc = a * t_c, g = kGravity_fps2;
    EXPECT_NEAR(last[Column::kW], vc + g * (t - t_c), 1e-8);
    EXPECT_NEAR(last[Column::kZ], stroke + vc * (t - t_c) + 0.5 * g * (t - t_c) * (t - t_c), 1e-8);
  }
}

// A snapshot is a cold restart: the continued run agrees with the
// uninterrupted one to the tolerance (not bit for bit) on the same grid.
TEST(CvodeIntegratorTest, RestoredFromASnapshotContinuesOnTheSameGrid) {
  const Deck deck = LoadDecks({std::string(STORESEP_DATA_DIR) + "/decks/finned_store_2000lb.toml"});
  const RunConfig c = Cvode(deck.config);
  const ClosedFormAero aero(c.aero.closed_form);
  Simulation whole(c, aero);
  VectorSink all;
  whole.Run(&all, RecordHeader{});

  RunConfig first = c;
  first.termination.t_final_s = 0.5;
  Simulation part(first, aero);
  VectorSink head;
  part.Run(&head, RecordHeader{});
  StateSnapshot snap;
  part.Save(&snap);
  ASSERT_EQ(snap.strings.at("cvode.method"), "cvode_adams");
  Simulation rest(c, aero, snap);
  EXPECT_EQ(rest.t(), 0.5);
  VectorSink tail;
  rest.Run(&tail, RecordHeader{}, /*record_first=*/false);
  ASSERT_EQ(head.points.size() + tail.points.size(), all.points.size());
  double worst = 0.0;
  for (std::size_t i = 0; i < tail.points.size(); ++i) {
    const TrajectoryPoint& a = all.points[head.points.size() + i];
    EXPECT_EQ(a[Column::kT], tail.points[i][Column::kT]);
    worst = std::max(worst, std::abs(a[Column::kZ] - tail.points[i][Column::kZ]));
  }
  EXPECT_LT(worst, 1e-8);  // tolerance-level agreement after a cold restart
}

// Errors a user can read: the SUNDIALS flag, the time reached, a hint.
TEST(CvodeIntegratorTest, TooMuchWorkIsAReadableError) {
  FallSystem sys(Switch::kTime, 200.0, 32.174, 0.5, 0.0);
  CvodeOptions o = FallOptions();
  o.max_steps = 2;
  o.rtol = 1e-13;
  CvodeIntegrator cv(&sys, o, 0.0, StateVector::Zero());
  try {
    for (int i = 0; i < 100; ++i) cv.Step();
    FAIL() << "expected CV_TOO_MUCH_WORK";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("CV_TOO_MUCH_WORK"));
    EXPECT_THAT(e.what(), HasSubstr("at t = "));
    EXPECT_THAT(e.what(), HasSubstr("internal steps"));
  }
}

class ThrowingAero final : public AeroSource {
 public:
  AeroSample Evaluate(const AeroQuery& q) const override {
    if (q.t_s > 0.3) throw std::runtime_error("rig fault: balance overload");
    return {};
  }
  std::string Describe() const override { return "throws after 0.3 s (test)"; }
};

TEST(CvodeIntegratorTest, AnAeroSourceFaultPropagatesUnchanged) {
  const ThrowingAero aero;
  Simulation sim(Cvode(TwoThousandPoundStore()), aero);
  try {
    while (sim.t() < 1.0) sim.Step();
    FAIL() << "expected the source's exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "rig fault: balance overload");
  }
}

class FaultingAero final : public AeroSource {
 public:
  AeroSample Evaluate(const AeroQuery& q) const override {
    if (q.t_s > 0.3) throw SourceFault("rig: pitch travel limit");
    return {};
  }
  std::string Describe() const override { return "faults after 0.3 s (test)"; }
};

// A SourceFault inside CVODE's right-hand side ends the run cleanly at the last
// returned point (Simulation::Run's contract for every integrator). CVODE
// evaluates the source up to one internal step ahead of the point it returns
// (here steps of about 0.2 s: free fall is easy), so that point may lie well
// before the time of the fault.
TEST(CvodeIntegratorTest, ASourceFaultEndsTheRunAbortedAtTheLastPoint) {
  const FaultingAero aero;
  Simulation sim(Cvode(TwoThousandPoundStore()), aero);
  VectorSink sink;
  const RunSummary s = sim.Run(&sink, RecordHeader{});
  EXPECT_EQ(s.termination.kind, TerminationKind::kAborted);
  EXPECT_THAT(s.termination.reason, HasSubstr("rig: pitch travel limit"));
  EXPECT_LE(sim.t(), 0.3);
  EXPECT_GT(sim.t(), 0.0);
  EXPECT_EQ(sink.points.back()[Column::kT], sim.t());
  EXPECT_TRUE(sim.P().allFinite());
}

class DivergingAero final : public AeroSource {
 public:
  AeroSample Evaluate(const AeroQuery& q) const override {
    AeroSample s;
    s.coefficients.CN = q.t_s > 0.2 ? std::numeric_limits<double>::quiet_NaN() : 0.0;
    return s;
  }
  std::string Describe() const override { return "NaN after 0.2 s (test)"; }
};

TEST(CvodeIntegratorTest, ANonFiniteRightHandSideEndsTheRunAbnormally) {
  const DivergingAero aero;
  Simulation sim(Cvode(TwoThousandPoundStore()), aero);
  VectorSink sink;
  const RunSummary s = sim.Run(&sink, RecordHeader{});
  EXPECT_EQ(s.termination.kind, TerminationKind::kNonFinite);
  EXPECT_LE(sim.t(), 0.2 + 1e-12);
  EXPECT_TRUE(sim.P().allFinite());
}

TEST(CvodeIntegratorTest, DeckSelectsTheMethodAndValidatesTolerances) {
  const std::string base =
      "title = \"t\"\n[store]\nweight_lb = 2000.0\nixx_slugft2 = 20.0\n"
      "iyy_slugft2 = 360.0\nizz_slugft2 = 360.0\nx_cg_ft = 4.65\n"
      "length_ft = 10.0\nref_area_ft2 = 2.182\nl1_ft = 1.667\n"
      "[flight]\nmach = 0.95\naltitude_ft = 26000.0\n";
  const Deck d = ParseDeckString(
      base + "[integration]\nmethod = \"cvode_bdf\"\nrtol = 1e-8\natol = 1e-10\n", "d.toml");
  EXPECT_EQ(d.config.integration.method, IntegratorMethod::kCvodeBdf);
  EXPECT_EQ(d.config.integration.rtol, 1e-8);
  EXPECT_THAT(d.merged_toml, HasSubstr("method = \"cvode_bdf\""));
  try {
    ParseDeckString(base + "[integration]\nmethod = \"cvode\"\nrtol = 0.0\n", "bad.toml");
    FAIL() << "expected a DeckError";
  } catch (const DeckError& e) {
    EXPECT_THAT(e.what(), HasSubstr("integration.method"));
    EXPECT_THAT(e.what(), HasSubstr("'adams_moulton', 'cvode_adams' or 'cvode_bdf'"));
  }
  try {
    ParseDeckString(base + "[integration]\nrtol = 0.0\natol = -1.0\n", "bad.toml");
    FAIL() << "expected a DeckError";
  } catch (const DeckError& e) {
    EXPECT_THAT(e.what(), HasSubstr("bad.toml:"));
    EXPECT_THAT(e.what(), HasSubstr("integration.rtol: must be > 0"));
    EXPECT_THAT(e.what(), HasSubstr("integration.atol: must be > 0"));
  }
}

// BDF (Newton, dense difference-quotient Jacobian) and Adams (fixed point)
// agree on the sample case: both are within their tolerance of the truth.
TEST(CvodeIntegratorTest, AdamsAndBdfAgreeOnTheSampleDeck) {
  const Deck deck = LoadDecks({std::string(STORESEP_DATA_DIR) + "/decks/finned_store_2000lb.toml"});
  const ClosedFormAero aero(deck.config.aero.closed_form);
  const auto a = RunAll(Cvode(deck.config, IntegratorMethod::kCvodeAdams), aero);
  const auto b = RunAll(Cvode(deck.config, IntegratorMethod::kCvodeBdf), aero);
  ASSERT_EQ(a.size(), b.size());
  double dz = 0.0, dtheta = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i][Column::kT], b[i][Column::kT]);
    dz = std::max(dz, std::abs(a[i][Column::kZ] - b[i][Column::kZ]));
    dtheta = std::max(dtheta, std::abs(a[i][Column::kTheta] - b[i][Column::kTheta]));
  }
  EXPECT_LT(dz, 1e-7);
  EXPECT_LT(dtheta, 1e-6);
  RecordProperty("adams_bdf", Sci(dz) + " ft, " + Sci(dtheta) + " deg");
}

}  // namespace
}  // namespace storesep::core
