#pragma once
// The storesep subcommands as plain functions: argument parsing lives in
// main.cpp (the only translation unit that includes CLI11); everything here is
// wiring of the libraries. Each returns the process exit code of DESIGN.md
// section 4: 0 success, 1 the run ended abnormally, 2 bad input or usage.
#include <string>
#include <vector>

namespace storesep::apps {

struct RunArgs {
  std::vector<std::string> decks;
  std::string output_h5;
  std::string output_csv;  ///< empty: no CSV
  bool json = false;
};

struct CompareArgs {
  std::string a, b;
  bool json = false;
};

struct CrosscheckArgs {
  /// Deck files merged in order, or exactly one trajectory record (a name ending in .h5).
  std::vector<std::string> inputs;
  bool json = false;
  bool study = false;     ///< convergence study (decks only)
  double scatter = 0.005; ///< data scatter on each coefficient
  double rtol = 1e-10;    ///< CVODE reference relative tolerance
};

struct DemoArgs {
  std::string out_dir = "demo-out";
  bool json = false;
};

int RunCommand(const RunArgs& args);
int DeckCommand(const std::vector<std::string>& decks);
int CompareCommand(const CompareArgs& args);
int ShowCommand(const std::string& record);
/// Exit 0 within budget, 1 budget exceeded (or an integration failed), 2 bad input.
int CrosscheckCommand(const CrosscheckArgs& args);
int DemoCommand(const DemoArgs& args);

}  // namespace storesep::apps
