#pragma once
// The model file (HDF5, root attribute format = "storesep-model",
// format_version = 2; docs/fitting.md, "Model file"): family, basis
// (hyper-parameters), parameters and covariance per coefficient, training
// grid coverage, residual statistics and outliers, and the free-air
// (free-stream) data the interference was reduced with. The file alone is
// enough to evaluate total coefficients: it is an aero source
// (MakeFittedAeroSource; a deck names it with [aero.flowfield] model =
// "fitted", model_file = "MODEL.h5").
#include <memory>
#include <string>

#include "storesep/fitting/fit.hpp"
#include "storesep/flowfield/flow_field_source.hpp"
#include "storesep/flowfield/free_stream.hpp"
#include "storesep/flowfield/grid_set.hpp"

namespace storesep::fitting {

/// What a model file holds, read back.
struct ModelFile {
  FitResult fit;       ///< the model (fit.model), its statistics and outliers
  FitOptions options;  ///< the options it was fitted with
  /// The free-stream table built from the embedded free-air set (never null).
  std::shared_ptr<const flowfield::FreeStreamModel> free_stream;
  /// The embedded free-air set and the table options it is read with (what
  /// free_stream was built from; enough to write the file again).
  flowfield::GridSet free_air;
  flowfield::FreeStreamTableOptions free_stream_options;
  /// The grid set's aircraft_configuration (root attribute
  /// grid_configuration: for a storesep grid, the installation's setup
  /// title); empty for a file written before issue 17.
  std::string grid_configuration;
};

/// Writes `fit` (fitted with `options`) and the free-air set its grid was
/// reduced with. The free-air set must give a flowfield::FreeStreamTable with
/// `free_stream_options` (checked before anything is written: GridError
/// otherwise). Throws std::invalid_argument if `fit` holds no model and
/// std::runtime_error naming the file on any HDF5 failure.
void WriteModelFile(const std::string& path, const FitResult& fit, const FitOptions& options,
                    const flowfield::GridSet& free_air,
                    const flowfield::FreeStreamTableOptions& free_stream_options = {},
                    const std::string& grid_configuration = {});

/// Reads a model file: the same model bit for bit, its statistics, options
/// and free stream. Throws std::runtime_error naming the file and the
/// dataset or attribute for a missing, malformed or foreign file (format not
/// "storesep-model", an unknown family or format_version).
ModelFile ReadModelFile(const std::string& path);

/// Issue 17 (model-in-the-loop captive runs): the 1-sigma of the model's
/// own error at a pose, per coefficient: the larger of the interference's
/// Sigma (parameters plus cross-validated model error) and the model-form
/// error (extrapolation beyond the grid) where the file has one.
core::Coefficients ModelErrorSigma(const ModelFile& file, const flowfield::StorePose& pose);
/// The 1-sigma of the change of that error from `from` to `to`: the two
/// errors correlated by exp(-|d|^2 / 2), d the pose difference in the
/// model-form error's correlation lengths (1 ft, 10 deg without one).
core::Coefficients ModelErrorChangeSigma(const ModelFile& file, const flowfield::StorePose& from,
                                         const flowfield::StorePose& to);

/// Issue 17: how far a pose lies beyond the grid's pose box, in grid
/// spacings (twice the model-form error's resolution, the half median
/// spacing of the grid's stations): the largest over the coordinates the grid
/// steps along; 0 inside the box, and 0 for a file without a model-form
/// error.
double GridExcursion(const ModelFile& file, const flowfield::StorePose& pose);

/// The total-coefficient aero source of a model file: its free stream plus
/// its fitted interference (flowfield::FlowFieldAeroSource).
std::unique_ptr<flowfield::FlowFieldAeroSource> MakeFittedAeroSource(const ModelFile& file,
                                                                     std::string label = "model");

}  // namespace storesep::fitting
