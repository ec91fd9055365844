// The SUNDIALS cross-check (core/include/storesep/core/crosscheck.hpp):
// Adams-Moulton against CVODE on every sample deck and the smooth verification
// cases of DESIGN.md section 8, the step-function bound at discontinuities,
// the scatter budget, the convergence study, the record cross-check with a
// tampered record, and the JSON output.
#include "storesep/core/crosscheck.hpp"

#include <fmt/core.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/units.hpp"
#include "support/configs.hpp"
#include "support/test_sources.hpp"

namespace storesep::core {
namespace {

std::string Sci(double v) { return fmt::format("{:.3e}", v); }

namespace fs = std::filesystem;
using storesep::testing::PrescribedPitchAero;
using storesep::testing::TwoThousandPoundStore;
using storesep::testing::ZeroAero;
using ::testing::HasSubstr;

// Acceptance (issue 4): on smooth cases Adams-Moulton at dt = 1 ms agrees with
// CVODE at rtol 1e-10 to these, absolute, over 1 s.
constexpr double kSmoothPosition_ft = 1e-4;
constexpr double kSmoothAngle_deg = 1e-3;

std::string DeckPath(const std::string& name) {
  return std::string(STORESEP_DATA_DIR) + "/decks/" + name;
}

const StateDeviation& State(const CrosscheckReport& r, Column c) {
  for (const StateDeviation& s : r.states) {
    if (s.state == c) return s;
  }
  throw std::logic_error("state not in report");
}

/// Max deviation over x, y, z (ft) and over psi, theta, phi (deg).
std::pair<double, double> PositionAndAngle(const CrosscheckReport& r) {
  double pos = 0.0, ang = 0.0;
  for (Column c : {Column::kX, Column::kY, Column::kZ}) pos = std::max(pos, State(r, c).max_abs);
  for (Column c : {Column::kPsi, Column::kTheta, Column::kPhi}) {
    ang = std::max(ang, State(r, c).max_abs);
  }
  return {pos, ang};
}

::testing::AssertionResult WithinBudget(const CrosscheckReport& r) {
  if (r.within_budget) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << FormatCrosscheckText(r);
}

CrosscheckReport CheckDeck(const std::vector<std::string>& decks, const CrosscheckOptions& o = {}) {
  std::vector<std::string> paths;
  for (const std::string& d : decks) paths.push_back(DeckPath(d));
  const Deck deck = LoadDecks(paths);
  const ClosedFormAero aero(deck.config.aero.closed_form);
  return CrosscheckRun(deck.config, aero, o);
}

// The sample decks without a discontinuity: the 1e-4 ft / 1e-3 deg acceptance,
// with the decks' own settings (dt 1 ms, K_int 10, data-cycle sampling).
TEST(CrosscheckTest, SmoothSampleDecksAgreeWithCvodeToTheAcceptanceTolerance) {
  for (const std::vector<std::string>& decks :
       {std::vector<std::string>{"finned_store_2000lb.toml", "no_ejectors.toml"},
        std::vector<std::string>{"free_fall.toml"},
        std::vector<std::string>{"finned_store_2000lb.toml", "free_fall.toml"}}) {
    const CrosscheckReport r = CheckDeck(decks);
    ASSERT_TRUE(r.events.empty()) << decks.back();
    EXPECT_EQ(r.common_points, 103u) << decks.back();
    const auto [pos, ang] = PositionAndAngle(r);
    EXPECT_LT(pos, kSmoothPosition_ft) << decks.back();
    EXPECT_LT(ang, kSmoothAngle_deg) << decks.back();
    EXPECT_TRUE(WithinBudget(r)) << decks.back();
    RecordProperty("smooth_" + decks.back(), Sci(pos) + " ft, " + Sci(ang) + " deg");
  }
}

// The verification cases of DESIGN.md section 8 with smooth aerodynamics
// (model-driven, so the source is sampled at every evaluation as a model run
// should be): free fall at a dive and bank, the rapidly divergent motion (30
// deg in 0.1 s), the short-period sinusoid (15 deg, 0.3 s), the torque-free
// asymmetric body.
TEST(CrosscheckTest, SmoothVerificationCasesAgreeWithCvode) {
  struct Case {
    std::string name;
    RunConfig config;
    std::unique_ptr<AeroSource> aero;
  };
  std::vector<Case> cases;
  {
    RunConfig c = TwoThousandPoundStore();
    c.flight.dive_deg = 30.0;
    c.flight.bank_deg = -20.0;
    cases.push_back({"free fall", c, std::make_unique<ZeroAero>()});
  }
  {
    RunConfig c = TwoThousandPoundStore();
    c.termination.t_final_s = 0.1;
    const double lambda = 40.0, delta = DegToRad(30.0) / (std::cosh(lambda * 0.1) - 1.0);
    cases.push_back(
        {"divergent", c,
         std::make_unique<PrescribedPitchAero>(360.0, 2.182, 1.667, lambda * lambda, -delta)});
  }
  {
    RunConfig c = TwoThousandPoundStore();
    const double w = 2.0 * std::numbers::pi / 0.3;
    c.initial.q_degps = 15.0 * w;
    cases.push_back(
        {"sinusoid", c, std::make_unique<PrescribedPitchAero>(360.0, 2.182, 1.667, -w * w, 0.0)});
  }
  {
    RunConfig c = TwoThousandPoundStore();
    c.store.ixx_slugft2 = 20.0;
    c.store.iyy_slugft2 = 300.0;
    c.store.ixy_slugft2 = 4.0;
    c.store.ixz_slugft2 = -6.0;
    c.store.iyz_slugft2 = 10.0;
    c.initial.p_degps = 180.0;
    c.initial.q_degps = 45.0;
    c.initial.r_degps = -30.0;
    cases.push_back({"torque-free", c, std::make_unique<ZeroAero>()});
  }
  for (Case& k : cases) {
    k.config.integration.sampling = Sampling::kContinuous;
    const CrosscheckReport r = CrosscheckRun(k.config, *k.aero, {});
    ASSERT_TRUE(r.events.empty()) << k.name;
    const auto [pos, ang] = PositionAndAngle(r);
    EXPECT_LT(pos, kSmoothPosition_ft) << k.name;
    EXPECT_LT(ang, kSmoothAngle_deg) << k.name;
    EXPECT_TRUE(WithinBudget(r)) << k.name;
    RecordProperty("verification_" + k.name, Sci(pos) + " ft, " + Sci(ang) + " deg");
    // Sampled once per data cycle, as a rig would be: the coefficient
    // extrapolation adds up to 1.2e-3 deg on the divergent case (beyond the
    // 1e-3 deg of the acceptance, which is about integration), and that is
    // still within a tenth of the scatter's effect.
    k.config.integration.sampling = Sampling::kDataCycle;
    const CrosscheckReport d = CrosscheckRun(k.config, *k.aero, {});
    EXPECT_TRUE(WithinBudget(d)) << k.name << " (data cycle)";
    const auto [dpos, dang] = PositionAndAngle(d);
    RecordProperty("verification_datacycle_" + k.name, Sci(dpos) + " ft, " + Sci(dang) + " deg");
  }
}

// The sample decks with discontinuities (ejector cutoffs by stroke; pivot and
// rail releases; the ejector-plane restraint; the 2-g pull-up). Tolerance: the
// step allowance (Section 3.8's half step of the derivative jump at each
// event, plus a step of the part applied at the commit) on top of a tenth of
// the scatter effect, i.e. the budget; it halves with dt, and so does the
// deviation (tested on the closed-form case below).
TEST(CrosscheckTest, DiscontinuousSampleDecksStayWithinTheStepAllowance) {
  for (const std::string& extra :
       {std::string(), std::string("altitude_sea_level.toml"), std::string("dive_45.toml"),
        std::string("pivot_tank.toml"), std::string("rail_missile.toml"),
        std::string("ejector_plane.toml"), std::string("pullup_2g.toml")}) {
    std::vector<std::string> decks = {"finned_store_2000lb.toml"};
    if (!extra.empty()) decks.push_back(extra);
    const CrosscheckReport r = CheckDeck(decks);
    EXPECT_FALSE(r.events.empty()) << decks.back();
    EXPECT_TRUE(WithinBudget(r)) << decks.back();
    const auto [pos, ang] = PositionAndAngle(r);
    RecordProperty("discontinuous_" + decks.back(),
                   Sci(pos) + " ft, " + Sci(ang) + " deg, " + Sci(r.events.size()) + " events");
  }
}

// Ejector-augmented gravity release with a closed form (both pistons at the
// cg, constant force, no aerodynamics), cutoff by time at the same phase (0.3)
// within a step on every grid, and by stroke. CVODE's event is exact (time) or
// on t_c = sqrt(2 stroke / (g + F/m)) (stroke). Section 3.8's half-step bound
// on the Adams-Moulton deviation: at the end, dw <= dt Da / 2 and dz <= that
// times (t - t_c); at the first point after the jump the corrector's 15/24
// weight on past derivatives may exceed it (dw <= 15/24 dt Da), which the
// step allowance covers. For the time cutoff at a fixed phase the deviation
// halves with dt. All of this for the report's scheme
// (integration.locate_events = false); with the cut-off located inside its
// step (the default) the deviation is a small fraction of that bound.
RunConfig EjectorAtTheCg(double dt, EjectMode mode, bool locate_events = false) {
  RunConfig c = TwoThousandPoundStore();
  c.integration.dt_s = dt;
  c.integration.locate_events = locate_events;
  c.ejector.mode = mode;
  c.ejector.x_fe_ft = c.store.x_cg_ft;
  c.ejector.dx_ae_ft = 0.0;
  c.ejector.forward.poly1_lb = c.ejector.aft.poly1_lb = {6000.0, 0, 0, 0, 0, 0};
  c.ejector.forward.cutoff = c.ejector.aft.cutoff =
      mode == EjectMode::kTime ? 0.05 + 0.3 * dt : 0.33;
  return c;
}

TEST(CrosscheckTest, EjectorCutoffDeviationWithinTheHalfStepBoundAndHalvingWithDt) {
  const double m = 2000.0 / kGravity_fps2, aE = 12000.0 / m;
  for (EjectMode mode : {EjectMode::kTime, EjectMode::kStroke}) {
    std::vector<double> dw, dz;
    for (double dt : {0.002, 0.001, 0.0005}) {
      const CrosscheckReport r = CrosscheckRun(EjectorAtTheCg(dt, mode), ZeroAero{}, {});
      ASSERT_EQ(r.events.size(), 1u) << "both pistons cut off at one root";
      const double t_c =
          mode == EjectMode::kTime ? 0.05 + 0.3 * dt : std::sqrt(2.0 * 0.33 / (kGravity_fps2 + aE));
      EXPECT_NEAR(r.events[0].t_s, t_c, 1e-9);
      EXPECT_NEAR(r.events[0].accel_jump_fps2, aE, 1e-6 * aE);
      EXPECT_FALSE(r.events[0].applied_at_commit);
      const double dv_bound = 0.5 * dt * aE;
      const double t_end = r.t_last_s;
      EXPECT_NEAR(State(r, Column::kW).step_allowance, 15.0 / 24.0 * dt * aE, 1e-3 * dv_bound);
      EXPECT_LE(State(r, Column::kW).final_abs, dv_bound) << "dt " << dt;
      EXPECT_LE(State(r, Column::kZ).final_abs, dv_bound * (t_end - t_c)) << "dt " << dt;
      EXPECT_LE(State(r, Column::kW).max_abs, 15.0 / 24.0 * dt * aE) << "dt " << dt;
      EXPECT_TRUE(WithinBudget(r));
      dw.push_back(State(r, Column::kW).final_abs);
      dz.push_back(State(r, Column::kZ).final_abs);
    }
    if (mode == EjectMode::kTime) {
      for (std::size_t i = 0; i + 1 < dz.size(); ++i) {
        EXPECT_NEAR(dz[i] / dz[i + 1], 2.0, 0.3) << "halving " << i;
        EXPECT_NEAR(dw[i] / dw[i + 1], 2.0, 0.3) << "halving " << i;
      }
    }
    RecordProperty(mode == EjectMode::kTime ? "ejector_time_dz_ft" : "ejector_stroke_dz_ft",
                   Sci(dz[0]) + "," + Sci(dz[1]) + "," + Sci(dz[2]));
    // Located: within 1 % of the half-step bound (measured: velocity to
    // round-off for the time cut-off, the stroke's root found to 1e-9 of a
    // step) and within the budget.
    for (double dt : {0.002, 0.001, 0.0005}) {
      const CrosscheckReport r = CrosscheckRun(EjectorAtTheCg(dt, mode, true), ZeroAero{}, {});
      const double dv_bound = 0.5 * dt * aE;
      std::printf("  %s cut-off located, dt %.4f s: dw %.2e ft/s, dz %.2e ft (bound %.2e ft/s)\n",
                  mode == EjectMode::kTime ? "time" : "stroke", dt,
                  State(r, Column::kW).final_abs, State(r, Column::kZ).final_abs, dv_bound);
      EXPECT_LE(State(r, Column::kW).max_abs, 0.01 * dv_bound) << "dt " << dt;
      EXPECT_TRUE(WithinBudget(r));
    }
  }
}

// The scatter effect of C_N on a store in free fall is the closed form
// dz = q A dC_N t^2 / (2 m) (the other coefficients do not move z), so the
// budget's scatter term for z can be checked by hand; q changes by 0.1 %
// over the run (the fall adds to U_R), hence the 1 % tolerance.
TEST(CrosscheckTest, ScatterEffectMatchesTheClosedFormForFreeFall) {
  const RunConfig c = TwoThousandPoundStore();
  CrosscheckOptions o;
  o.scatter = 0.005;
  const CrosscheckReport r = CrosscheckRun(c, ZeroAero{}, o);
  const ZeroAero zero;
  const Simulation sim(c, zero);
  const double q = sim.CurrentPoint()[Column::kQA];
  const double dz = q * c.store.ref_area_ft2 * o.scatter / (2.0 * sim.model().mass_slug());
  EXPECT_NEAR(State(r, Column::kZ).scatter_effect, dz, 0.01 * dz);
  EXPECT_NEAR(State(r, Column::kZ).budget, 0.1 * State(r, Column::kZ).scatter_effect, 1e-15);
  // A state the scatter barely moves gets the floor, not a zero budget.
  for (const StateDeviation& s : r.states) EXPECT_GE(s.budget, s.floor) << s.column;
}

// A step too coarse for the motion: the budget is exceeded, and the report
// says which state and by how much.
TEST(CrosscheckTest, ACoarseStepExceedsTheBudget) {
  RunConfig c = TwoThousandPoundStore();
  c.integration.dt_s = 0.02;
  const double w = 2.0 * std::numbers::pi / 0.3;
  c.initial.q_degps = 15.0 * w;
  const PrescribedPitchAero aero(360.0, 2.182, 1.667, -w * w, 0.0);
  const CrosscheckReport r = CrosscheckRun(c, aero, {});
  EXPECT_FALSE(r.within_budget);
  EXPECT_FALSE(State(r, Column::kTheta).within_budget);
  EXPECT_GT(State(r, Column::kTheta).max_abs, State(r, Column::kTheta).budget);
  EXPECT_THAT(FormatCrosscheckText(r), HasSubstr("BUDGET EXCEEDED"));
}

// The convergence study on the short-period sinusoid with continuous
// sampling: the fourth-order scheme shows order 4 in theta and q.
TEST(CrosscheckTest, StudyShowsFourthOrderOnASmoothCase) {
  RunConfig c = TwoThousandPoundStore();
  c.integration.dt_s = 0.004;
  c.integration.sampling = Sampling::kContinuous;
  const double w = 2.0 * std::numbers::pi / 0.3;
  c.initial.q_degps = 15.0 * w;
  const PrescribedPitchAero aero(360.0, 2.182, 1.667, -w * w, 0.0);
  CrosscheckOptions o;
  o.study_levels = 3;
  const CrosscheckReport r = CrosscheckRun(c, aero, o);
  ASSERT_TRUE(r.study.has_value());
  ASSERT_EQ(r.study->levels.size(), 3u);
  EXPECT_EQ(r.study->levels[2].dt_s, 0.001);
  EXPECT_EQ(r.study->levels[2].kint, 4);
  const std::size_t theta = 4, q = 10;  // indices in kCrosscheckStates
  ASSERT_EQ(kCrosscheckStates[theta], Column::kTheta);
  ASSERT_EQ(kCrosscheckStates[q], Column::kQ);
  for (const auto& order : r.study->observed_order) {
    EXPECT_NEAR(order[theta], 4.0, 0.5);
    EXPECT_NEAR(order[q], 4.0, 0.5);
  }
  // Lateral states do not move: no order to observe.
  EXPECT_TRUE(std::isnan(r.study->observed_order[0][1]));
  EXPECT_THAT(FormatCrosscheckText(r), HasSubstr("Convergence study"));
  RecordProperty("study_theta_order", Sci(r.study->observed_order[0][theta]) + "," +
                                          Sci(r.study->observed_order[1][theta]));
}

// Issue 16: fourth order through events. Every sample deck with events
// (ejector stroke cut-offs; the pivot and rail releases; the ejector-plane
// restraint), continuous sampling from dt 4 ms, data cycle held, against
// CVODE at rtol 1e-13 (the pivot and rail releases from 8 ms): order >= 3.5
// in position and attitude between two
// levels whose errors the comparison resolves (the finer one at least three
// times the floor, 1e-10 of the state, where its own scatter, measured at
// up to 6e-11 of the state, moves an order by less than 0.3; at 0.5 ms the
// fourth-order error is below that on every deck). Before the history was
// rebuilt at events: 2.0-2.7 on the ejector deck, 0.0-1.6 on the pivot
// release. The ejector-plane restraint's attitude is the exception, 3.0-3.1
// from 4 to 2 ms (not the event nor the restraint: the largest deviation of
// an oscillating attitude error; docs/integration.md), asserted at 2.9 so
// that a regression shows.
TEST(CrosscheckTest, StudyShowsFourthOrderThroughEventsOnEverySampleDeck) {
  CrosscheckOptions o;
  o.study_levels = 4;
  o.rtol = 1e-13;
  // The releases' errors are at the floor from 2 ms: their study starts at 8.
  const std::vector<std::pair<std::string, double>> cases = {
      {"", 0.004},           {"carriage_ejectors.toml", 0.004}, {"ejector_plane.toml", 0.004},
      {"dive_45.toml", 0.004}, {"pullup_2g.toml", 0.004},         {"pivot_tank.toml", 0.008},
      {"rail_missile.toml", 0.008}};
  for (const auto& [overlay, dt0] : cases) {
    std::vector<std::string> paths = {DeckPath("finned_store_2000lb.toml")};
    if (!overlay.empty()) paths.push_back(DeckPath(overlay));
    Deck deck = LoadDecks(paths);
    deck.config.integration.dt_s = dt0;
    deck.config.integration.kint = 1;
    deck.config.integration.sampling = Sampling::kContinuous;
    const ClosedFormAero aero(deck.config.aero.closed_form);
    const CrosscheckReport r = CrosscheckRun(deck.config, aero, o);
    ASSERT_FALSE(r.events.empty()) << overlay;
    ASSERT_TRUE(r.study.has_value());
    int resolved = 0;
    std::string orders;
    for (const Column c : {Column::kX, Column::kY, Column::kZ, Column::kPsi, Column::kTheta,
                           Column::kPhi}) {
      std::size_t k = 0;
      while (kCrosscheckStates[k] != c) ++k;
      const std::string name(kColumns[static_cast<std::size_t>(c)].name);
      const double required = overlay == "ejector_plane.toml" && (c == Column::kPsi || c == Column::kTheta || c == Column::kPhi) ? 2.9 : 3.5;
      for (std::size_t j = 0; j < r.study->observed_order.size(); ++j) {
        const double p = r.study->observed_order[j][k];
        const double fine = r.study->levels[j + 1].max_abs[k];
        if (std::isnan(p) || fine < 3.0 * State(r, c).reference_accuracy) continue;
        ++resolved;
        orders += fmt::format(" {}:{:.2f}", name, p);
        EXPECT_GE(p, required) << overlay << " " << name << " level " << j;
      }
    }
    EXPECT_GE(resolved, 2) << overlay;
    RecordProperty("order_" + (overlay.empty() ? std::string("finned_store_2000lb.toml") : overlay),
                   orders);
  }
}

TEST(CrosscheckTest, JsonHoldsEveryStateAndTheVerdict) {
  CrosscheckOptions o;
  o.study_levels = 2;
  const CrosscheckReport r = CheckDeck({"finned_store_2000lb.toml"}, o);
  const std::string json = CrosscheckJson(r);
  EXPECT_EQ(json.front(), '{');
  EXPECT_EQ(json.back(), '}');
  EXPECT_THAT(json, HasSubstr("\"mode\":\"deck\""));
  EXPECT_THAT(json, HasSubstr("\"within_budget\":true"));
  // The first event is a piston's stroke cut-off: near the stroke time of a
  // store that does not rotate, sqrt(2 Z_E m / (F_E1 + F_E2 + Wt)) = 0.054 s,
  // the pitching moving each piston's cut-off by a few ms.
  EXPECT_THAT(json, HasSubstr("\"events\":[{\"t_s\":0.05"));
  for (Column c : kCrosscheckStates) {
    EXPECT_THAT(json, HasSubstr("{\"column\":\"" +
                                std::string(kColumns[static_cast<std::size_t>(c)].name) + "\""));
  }
  EXPECT_THAT(json, HasSubstr("\"observed_order\":[{\"x_ft\":"));
  EXPECT_THAT(json, HasSubstr("\"interpolation\":null"));
  // Balanced braces and brackets outside strings: well-formed nesting.
  int depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < json.size(); ++i) {
    const char ch = json[i];
    if (in_string) {
      if (ch == '\\')
        ++i;
      else if (ch == '"')
        in_string = false;
      continue;
    }
    if (ch == '"') in_string = true;
    if (ch == '{' || ch == '[') ++depth;
    if (ch == '}' || ch == ']') --depth;
    ASSERT_GE(depth, 0);
  }
  EXPECT_EQ(depth, 0);
  EXPECT_THAT(json, ::testing::Not(HasSubstr("nan")));
  EXPECT_THAT(json, ::testing::Not(HasSubstr("inf")));
}

class NaNAfter final : public AeroSource {
 public:
  AeroSample Evaluate(const AeroQuery& q) const override {
    AeroSample s;
    s.coefficients.Cm = q.t_s > 0.5 ? std::numeric_limits<double>::quiet_NaN() : 0.0;
    return s;
  }
  std::string Describe() const override { return "NaN after 0.5 s (test)"; }
};

// A run that ends abnormally is not within budget, even if the points it has
// agree: it was not checked over its whole length.
TEST(CrosscheckTest, AnAbnormalEndIsNotWithinBudget) {
  const CrosscheckReport r = CrosscheckRun(TwoThousandPoundStore(), NaNAfter{}, {});
  EXPECT_EQ(r.checked.termination.kind, TerminationKind::kNonFinite);
  EXPECT_FALSE(r.within_budget);
  EXPECT_THAT(FormatCrosscheckText(r), HasSubstr("ended abnormally"));
}

TEST(CrosscheckTest, InvalidOptionsAreRejectedWithTheirName) {
  CrosscheckOptions o;
  o.scatter = -1.0;
  try {
    CrosscheckRun(TwoThousandPoundStore(), ZeroAero{}, o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("scatter must be positive"));
  }
}

// ---------------------------------------------------------------------------
// Record cross-check.

class RecordCrosscheckTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("storesep-crosscheck-" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// A model-driven run of the smooth sample case (no ejectors). every_step:
  /// at K_int 1, source sampled at every evaluation, recorded at every step;
  /// else the deck as it is (K_int 10, data-cycle sampling, data points
  /// recorded), as a rig-driven run would be.
  std::string WriteModelRecord(bool every_step = true) {
    std::string text =
        LoadDecks({DeckPath("finned_store_2000lb.toml"), DeckPath("no_ejectors.toml")}).merged_toml;
    if (every_step) {
      const auto at = text.find("kint = 10");
      EXPECT_NE(at, std::string::npos);
      text.replace(at, 9, "kint = 1\nsampling = \"continuous\"\nrecord_every_step = true");
    }
    const Deck deck = ParseDeckString(text, "model-record deck");
    const ClosedFormAero aero(deck.config.aero.closed_form);
    const std::string path = (dir_ / (every_step ? "every_step.h5" : "data_cycle.h5")).string();
    const auto writer = MakeHdf5RecordWriter(path, /*flush_interval_s=*/10.0);
    Simulation sim(deck.config, aero);
    RecordHeader h;
    h.title = "model-driven record";
    h.deck_text = deck.merged_toml;
    sim.Run(writer.get(), h);
    return path;
  }

  fs::path dir_;
};

/// Changes element `index` of /points/<column> in place (HDF5 C API).
void TamperPoint(const std::string& path, const std::string& column, hsize_t index, double delta) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  const hid_t dset = H5Dopen2(file, ("/points/" + column).c_str(), H5P_DEFAULT);
  ASSERT_GE(dset, 0);
  const hid_t space = H5Dget_space(dset);
  const hsize_t one = 1;
  ASSERT_GE(H5Sselect_hyperslab(space, H5S_SELECT_SET, &index, nullptr, &one, nullptr), 0);
  const hid_t mem = H5Screate_simple(1, &one, nullptr);
  double value = 0.0;
  ASSERT_GE(H5Dread(dset, H5T_NATIVE_DOUBLE, mem, space, H5P_DEFAULT, &value), 0);
  value += delta;
  ASSERT_GE(H5Dwrite(dset, H5T_NATIVE_DOUBLE, mem, space, H5P_DEFAULT, &value), 0);
  H5Sclose(mem);
  H5Sclose(space);
  H5Dclose(dset);
  ASSERT_GE(H5Fclose(file), 0);
}

// A model-driven run recorded at every step is reproduced from its own
// coefficient history to the interpolation error (the record check's estimate
// of it) plus what the CVODE reference itself resolves.
TEST_F(RecordCrosscheckTest, ModelRunIsReproducedToTheInterpolationError) {
  const std::string path = WriteModelRecord();
  const TrajectoryRecord record = ReadTrajectoryRecord(path);
  const CrosscheckReport r = CrosscheckRecord(record, path, {});
  EXPECT_TRUE(r.record_mode);
  ASSERT_TRUE(r.interpolation.has_value());
  EXPECT_EQ(r.interpolation->knots, record.size());
  EXPECT_EQ(r.common_points, record.size());  // every recorded point compared
  for (const StateDeviation& s : r.states) {
    EXPECT_LE(s.max_abs, s.interpolation_effect + s.reference_accuracy) << s.column;
  }
  EXPECT_TRUE(WithinBudget(r));
  RecordProperty("record_max_dz_ft", Sci(State(r, Column::kZ).max_abs));
  RecordProperty("record_max_dtheta_deg", Sci(State(r, Column::kTheta).max_abs));
}

// One tampered C_N,x value must exceed the budget: the integration no longer
// matches what the source said. A single point acts for about one knot
// interval, so what is detectable depends on the spacing: in a record made at
// every 1-ms step a spike of 0.5 (100 times the scatter; about 0.3 is the
// threshold on this case), in a data-cycle record (K_int 10, a rig's 10-ms
// data points) one data point off by 0.05 (10 times the scatter; about 0.03).
// The leave-one-out residual points at the tampered knot in both.
TEST_F(RecordCrosscheckTest, ATamperedCoefficientExceedsTheBudget) {
  struct Case {
    bool every_step;
    hsize_t index;  // a point at t = 0.2 s
    double delta;
  };
  for (const Case& k : {Case{true, 202, 0.5}, Case{false, 22, 0.05}}) {
    const std::string path = WriteModelRecord(k.every_step);
    const std::string copy = (dir_ / "tampered.h5").string();
    fs::remove(copy);
    fs::copy_file(path, copy);
    TamperPoint(copy, "CN_x", k.index, k.delta);
    const TrajectoryRecord clean_record = ReadTrajectoryRecord(path);
    const CrosscheckReport clean = CrosscheckRecord(clean_record, path, {});
    const CrosscheckReport tampered = CrosscheckRecord(ReadTrajectoryRecord(copy), copy, {});
    EXPECT_TRUE(WithinBudget(clean)) << "every step " << k.every_step;
    EXPECT_FALSE(tampered.within_budget) << FormatCrosscheckText(tampered);
    EXPECT_FALSE(State(tampered, Column::kZ).within_budget);
    ASSERT_TRUE(tampered.interpolation.has_value());
    EXPECT_EQ(tampered.interpolation->leave_one_out_t_s[0], clean_record.column("t_s")[k.index]);
    EXPECT_NEAR(tampered.interpolation->leave_one_out_t_s[0], 0.2, 1e-12);
    EXPECT_GT(tampered.interpolation->leave_one_out[0], 0.5 * k.delta);
    RecordProperty(
        k.every_step ? "tampered_every_step_dz_over_budget" : "tampered_data_cycle_dz_over_budget",
        Sci(State(tampered, Column::kZ).max_abs / State(tampered, Column::kZ).budget));
  }
}

// The record's sampled points are interpolated by cubic Hermite polynomials:
// for a smooth history the error is about h^3 max|C'''| / 24; a tampered
// knot changes the interpolant only within two intervals of it.
TEST(RecordCoefficientSourceTest, InterpolationErrorAndLocality) {
  const double h = 0.001, w = 20.0;  // C = sin(w t): C''' = w^3
  TrajectoryRecord r;
  r.header.integrator = {{"method", "adams_moulton"}, {"sampling", "continuous"}};
  std::vector<double>& t = r.columns["t_s"];
  for (int i = 0; i <= 200; ++i) t.push_back(i * h);
  for (const char* name : {"CN_x", "CY_x", "CA_x", "Cl_x", "Cm_x", "Cn_x"}) {
    std::vector<double>& c = r.columns[name];
    for (double ti : t) c.push_back(std::sin(w * ti));
  }
  const RecordCoefficientSource source(r);
  double interior = 0.0, ends = 0.0;
  for (int i = 0; i < 2000; ++i) {
    const double ti = 0.0001 * i + 0.00003;
    const double e = std::abs(source.At(ti).CN - std::sin(w * ti));
    double& worst = ti < h || ti > 0.2 - h ? ends : interior;
    worst = std::max(worst, e);
  }
  const double scale = h * h * h * w * w * w;  // h^3 max|C'''|
  EXPECT_LT(interior, scale / 60.0);
  EXPECT_GT(interior, scale / 200.0);  // the bound is not vacuous
  EXPECT_LT(ends, scale / 12.0);
  RecordProperty("hermite_error_over_h3_c3",
                 Sci(interior / scale) + " interior, " + Sci(ends / scale) + " end intervals");

  r.columns["CN_x"][100] += 0.05;
  const RecordCoefficientSource tampered(r);
  for (int i = 0; i < 2000; ++i) {
    const double ti = 0.0001 * i + 0.00003;
    const double d = std::abs(tampered.At(ti).CN - source.At(ti).CN);
    if (std::abs(ti - 0.1) > 2.0 * h) {
      EXPECT_LT(d, 1e-15) << "t = " << ti;
    }
  }
  EXPECT_NEAR(tampered.At(0.1).CN - source.At(0.1).CN, 0.05, 1e-15);
}

}  // namespace
}  // namespace storesep::core
