#include <stdexcept>
#include <string>

#include "storesep/core/adams_moulton.hpp"
#include "storesep/core/cvode_integrator.hpp"
#include "storesep/core/integrator.hpp"

namespace storesep::core {

const char* IntegratorMethodName(IntegratorMethod method) {
  switch (method) {
    case IntegratorMethod::kAdamsMoulton: return "adams_moulton";
    case IntegratorMethod::kCvodeAdams: return "cvode_adams";
    case IntegratorMethod::kCvodeBdf: return "cvode_bdf";
  }
  return "?";
}

std::unique_ptr<TrajectoryIntegrator> MakeIntegrator(IntegratedSystem* system,
                                                     const IntegrationConfig& config, double t0,
                                                     const StateVector& P0) {
  switch (config.method) {
    case IntegratorMethod::kAdamsMoulton: {
      AdamsMoultonOptions o;
      o.dt_s = config.dt_s;
      o.kint = config.kint;
      o.sampling = config.sampling;
      o.locate_events = config.locate_events;
      return std::make_unique<AdamsMoultonIntegrator>(system, o, t0, P0);
    }
    case IntegratorMethod::kCvodeAdams:
    case IntegratorMethod::kCvodeBdf: {
      // CVODE always samples the source at every evaluation; `sampling` and
      // `step` are Adams-Moulton settings (docs/crosscheck.md).
      CvodeOptions o;
      o.method = config.method;
      o.rtol = config.rtol;
      o.atol = config.atol;
      o.dt_s = config.dt_s;
      o.kint = config.kint;
      return std::make_unique<CvodeIntegrator>(system, o, t0, P0);
    }
  }
  throw std::invalid_argument(std::string("integration.method ") +
                              IntegratorMethodName(config.method) + " is not available");
}

std::unique_ptr<TrajectoryIntegrator> RestoreIntegrator(IntegratedSystem* system,
                                                        const StateSnapshot& snapshot) {
  const auto method = snapshot.strings.find("am.method");
  if (method != snapshot.strings.end() && method->second == "adams-moulton") {
    return std::make_unique<AdamsMoultonIntegrator>(system, snapshot);
  }
  if (snapshot.strings.count("cvode.method") != 0) {
    return std::make_unique<CvodeIntegrator>(system, snapshot);  // a cold restart
  }
  throw std::runtime_error("snapshot holds no integrator state this build can restore");
}

}  // namespace storesep::core
