#include "storesep/flowfield/synthetic.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "storesep/core/units.hpp"
#include "storesep/flowfield/free_stream.hpp"
#include "storesep/flowfield/interference.hpp"

namespace storesep::flowfield {

double GaussianNoise::Uniform() {
  // 53 random bits, offset by half a unit so that 0 never occurs.
  return (static_cast<double>(engine_() >> 11) + 0.5) * 0x1.0p-53;
}

double GaussianNoise::Next() {
  if (have_spare_) {
    have_spare_ = false;
    return spare_;
  }
  const double r = std::sqrt(-2.0 * std::log(Uniform()));
  const double angle = 2.0 * std::numbers::pi * Uniform();
  spare_ = r * std::sin(angle);
  have_spare_ = true;
  return r * std::cos(angle);
}

namespace {

void AddScatter(const ScatterSigma& s, GaussianNoise* noise, core::Coefficients* c) {
  c->CN += s.CN * noise->Next();
  c->CY += s.CY * noise->Next();
  c->CA += s.CA * noise->Next();
  c->Cl += s.Cl * noise->Next();
  c->Cm += s.Cm * noise->Next();
  c->Cn += s.Cn * noise->Next();
}

std::string SigmaText(const ScatterSigma& s) {
  return fmt::format("Gaussian scatter sigma CN {:g}, CY {:g}, CA {:g}, Cl {:g}, Cm {:g}, Cn {:g}",
                     s.CN, s.CY, s.CA, s.Cl, s.Cm, s.Cn);
}

}  // namespace

GridSet SampleGrid(const FreeStreamModel& free_stream, const AnalyticField& field,
                   const FlowConditions& conditions,
                   const std::array<std::vector<double>, 6>& nodes, const ScatterSigma& sigma,
                   std::uint64_t seed, const std::string& description) {
  GridSet set;
  GridMetadata& m = set.metadata;
  m.aircraft_configuration = conditions.aircraft_configuration;
  m.aircraft_alpha_deg = conditions.aircraft_alpha_deg;
  m.mach = conditions.mach;
  m.axis_system = GridAxisSystem::kPylon;
  m.synthetic = true;
  m.free_air = false;
  m.content = GridContent::kCoefficients;
  m.description = fmt::format("{}; {}, seed {}", description, SigmaText(sigma), seed);
  GaussianNoise noise(seed);
  std::int64_t run = 0;
  // Runs are z sweeps: x, y, dpsi, dtheta, dphi outer, z inner.
  for (double x : nodes[0]) {
    for (double y : nodes[1]) {
      for (double dpsi : nodes[3]) {
        for (double dtheta : nodes[4]) {
          for (double dphi : nodes[5]) {
            ++run;
            std::int64_t ndx = 0;
            for (double z : nodes[2]) {
              const StorePose pose = StorePose::FromGrid(x, y, z, dpsi, dtheta, dphi);
              double alpha = 0.0, beta = 0.0;
              conditions.StaticAngles(pose.R_BP, &alpha, &beta);
              GridPoint p;
              p.x_ft = x;
              p.y_ft = y;
              p.z_ft = z;
              p.dpsi_deg = dpsi;
              p.dtheta_deg = dtheta;
              p.dphi_deg = dphi;
              p.alpha_deg = core::RadToDeg(alpha);
              p.beta_deg = core::RadToDeg(beta);
              p.mach = conditions.mach;
              p.q_psf = conditions.q_psf;
              p.run = run;
              p.ndx = ++ndx;
              p.coefficients = free_stream.Evaluate(alpha, beta, conditions.mach).coefficients +
                               field.Interference(pose.p_cg_P_ft, pose.R_BP);
              AddScatter(sigma, &noise, &p.coefficients);
              set.points.push_back(p);
            }
          }
        }
      }
    }
  }
  return set;
}

std::vector<std::pair<double, double>> AlphaBetaProduct(const std::vector<double>& alpha_deg,
                                                        const std::vector<double>& beta_deg) {
  std::vector<std::pair<double, double>> out;
  for (double b : beta_deg) {
    for (double a : alpha_deg) out.emplace_back(a, b);
  }
  return out;
}

GridSet SampleFreeAir(const FreeStreamModel& free_stream, const FlowConditions& conditions,
                      const std::vector<std::pair<double, double>>& alpha_beta_deg,
                      const std::vector<double>& mach, const ScatterSigma& sigma,
                      std::uint64_t seed, const std::string& description) {
  GridSet set;
  GridMetadata& m = set.metadata;
  m.aircraft_configuration = "none (free air)";
  m.aircraft_alpha_deg = 0.0;
  m.mach = conditions.mach;
  m.axis_system = GridAxisSystem::kFlight;
  m.synthetic = true;
  m.free_air = true;
  m.content = GridContent::kCoefficients;
  m.description = fmt::format("{}; {}, seed {}", description, SigmaText(sigma), seed);
  GaussianNoise noise(seed);
  std::int64_t run = 0;
  for (double M : mach) {
    double last_beta = std::numeric_limits<double>::quiet_NaN();
    std::int64_t ndx = 0;
    for (const auto& [a, b] : alpha_beta_deg) {
      if (!(b == last_beta)) {  // a new alpha sweep
        ++run;
        ndx = 0;
        last_beta = b;
      }
      GridPoint p;
      p.dpsi_deg = -b;
      p.dtheta_deg = a;
      p.alpha_deg = a;
      p.beta_deg = b;
      p.mach = M;
      p.q_psf = conditions.q_psf;
      p.run = run;
      p.ndx = ++ndx;
      p.coefficients = free_stream.Evaluate(core::DegToRad(a), core::DegToRad(b), M).coefficients;
      AddScatter(sigma, &noise, &p.coefficients);
      set.points.push_back(p);
    }
  }
  return set;
}

StandardSchedules StandardSyntheticSchedules() {
  StandardSchedules s;
  s.grid = {std::vector<double>{-1.0, 0.0, 1.0},
            std::vector<double>{-0.5, 0.0, 0.5},
            std::vector<double>{0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0},
            std::vector<double>{-5.0, 0.0, 5.0},
            std::vector<double>{-10.0, -5.0, 0.0, 5.0, 10.0},
            std::vector<double>{-10.0, 0.0, 10.0}};
  for (int a = -30; a <= 90; a += 5) s.free_air_alpha_deg.push_back(a);
  for (int b = -30; b <= 30; b += 5) s.free_air_beta_deg.push_back(b);
  s.free_air_mach = {0.80, 0.95, 1.10};
  return s;
}

SyntheticData MakeSyntheticData(const AnalyticFieldConfig& config, std::uint64_t seed,
                                const ScatterSigma& sigma) {
  const StandardSchedules sched = StandardSyntheticSchedules();
  const FinnedStoreFreeStream free_stream(config.free_stream);
  SyntheticData data;
  data.free_air = SampleFreeAir(
      free_stream, config.conditions,
      AlphaBetaProduct(sched.free_air_alpha_deg, sched.free_air_beta_deg), sched.free_air_mach,
      sigma, seed,
      fmt::format("synthetic free-air set of the sample finned store: closed-form free stream of "
                  "'{}' sampled by storesep_make_synthetic_data",
                  config.path));
  const FreeStreamTable table = FreeStreamTable::FromFreeAir(data.free_air, {}, "finned_store_free_air.h5");
  std::uint64_t k = 0;
  for (const auto& [name, params] : config.fields) {
    const std::unique_ptr<AnalyticField> field = MakeAnalyticField(config, name);
    GridSet grid = SampleGrid(
        free_stream, *field, config.conditions, sched.grid, sigma, seed + (++k),
        fmt::format("synthetic grid set: closed-form free stream + analytic field '{}' of '{}' "
                    "sampled by storesep_make_synthetic_data",
                    name, config.path));
    data.interference.emplace(name, ComputeInterference(grid, table).interference);
    data.grids.emplace(name, std::move(grid));
  }
  return data;
}

}  // namespace storesep::flowfield
