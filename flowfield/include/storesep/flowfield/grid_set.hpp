#pragma once
// Grid data sets (DESIGN.md section 6; Vol. II Section 4 and Table 2): a table
// of store positions and attitudes relative to the aircraft with the six
// body-axis coefficients measured (or synthesised) there. Free-air sets have the
// same columns with no aircraft present; interference sets (grid minus free
// stream, Vol. I Section 3.4) too. Files: HDF5 (the record) and CSV (import and
// export), both specified in docs/file-formats.md, "Grid sets".
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "storesep/core/coefficients.hpp"
#include "storesep/core/config.hpp"

namespace storesep::flowfield {

/// One grid point. Positions are full scale, in the axis system the set's
/// metadata names; angles are degrees (interface units, DESIGN.md section 2).
struct GridPoint {
  /// Store cg displacement from its carriage position, ft.
  double x_ft = 0.0, y_ft = 0.0, z_ft = 0.0;
  /// Euler yaw, pitch, roll (psi, theta, phi sequence, App. M TME seq 2) of the
  /// store body axes relative to the grid's axes, deg.
  double dpsi_deg = 0.0, dtheta_deg = 0.0, dphi_deg = 0.0;
  /// Store angle of attack and sideslip to the free stream (App. C), deg.
  double alpha_deg = 0.0, beta_deg = 0.0;
  /// CN, CY, CA, Cl, Cm, Cn in the Vol. II body-axis sign convention.
  core::Coefficients coefficients;
  double mach = 0.0;     ///< free-stream Mach number of the point
  double q_psf = 0.0;    ///< free-stream dynamic pressure of the point, psf
  std::int64_t run = 0;  ///< run number (Vol. II Table 2)
  std::int64_t ndx = 0;  ///< point index within the run
};

/// Axis system of a grid's positions and attitudes (docs/conventions.md).
enum class GridAxisSystem { kPylon, kFlight, kAircraft };
/// What the coefficient columns hold.
enum class GridContent {
  kCoefficients,  ///< total coefficients as measured (grid or free-air test)
  kInterference,  ///< interference coefficients: grid minus free stream at the same attitude
};

const char* GridAxisSystemName(GridAxisSystem axes);  ///< "pylon", "flight", "aircraft"
const char* GridContentName(GridContent content);     ///< "coefficients", "interference"

struct GridMetadata {
  std::string aircraft_configuration;  ///< e.g. "wing/pylon, left inboard, TER station 1"
  double aircraft_alpha_deg = 0.0;     ///< aircraft angle of attack of the test
  double mach = 0.0;                   ///< nominal Mach number of the set
  GridAxisSystem axis_system = GridAxisSystem::kPylon;
  bool synthetic = false;  ///< true: made by a program (say which in description), not measured
  bool free_air = false;   ///< true: no aircraft present (free-stream data)
  GridContent content = GridContent::kCoefficients;
  std::string description;  ///< free text: source, scatter, program and seed, ...
};

struct GridSet {
  GridMetadata metadata;
  std::vector<GridPoint> points;
  /// What loading did that a user should know: identical duplicates merged,
  /// unknown CSV columns or metadata ignored, defaults taken. Not written.
  std::vector<std::string> notes;
};

// ---------------------------------------------------------------------------
// Columns.

/// The 18 columns of a grid set, in file order (DESIGN.md section 6).
enum class GridColumn : int {
  kX,
  kY,
  kZ,
  kDpsi,
  kDtheta,
  kDphi,
  kAlpha,
  kBeta,
  kCN,
  kCY,
  kCA,
  kCl,
  kCm,
  kCn,
  kMach,
  kQ,
  kRun,
  kNdx,
  kCount
};
inline constexpr std::size_t kNumGridColumns = static_cast<std::size_t>(GridColumn::kCount);

struct GridColumnInfo {
  std::string_view name;         ///< column / dataset name, e.g. "x_ft"
  std::string_view unit;         ///< `units` attribute: "ft", "deg", "1", "psf"
  std::string_view description;  ///< `description` attribute
  bool integer;                  ///< run and ndx are integers (int64 in HDF5)
};
extern const std::array<GridColumnInfo, kNumGridColumns> kGridColumns;

/// A column's value as a double (run and ndx converted exactly).
double GridValue(const GridPoint& p, GridColumn c);

// ---------------------------------------------------------------------------
// Errors.

/// A grid file that cannot be used: names the file, the data row (1-based; 0
/// for the header or the file as a whole), the CSV line where there is one and
/// the column ("" for the file as a whole). what() reads, e.g.,
///   grid file 'g.csv': row 7 (line 18), column 'CN': 'abc' is not a number
///   grid file 'g.h5': row 0 (whole file), column 'Cl': required column missing ...
/// The storesep CLI maps it to exit code 2 (bad input).
class GridError : public std::runtime_error {
 public:
  GridError(std::string path, std::size_t row, std::size_t line, std::string column,
            const std::string& detail);
  const std::string& path() const { return path_; }
  std::size_t row() const { return row_; }
  std::size_t line() const { return line_; }  ///< CSV line (1-based), 0 for HDF5
  const std::string& column() const { return column_; }
  const std::string& detail() const { return detail_; }

 private:
  std::string path_;
  std::size_t row_;
  std::size_t line_;
  std::string column_;
  std::string detail_;
};

// ---------------------------------------------------------------------------
// Files.

/// Bounded work (issue 18, docs/hardening.md): the points a grid reader may
/// allocate. Checked before a point is stored: an HDF5 set's extent before
/// its columns are read, a CSV set's rows as they are read. `key` is what a
/// user raises it with, for the message (a `fit` flag, a deck key).
struct GridPointLimit {
  std::size_t max_points = core::kDefaultMaxGridPoints;
  std::string key = "max_grid_points";
};

/// Writes the HDF5 form (format "storesep-grid", format_version 1): root
/// attributes for the metadata, /points/<column> 1-D datasets with `units` and
/// `description` attributes. Values are written as given (no validation), bit
/// for bit. Throws std::runtime_error naming the file on any HDF5 failure.
void WriteGridHdf5(const GridSet& set, const std::string& path);
/// Reads and validates an HDF5 grid set (ValidateGridSet). Throws GridError.
GridSet ReadGridHdf5(const std::string& path, const GridPointLimit& limit = {});

/// Writes the CSV form: `# key = value` metadata lines, one header line with
/// the column names, one line per point, reals with 17 significant digits (so
/// every double reads back to the same bits), run and ndx as integers.
void WriteGridCsv(const GridSet& set, const std::string& path);
/// Reads and validates a CSV grid set. Columns may come in any order; unknown
/// columns and metadata keys are ignored with a note. Throws GridError.
GridSet ReadGridCsv(const std::string& path, const GridPointLimit& limit = {});
/// The same for CSV text held in memory, `path` naming it in errors.
GridSet ParseGridCsv(const std::string& text, const std::string& path,
                     const GridPointLimit& limit = {});

/// By extension: ".h5"/".hdf5" HDF5, ".csv" CSV; anything else is a GridError.
GridSet ReadGridSet(const std::string& path, const GridPointLimit& limit = {});
void WriteGridSet(const GridSet& set, const std::string& path);

/// The checks every reader applies, for sets built in code: every value finite
/// (NaN and infinities refused), at least one point, no two points at the same
/// position, attitude, alpha, beta and Mach unless their coefficients agree
/// exactly (then the later one is dropped and a note says so; otherwise a
/// GridError names the later row and the first coefficient that differs).
/// `path` names the set in messages; `lines[i]` is point i's CSV line (may be
/// empty: no lines).
void ValidateGridSet(GridSet* set, const std::string& path,
                     std::span<const std::size_t> lines = {});

// ---------------------------------------------------------------------------
// Coverage.

/// The independent variables of a grid point.
enum class GridAxis { kX, kY, kZ, kDpsi, kDtheta, kDphi, kAlpha, kBeta, kMach };
inline constexpr std::size_t kNumGridAxes = 9;
/// The six pose axes of an interference model, in model order.
inline constexpr std::array<GridAxis, 6> kPoseAxes = {
    GridAxis::kX, GridAxis::kY, GridAxis::kZ, GridAxis::kDpsi, GridAxis::kDtheta, GridAxis::kDphi};
/// The axes of a free-air (free-stream) set.
inline constexpr std::array<GridAxis, 3> kFreeAirAxes = {GridAxis::kAlpha, GridAxis::kBeta,
                                                         GridAxis::kMach};
GridColumn ColumnOf(GridAxis axis);
double AxisValue(const GridPoint& p, GridAxis axis);

struct AxisCoverage {
  GridAxis axis = GridAxis::kX;
  std::string name;  ///< column name, e.g. "z_ft"
  double min = 0.0, max = 0.0;
  /// Distinct values, ascending; values closer than the node tolerance count as one.
  std::vector<double> nodes;
  bool swept() const { return nodes.size() > 1; }
};

struct GridCoverage {
  std::size_t points = 0;
  /// Every one of the nine axes, in GridAxis order.
  std::vector<AxisCoverage> axes;
  /// The axes the structure was judged on (kPoseAxes for a grid, kFreeAirAxes
  /// for a free-air set, or those asked for).
  std::vector<GridAxis> structure_axes;
  /// True if the points are the full Cartesian product of the swept structure
  /// axes' nodes, each combination exactly once.
  bool structured = false;
  /// Why not, if not (e.g. "combination x_ft = 1, z_ft = 4 is missing").
  std::string structure_problem;

  const AxisCoverage& axis(GridAxis a) const { return axes[static_cast<std::size_t>(a)]; }
  std::vector<GridAxis> swept_structure_axes() const;
  /// A multi-line report: per axis range and node count, swept axes, structure.
  std::string Report() const;
};

/// Node tolerance used by Coverage and the tables: values of one axis closer
/// than this (in the axis's unit, ft or deg or Mach) are the same node.
inline constexpr double kDefaultNodeTolerance = 1e-6;

GridCoverage Coverage(const GridSet& set, double node_tolerance = kDefaultNodeTolerance);
GridCoverage Coverage(const GridSet& set, std::span<const GridAxis> structure_axes,
                      double node_tolerance = kDefaultNodeTolerance);

/// Index of `value` among `nodes` (ascending) within `tolerance`, or -1.
int FindNode(std::span<const double> nodes, double value, double tolerance);

}  // namespace storesep::flowfield
