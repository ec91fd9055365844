#pragma once
// The model file (HDF5, root attribute format = "storesep-model",
// format_version = 1; docs/fitting.md, "Model file"): family, basis
// (hyper-parameters), parameters and covariance per coefficient, training
// grid coverage, residual statistics and outliers.
#include <string>

#include "storesep/fitting/fit.hpp"

namespace storesep::fitting {

/// Writes `result` (with the options it was fitted with). Throws
/// std::runtime_error naming the file on any HDF5 failure.
void WriteModelHdf5(const FitResult& result, const FitOptions& options, const std::string& path);

/// Reads a model file back into the same model (bit for bit) and its
/// statistics; *options (if given) receives the fit's options. Throws
/// std::runtime_error naming the file and the dataset for a missing or
/// malformed file, or one whose format is not "storesep-model".
FitResult ReadModelHdf5(const std::string& path, FitOptions* options = nullptr);

}  // namespace storesep::fitting
