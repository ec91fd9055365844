#pragma once
// storesep sweep (issue 9): a release-envelope or Monte Carlo study on every
// core and, under mpirun, across ranks. main.cpp parses the arguments into
// SweepArgs. Exit codes of DESIGN.md section 4: 0 the sweep completed (unsafe
// cases are results, not failures), 1 it stopped abnormally, 2 bad input.
#include <string>

namespace storesep::apps {

struct SweepArgs {
  std::string study;   ///< study file (docs/sweep.md)
  std::string output;  ///< result file (HDF5); its journal is OUTPUT.journal
  /// Worker threads per rank; 0: the cores divided among the ranks on this node.
  int threads = 0;
  bool json = false;
};

int SweepCommand(const SweepArgs& args);

}  // namespace storesep::apps
