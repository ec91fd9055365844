// Integrator overhead (bench/overhead.hpp) as instruction counts: run under
//   valgrind --tool=callgrind --callgrind-out-file=OUT.%p ./storesep_integrator_overhead
// (scripts/integrator-overhead.sh does it and prints the ratios). Each part is
// bracketed by CALLGRIND_ZERO_STATS / CALLGRIND_DUMP_STATS_AT, so every dump's
// "totals" line is the instructions of one part: instruction counts are
// repeatable on a loaded machine where wall and CPU time are not. Outside
// valgrind the client requests do nothing and the program only prints the
// evaluation counts.
#include <valgrind/callgrind.h>

#include <cstdio>
#include <string>

#include "overhead.hpp"

namespace {

using namespace storesep;

/// Single evaluations are repeated and the count divided by this, so that the
/// client requests' own instructions do not count.
constexpr int kRepeats = 1000;

void Measure(bench::OverheadSource source) {
  const core::RunConfig c = bench::OverheadConfig(source);
  const auto aero = bench::OverheadAero(c);
  const std::string name = bench::OverheadSourceName(source);
  core::StateVector P_end;
  // A first trajectory outside the counts: lazy initialisation (locale, fmt,
  // first-touch pages) is not what a sweep pays per case.
  (void)bench::RunTrajectory(c, *aero, &P_end);

  // The dump names outlive the client requests (the macros keep the pointer).
  const std::string trajectory = name + " trajectory", derivative = name + " derivative",
                    sample = name + " sample";
  CALLGRIND_ZERO_STATS;
  const core::RunSummary s = bench::RunTrajectory(c, *aero, &P_end);
  CALLGRIND_DUMP_STATS_AT(trajectory.c_str());

  const bench::EvaluationPoint e(c);
  core::StateVector Pdot;
  CALLGRIND_ZERO_STATS;
  for (int i = 0; i < kRepeats; ++i) {
    bench::EvaluateDerivative(e, &Pdot);
    asm volatile("" : : "r"(Pdot.data()) : "memory");  // keep every evaluation
  }
  CALLGRIND_DUMP_STATS_AT(derivative.c_str());

  double sum = 0.0;
  CALLGRIND_ZERO_STATS;
  for (int i = 0; i < kRepeats; ++i) {
    const core::AeroSample a = bench::EvaluateSample(e, *aero);
    sum += a.coefficients.CN;
    asm volatile("" : "+r"(sum));
  }
  CALLGRIND_DUMP_STATS_AT(sample.c_str());

  // The same costs averaged over the trajectory's accepted points (every
  // point's derivative, every data point's sample), kRepeats / points times
  // over so that the script divides by kRepeats as above.
  const bench::TrajectoryPoints tp(c, *aero);
  const std::string derivative_mean = name + " derivative_mean", sample_mean = name + " sample_mean";
  const double n_points = static_cast<double>(tp.points.size());
  const double n_sampled = static_cast<double>(tp.sampled.size());
  CALLGRIND_ZERO_STATS;
  for (const auto& pt : tp.points) {
    tp.model.Derivative(pt.t_s, pt.P, pt.C, pt.flags, &Pdot);
    asm volatile("" : : "r"(Pdot.data()) : "memory");
  }
  CALLGRIND_DUMP_STATS_AT(derivative_mean.c_str());
  CALLGRIND_ZERO_STATS;
  for (const auto& [t_s, k] : tp.sampled) {
    const core::AeroSample a = aero->Evaluate(tp.model.Query(t_s, k));
    sum += a.coefficients.CN;
    asm volatile("" : "+r"(sum));
  }
  CALLGRIND_DUMP_STATS_AT(sample_mean.c_str());

  std::printf("%s evaluations %lld samples %lld passes %lld points %.0f data_points %.0f "
              "(check %.6g %.6g)\n",
              name.c_str(), static_cast<long long>(s.derivative_evaluations),
              static_cast<long long>(s.aero_samples), static_cast<long long>(s.passes), n_points,
              n_sampled, P_end(core::state::kZI), sum);
}

}  // namespace

int main() {
  Measure(bench::OverheadSource::kClosedForm);
  Measure(bench::OverheadSource::kAnalyticField);
  return 0;
}
