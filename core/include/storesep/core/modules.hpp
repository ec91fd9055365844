#pragma once
// Test-peculiar modules (Vol. II Sections 3.1, 3.4.3 and 5.2): "specialized
// modules can be routinely substituted for the standard module". A user
// replaces the standard offset-coefficient (App. D), thrust (App. F) or
// ejector (App. G) module by implementing one of these interfaces and passing
// it in ModuleOverrides; nothing in the core changes. docs/extending.md shows
// a worked example, a pitch autopilot adding control-surface increments.
#include <memory>

#include "storesep/core/coefficients.hpp"
#include "storesep/core/frames.hpp"

namespace storesep::core {

struct Kinematics;
struct ModuleFlags;

/// What a module sees at one evaluation of the trajectory equations.
struct ModuleContext {
  double t_s = 0.0;               ///< trajectory time
  const Kinematics* kinematics;   ///< conversion-module results (App. C) at this state
  const Coefficients* measured;   ///< the "x" coefficients (measured, extrapolated or model)
  const ModuleFlags* flags;       ///< module flags latched so far
};

/// Replaces App. D: returns C_N,o .. C_n,o, added to the measured coefficients.
class OffsetCoefficientModule {
 public:
  virtual ~OffsetCoefficientModule() = default;
  virtual Coefficients Offsets(const ModuleContext& context) const = 0;
};

/// Thrust forces and moments at the cg, body axes.
struct ThrustOutput {
  Vec3 F_B = Vec3::Zero();  ///< lb
  Vec3 M_B = Vec3::Zero();  ///< ft-lb
};

/// Replaces App. F (thrust vector control, say).
class ThrustModule {
 public:
  virtual ~ThrustModule() = default;
  virtual ThrustOutput Thrust(const ModuleContext& context) const = 0;
};

/// Ejector forces and moments at the cg, body axes, and the piston forces
/// (the ejector-plane restraint ends when both are zero).
struct EjectorOutput {
  Vec3 F_B = Vec3::Zero();  ///< lb
  Vec3 M_B = Vec3::Zero();  ///< ft-lb
  double F_E1_lb = 0.0;
  double F_E2_lb = 0.0;
};

/// Replaces App. G.
class EjectorModule {
 public:
  virtual ~EjectorModule() = default;
  virtual EjectorOutput Eject(const ModuleContext& context) const = 0;
};

/// Modules that replace the standard ones; null members keep the standard module.
/// Implementations must be const-callable from the integration loop without
/// allocating.
struct ModuleOverrides {
  std::shared_ptr<const OffsetCoefficientModule> offsets;
  std::shared_ptr<const ThrustModule> thrust;
  std::shared_ptr<const EjectorModule> ejector;
};

}  // namespace storesep::core
