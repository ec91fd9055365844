#pragma once
// The storesep subcommands as plain functions: argument parsing lives in
// main.cpp (the only translation unit that includes CLI11); everything here is
// wiring of the libraries. Each returns the process exit code of DESIGN.md
// section 4: 0 success, 1 the run ended abnormally, 2 bad input or usage.
#include <memory>
#include <string>
#include <vector>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/config.hpp"

namespace storesep::apps {

struct RunArgs {
  std::vector<std::string> decks;
  std::string output_h5;
  std::string output_csv;  ///< empty: no CSV
  bool json = false;
  std::string resume;  ///< a killed run's record to continue (instead of output_h5)
};

struct CompareArgs {
  std::string a, b;  ///< records (.h5), or trajectory CSVs (.csv) in csv_frame
  std::string csv_frame = "flight";  ///< frame of a CSV's position and attitude
  bool json = false;
};

/// `storesep loads`: a record's aerodynamic loads as a load-history table.
struct LoadsArgs {
  std::string record;
  std::string output;         ///< .csv or .h5
  std::string axes = "body";  ///< body, flight, pylon or rotated
  std::vector<double> rotation_from_flight_deg;  ///< rotated: nu, eta, omega
  std::vector<double> moment_point_ft{0.0, 0.0, 0.0};  ///< from the cg, body axes
  bool dimensional = false;  ///< lb and ft-lb instead of coefficients
};

struct CrosscheckArgs {
  /// Deck files merged in order, or exactly one trajectory record (a name ending in .h5).
  std::vector<std::string> inputs;
  bool json = false;
  bool study = false;     ///< convergence study (decks only)
  double scatter = 0.005; ///< data scatter on each coefficient
  double rtol = 1e-10;    ///< CVODE reference relative tolerance
};


/// The aero source a deck names (closed_form, flowfield analytic, tabulated or
/// fitted). Throws DeckError, a flow-field or model-file error (all
/// std::runtime_error): bad input.
std::unique_ptr<core::AeroSource> MakeAeroSource(const core::RunConfig& config);

int RunCommand(const RunArgs& args);
int DeckCommand(const std::vector<std::string>& decks);
int CompareCommand(const CompareArgs& args);
int LoadsCommand(const LoadsArgs& args);
int ShowCommand(const std::string& record);
/// Exit 0 within budget, 1 budget exceeded (or an integration failed), 2 bad input.
int CrosscheckCommand(const CrosscheckArgs& args);

}  // namespace storesep::apps
