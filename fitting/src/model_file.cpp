#include "storesep/fitting/model_file.hpp"

#include <fmt/format.h>
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "storesep/core/hdf5_probe.hpp"
#include "storesep/core/hdf5_util.hpp"
#include "storesep/core/input_file.hpp"

namespace storesep::fitting {
namespace {

constexpr const char* kFormat = "storesep-model";
constexpr const char* kFormatVersion = "2";
constexpr const char* kFamily = "direct-expansion";

namespace h5 = core::hdf5;

/// The largest magnitude a model file's basis, coverage, parameters and
/// covariance may hold: a NaN or 1e300 loaded before (issue 18).
constexpr double kMaxModelMagnitude = 1e100;
/// The largest count a model file's reals may hold (exact in a double).
constexpr double kMaxCount = 9007199254740991.0;  // 2^53 - 1
/// The largest int, for options stored among reals and cast to int.
constexpr double kMaxInt = 2147483647.0;

/// A model file open for writing or reading: double datasets (one or two
/// dimensions, groups created on the way) and string attributes, every
/// HDF5 call checked through core::hdf5 (errors name the file and carry
/// HDF5's own detail), HDF5's error printing off while it is open.
class File {
 public:
  /// `open(check)` is H5Fcreate or H5Fopen of `path`, called with the printing
  /// off.
  template <typename Open>
  File(const std::string& path, Open open)
      : check_(path, "model file",
               [path](const std::string& message) {
                 throw std::runtime_error(fmt::format("model file '{}': {}", path, message));
               }),
        file_(h5::File(open(check_), check_, "opening")) {}
  [[noreturn]] void Fail(const std::string& what) const { check_.Fail(what); }

  void Write(const std::string& name, const double* data, hsize_t rows, hsize_t cols = 0) {
    const std::string op = "writing " + name;
    const hsize_t dims[2] = {rows, cols};
    h5::Handle space = h5::Space(H5Screate_simple(cols == 0 ? 1 : 2, dims, nullptr), check_, op);
    h5::Handle lcpl = h5::Plist(H5Pcreate(H5P_LINK_CREATE), check_, op);
    check_(H5Pset_create_intermediate_group(lcpl.get(), 1), op);
    h5::Handle ds = h5::Dataset(H5Dcreate2(file_.get(), name.c_str(), H5T_IEEE_F64LE, space.get(),
                                           lcpl.get(), H5P_DEFAULT, H5P_DEFAULT),
                                check_, "creating " + name);
    if (rows * (cols == 0 ? 1 : cols) > 0) {
      check_(H5Dwrite(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), op);
    }
    ds.Close(check_, op);
  }
  void Write(const std::string& name, const std::vector<double>& v) {
    Write(name, v.data(), v.size());
  }
  void Scalar(const std::string& name, double v) { Write(name, &v, 1); }

  /// True if the dataset exists (its group must).
  bool Has(const std::string& name) const { return h5::HasLink(file_.get(), name.c_str(), check_); }
  std::vector<double> Read(const std::string& name, hsize_t* rows = nullptr,
                           hsize_t* cols = nullptr) const {
    if (!Has(name)) Fail("finding dataset " + name);
    std::vector<hsize_t> dims;
    std::vector<double> v = h5::ReadNumericDataset<double>(file_.get(), name, check_, 2, &dims);
    if (dims.empty()) Fail("reading " + name + " (not 1 or 2 dimensions)");
    if (rows) *rows = dims[0];
    if (cols) *cols = dims.size() == 2 ? dims[1] : 0;
    return v;
  }
  /// Element `i` of `v` (read from `name`) as a whole number in [lo, hi].
  double Whole(const std::vector<double>& v, std::size_t i, const std::string& name, double lo,
               double hi) const {
    return h5::RequireWhole(v[i], fmt::format("{}[{}]", name, i), lo, hi, check_);
  }
  /// `v`, read from `name`, if every value is finite and of a model's scale.
  const std::vector<double>& Sane(const std::string& name, const std::vector<double>& v) const {
    h5::RequireWithin(v, name, kMaxModelMagnitude, check_);
    return v;
  }
  double Scalar(const std::string& name) const {
    const auto v = Read(name);
    if (v.size() != 1) Fail("reading scalar " + name);
    return v[0];
  }

  /// A string attribute of the object `on` ("/" the root, or a group that
  /// exists).
  void SetAttribute(const char* name, const std::string& value, const char* on = "/") {
    h5::WriteStringAttribute(Object(on).get(), name, value, check_);
  }
  std::string Attribute(const char* name, const char* on = "/") const {
    const bool root = std::string(on) == "/";
    const std::string where = root ? name : std::string(on) + "@" + name;
    if (!root && !Has(on)) Fail("finding attribute " + where);
    const h5::Handle object = Object(on);
    if (!h5::HasAttribute(object.get(), name, check_)) Fail("finding attribute " + where);
    return h5::ReadStringAttribute(object.get(), name, check_);
  }
  /// A root string attribute, empty if the file has none.
  std::string OptionalAttribute(const char* name) const {
    const h5::Handle object = Object("/");
    if (!h5::HasAttribute(object.get(), name, check_)) return {};
    return h5::ReadStringAttribute(object.get(), name, check_);
  }

 private:
  h5::Handle Object(const char* on) const {
    return {check_(H5Oopen(file_.get(), on, H5P_DEFAULT), std::string("opening ") + on),
            H5Oclose};
  }

  h5::QuietHdf5Errors quiet_;  // first: printing off before the file is opened
  h5::Checker check_;
  h5::Handle file_;
};

// The embedded free-air set: free_air/points (n x 18, the columns of
// flowfield::kGridColumns in order; run and ndx as doubles, exact below
// 2^53), free_air/metadata (aircraft alpha deg, Mach, synthetic),
// free_air/table_options (axes 0 alpha-beta / 1 cruciform, mach tolerance,
// unswept-angle tolerance deg, l2/l1, node tolerance, then smoothing 0/1,
// smoothing max degree, smoothing symmetry 0 detect / 1 impose / 2 none;
// files written before the smoothing hold the first 5 and read as off), and
// string attributes
// of the group free_air (configuration, description).
constexpr std::size_t kColumns = flowfield::kNumGridColumns;

void WriteFreeAir(File& f, const flowfield::GridSet& set,
                  const flowfield::FreeStreamTableOptions& o) {
  std::vector<double> table;
  table.reserve(set.points.size() * kColumns);
  for (const auto& p : set.points)
    for (std::size_t c = 0; c < kColumns; ++c)
      table.push_back(flowfield::GridValue(p, static_cast<flowfield::GridColumn>(c)));
  f.Write("free_air/points", table.data(), set.points.size(), kColumns);
  f.Write("free_air/metadata",
          {set.metadata.aircraft_alpha_deg, set.metadata.mach, double(set.metadata.synthetic)});
  f.Write("free_air/table_options",
          {o.axes == flowfield::FreeStreamAxes::kCruciform ? 1.0 : 0.0, o.mach_tolerance,
           o.unswept_angle_tolerance_deg, o.l2_over_l1, o.node_tolerance, double(o.smoothing),
           double(o.smoothing_max_degree), double(static_cast<int>(o.smoothing_symmetry))});
  f.SetAttribute("configuration", set.metadata.aircraft_configuration, "free_air");
  f.SetAttribute("description", set.metadata.description, "free_air");
}

flowfield::GridSet ReadFreeAir(const File& f, const std::string& path,
                               flowfield::FreeStreamTableOptions* o) {
  flowfield::GridSet set;
  hsize_t rows = 0, cols = 0;
  const auto v = f.Read("free_air/points", &rows, &cols);
  if (cols != kColumns) f.Fail(fmt::format("reading free_air/points (not n x {})", kColumns));
  for (hsize_t i = 0; i < rows; ++i) {
    const double* r = &v[i * kColumns];
    flowfield::GridPoint p;
    p.x_ft = r[0], p.y_ft = r[1], p.z_ft = r[2];
    p.dpsi_deg = r[3], p.dtheta_deg = r[4], p.dphi_deg = r[5];
    p.alpha_deg = r[6], p.beta_deg = r[7];
    p.coefficients = {r[8], r[9], r[10], r[11], r[12], r[13]};
    p.mach = r[14], p.q_psf = r[15];
    const std::size_t at = static_cast<std::size_t>(i) * kColumns;
    p.run = static_cast<std::int64_t>(f.Whole(v, at + 16, "free_air/points", -kMaxCount, kMaxCount));
    p.ndx = static_cast<std::int64_t>(f.Whole(v, at + 17, "free_air/points", -kMaxCount, kMaxCount));
    set.points.push_back(p);
  }
  const auto meta = f.Read("free_air/metadata");
  if (meta.size() != 3) f.Fail("reading free_air/metadata (wrong size)");
  set.metadata.aircraft_alpha_deg = meta[0];
  set.metadata.mach = meta[1];
  set.metadata.synthetic = meta[2] != 0.0;
  set.metadata.free_air = true;
  set.metadata.content = flowfield::GridContent::kCoefficients;
  set.metadata.aircraft_configuration = f.Attribute("configuration", "free_air");
  set.metadata.description = f.Attribute("description", "free_air");
  const auto t = f.Read("free_air/table_options");
  if (t.size() != 5 && t.size() != 8) f.Fail("reading free_air/table_options (wrong size)");
  o->axes = t[0] != 0.0 ? flowfield::FreeStreamAxes::kCruciform
                        : flowfield::FreeStreamAxes::kAlphaBeta;
  o->mach_tolerance = t[1], o->unswept_angle_tolerance_deg = t[2];
  o->l2_over_l1 = t[3], o->node_tolerance = t[4];
  o->smoothing = false;  // 5 values: written before the smoothing existed
  if (t.size() == 8) {
    if (t[7] != 0.0 && t[7] != 1.0 && t[7] != 2.0)
      f.Fail(fmt::format("reading free_air/table_options (smoothing symmetry {:g})", t[7]));
    o->smoothing = t[5] != 0.0;
    o->smoothing_max_degree = static_cast<int>(f.Whole(t, 6, "free_air/table_options", 0, kMaxInt));
    o->smoothing_symmetry = static_cast<flowfield::FreeStreamSymmetry>(static_cast<int>(t[7]));
  }
  flowfield::ValidateGridSet(&set, path + " (free_air)");
  return set;
}

/// The model-form error (model_form_error.hpp), group model_form: inside
/// (6), growth and cap (6 x 6, a row per coefficient, a column per pose
/// axis), source (6), deep (6), exponent (6), z_ft (z_deepest, z_reference), resolution
/// (6), correlation_length (6), support (n x 6).
void WriteModelForm(File& f, const ModelFormError& m) {
  if (m.empty()) return;
  auto matrix = [](const std::array<std::array<double, 6>, 6>& a) {
    std::vector<double> v;
    for (const auto& row : a) v.insert(v.end(), row.begin(), row.end());
    return v;
  };
  f.Write("model_form/inside", std::vector<double>(m.inside.begin(), m.inside.end()));
  const std::vector<double> growth = matrix(m.growth), cap = matrix(m.cap);
  f.Write("model_form/growth", growth.data(), 6, 6);
  f.Write("model_form/cap", cap.data(), 6, 6);
  std::vector<double> source;
  for (const GrowthSource g : m.source) source.push_back(static_cast<double>(g));
  f.Write("model_form/source", source);
  f.Write("model_form/deep", std::vector<double>(m.deep.begin(), m.deep.end()));
  f.Write("model_form/exponent", std::vector<double>(m.exponent.begin(), m.exponent.end()));
  f.Write("model_form/z_ft", {m.z_deepest_ft, m.z_reference_ft});
  f.Write("model_form/resolution", std::vector<double>(m.resolution.begin(), m.resolution.end()));
  f.Write("model_form/correlation_length",
          std::vector<double>(m.correlation_length.begin(), m.correlation_length.end()));
  std::vector<double> support;
  for (const PoseVector& p : m.support) support.insert(support.end(), p.begin(), p.end());
  f.Write("model_form/support", support.data(), m.support.size(), 6);
}

/// Empty for a file written before the model-form error was estimated.
ModelFormError ReadModelForm(const File& f) {
  ModelFormError m;
  if (!f.Has("model_form")) return m;
  auto vec6 = [&](const std::string& name) {
    const std::vector<double> v = f.Read("model_form/" + name);
    if (v.size() != 6) f.Fail("reading model_form/" + name + " (not 6 values)");
    std::array<double, 6> a{};
    std::copy(v.begin(), v.end(), a.begin());
    return a;
  };
  auto mat6 = [&](const std::string& name) {
    hsize_t rows = 0, cols = 0;
    const std::vector<double> v = f.Read("model_form/" + name, &rows, &cols);
    if (rows != 6 || cols != 6) f.Fail("reading model_form/" + name + " (not 6 x 6)");
    std::array<std::array<double, 6>, 6> a{};
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) a[i][j] = v[6 * i + j];
    return a;
  };
  m.inside = vec6("inside");
  m.growth = mat6("growth");
  m.cap = mat6("cap");
  const std::array<double, 6> source = vec6("source");
  for (int d = 0; d < 6; ++d) {
    if (source[d] != std::floor(source[d]) || source[d] < 0 || source[d] > 3)
      f.Fail("reading model_form/source (not a growth source 0..3)");
    m.source[d] = static_cast<GrowthSource>(static_cast<int>(source[d]));
  }
  m.deep = vec6("deep");
  const std::array<double, 6> exponent = vec6("exponent");
  for (int d = 0; d < 6; ++d) {
    if (exponent[d] != std::floor(exponent[d]))
      f.Fail("reading model_form/exponent (not whole numbers)");
    m.exponent[d] = static_cast<int>(std::clamp(exponent[d], -1.0, 99.0));
  }
  const std::vector<double> z = f.Read("model_form/z_ft");
  if (z.size() != 2) f.Fail("reading model_form/z_ft (not 2 values)");
  m.z_deepest_ft = z[0], m.z_reference_ft = z[1];
  m.resolution = vec6("resolution");
  m.correlation_length = vec6("correlation_length");
  hsize_t rows = 0, cols = 0;
  const std::vector<double> support = f.Read("model_form/support", &rows, &cols);
  if (cols != 6 || rows == 0) f.Fail("reading model_form/support (not n x 6, n > 0)");
  for (hsize_t i = 0; i < rows; ++i) {
    PoseVector p{};
    std::copy(support.begin() + 6 * i, support.begin() + 6 * i + 6, p.begin());
    m.support.push_back(p);
  }
  try {
    m.Validate();
  } catch (const std::invalid_argument& e) {
    f.Fail(std::string("checking model_form (") + e.what() + ")");
  }
  return m;
}

}  // namespace

void WriteModelFile(const std::string& path, const FitResult& r, const FitOptions& o,
                    const flowfield::GridSet& free_air,
                    const flowfield::FreeStreamTableOptions& free_stream_options,
                    const std::string& grid_configuration) {
  if (!r.model) throw std::invalid_argument("WriteModelFile: the result holds no model");
  if (!free_air.metadata.free_air)
    throw flowfield::GridError(path, 0, 0, "free_air",
                               "the free-stream data to embed is not a free-air set");
  // A set the reader could not turn into a table is refused before writing.
  flowfield::FreeStreamTable::FromFreeAir(free_air, free_stream_options, "free-air set");
  File f(path, [&](const h5::Checker& c) {
    return H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT,
                     h5::ChecksummedFormatAccess(c).get());
  });
  f.SetAttribute("format", kFormat);
  f.SetAttribute("format_version", kFormatVersion);
  f.SetAttribute("family", kFamily);
  f.SetAttribute("description", r.model->Describe());
  if (!grid_configuration.empty()) f.SetAttribute("grid_configuration", grid_configuration);
  const ExpansionInterference& m = *r.model;
  const ExpansionBasis& b = m.basis();
  f.Scalar("mach", m.mach());
  f.Write("basis/lateral", {b.x_centre_ft, b.x_scale_ft, double(b.x_terms), b.y_centre_ft,
                            b.y_scale_ft, double(b.y_terms)});
  f.Write("basis/z", {b.z_origin_ft, b.decay_length_ft, b.decay_ratio, double(b.z_terms)});
  f.Write("basis/attitude",
          {double(b.attitude_swept[0]), double(b.attitude_swept[1]), double(b.attitude_swept[2]),
           b.attitude_scale_rad[0], b.attitude_scale_rad[1], b.attitude_scale_rad[2],
           double(b.quadratic_attitude)});
  f.Write("basis/bump_centres_ft", b.bump_centres_ft);
  f.Write("basis/bump_widths_ft", b.bump_widths_ft);
  f.Write("basis/wave", {double(b.wave), b.wave_x_ft, b.wave_slope, b.wave_width_ft});
  f.Write("hyper/options",
          {o.decay_length_ft, o.decay_ratio, double(o.z_terms), double(o.max_xy_terms),
           double(o.quadratic_attitude), double(o.z_bumps), o.regularisation,
           double(static_cast<int>(o.loss)), o.huber_delta, o.outlier_threshold_sigma,
           double(o.cv_folds), double(o.cv_seed), double(o.compute_covariance),
           double(o.max_iterations), double(o.oblique_wave), double(o.select_basis),
           double(o.selection_folds), o.selection_time_budget_s, o.station_tolerance_ft,
           o.station_tolerance_deg});
  // What the fit used: lambda (chosen with select_basis) and the selection.
  f.Write("hyper/chosen", {r.regularisation, double(r.selection.done), r.selection.score,
                           double(r.selection.candidates), r.selection.seconds});
  f.Write("coverage/min", std::vector<double>(m.coverage().min.begin(), m.coverage().min.end()));
  f.Write("coverage/max", std::vector<double>(m.coverage().max.begin(), m.coverage().max.end()));
  f.Scalar("coverage/points", double(r.points));
  for (int c = 0; c < 6; ++c) {
    const std::string name = core::kCoefficientNames[c];
    f.Write("parameters/" + name, m.parameters()[c].data(), m.parameters()[c].size());
    const Eigen::MatrixXd& C = m.covariance()[c];  // symmetric: storage order is immaterial
    f.Write("covariance/" + name, C.data(), C.rows(), C.cols());
    const auto& s = r.stats[c];
    f.Write("statistics/" + name, {s.rms_residual, s.cv_rms, s.noise_sigma, double(s.outliers),
                                   m.model_error()[c], double(s.misfit_kept), s.misfit_max});
  }
  std::vector<double> out;
  for (const auto& x : r.outliers)
    out.insert(out.end(), {double(x.row), double(x.coefficient), x.residual, x.residual_sigmas});
  f.Write("outliers", out.data(), r.outliers.size(), 4);
  WriteModelForm(f, r.model_form);
  WriteFreeAir(f, free_air, free_stream_options);
}

ModelFile ReadModelFile(const std::string& path) {
  if (const auto problem = core::InputFileProblem(path))
    throw std::runtime_error(fmt::format("model file '{}': {}", path, *problem));
  if (const auto problem = core::hdf5::Hdf5StructureProblem(path))
    throw std::runtime_error(fmt::format("model file '{}': {}", path, *problem));
  const File f(path,
               [&](const h5::Checker&) { return H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT); });
  if (f.Attribute("format") != kFormat) f.Fail("checking format (not \"storesep-model\")");
  const std::string version = f.Attribute("format_version");
  if (version != kFormatVersion)
    f.Fail(fmt::format("checking format_version ({}; this build reads {}{})", version,
                       kFormatVersion,
                       version == "1" ? ": version 1 holds no free-stream data, fit again" : ""));
  if (f.Attribute("family") != kFamily) f.Fail("checking family (not \"direct-expansion\")");
  ModelFile file;
  // What the model is made of must be numbers of a model's scale, and a
  // NaN basis size cast to int is undefined behaviour.
  const auto sane = [&](const std::string& name, const std::vector<double>& v) {
    return f.Sane(name, v);
  };
  ExpansionBasis b;
  auto lat = sane("basis/lateral", f.Read("basis/lateral"));
  auto z = sane("basis/z", f.Read("basis/z"));
  auto att = sane("basis/attitude", f.Read("basis/attitude"));
  if (lat.size() != 6 || z.size() != 4 || att.size() != 7) f.Fail("reading basis (wrong sizes)");
  const auto terms = [&](const char* name, double v) {
    if (!(v >= 0.0 && v <= 64.0 && v == std::floor(v)))
      f.Fail(fmt::format("checking basis {} ({:.6g}: a count of terms expected)", name, v));
    return static_cast<int>(v);
  };
  b.x_centre_ft = lat[0], b.x_scale_ft = lat[1], b.x_terms = terms("x_terms", lat[2]);
  b.y_centre_ft = lat[3], b.y_scale_ft = lat[4], b.y_terms = terms("y_terms", lat[5]);
  b.z_origin_ft = z[0], b.decay_length_ft = z[1], b.decay_ratio = z[2];
  b.z_terms = terms("z_terms", z[3]);
  for (int d = 0; d < 3; ++d) {
    b.attitude_swept[d] = att[d] != 0.0;
    b.attitude_scale_rad[d] = att[3 + d];
  }
  b.quadratic_attitude = att[6] != 0.0;
  b.bump_centres_ft = sane("basis/bump_centres_ft", f.Read("basis/bump_centres_ft"));
  b.bump_widths_ft = sane("basis/bump_widths_ft", f.Read("basis/bump_widths_ft"));
  const auto wave = sane("basis/wave", f.Read("basis/wave"));
  if (wave.size() != 4) f.Fail("reading basis/wave (wrong size)");
  b.wave = wave[0] != 0.0, b.wave_x_ft = wave[1], b.wave_slope = wave[2];
  b.wave_width_ft = wave[3];
  try {
    b.Validate();
  } catch (const std::invalid_argument& e) {
    f.Fail(std::string("checking basis (") + e.what() + ")");
  }
  const auto h = f.Read("hyper/options");
  // 15 values in files written before the basis selection, 20 since.
  if (h.size() != 15 && h.size() != 20) f.Fail("reading hyper/options (wrong size)");
  FitOptions& o = file.options;
  const auto count = [&](std::size_t i) {
    return static_cast<int>(f.Whole(h, i, "hyper/options", 0, kMaxInt));
  };
  o.decay_length_ft = h[0], o.decay_ratio = h[1], o.z_terms = count(2);
  o.max_xy_terms = count(3), o.quadratic_attitude = h[4] != 0, o.z_bumps = h[5] != 0;
  o.regularisation = h[6], o.huber_delta = h[8];
  o.loss = static_cast<Loss>(f.Whole(h, 7, "hyper/options", 0, static_cast<int>(Loss::kCauchy)));
  o.outlier_threshold_sigma = h[9], o.cv_folds = count(10);
  // The largest double below 2^64: a seed cast from it is defined.
  o.cv_seed = static_cast<std::uint64_t>(f.Whole(h, 11, "hyper/options", 0, 18446744073709549568.0));
  o.compute_covariance = h[12] != 0, o.max_iterations = count(13);
  o.oblique_wave = h[14] != 0;
  if (h.size() == 20) {
    o.select_basis = h[15] != 0, o.selection_folds = count(16);
    o.selection_time_budget_s = h[17], o.station_tolerance_ft = h[18];
    o.station_tolerance_deg = h[19];
  } else {
    o.select_basis = false;
  }
  PoseBox box;
  const auto mn = sane("coverage/min", f.Read("coverage/min"));
  const auto mx = sane("coverage/max", f.Read("coverage/max"));
  if (mn.size() != 6 || mx.size() != 6) f.Fail("reading coverage (wrong sizes)");
  for (int d = 0; d < 6; ++d) box.min[d] = mn[d], box.max[d] = mx[d];
  FitResult& r = file.fit;
  r.points = static_cast<std::size_t>(f.Whole({f.Scalar("coverage/points")}, 0, "coverage/points", 0, kMaxCount));
  std::array<Eigen::VectorXd, 6> params;
  std::array<Eigen::MatrixXd, 6> covs;
  std::array<double, 6> model_error{};
  const Eigen::Index p = b.NumFeatures();
  for (int c = 0; c < 6; ++c) {
    const std::string name = core::kCoefficientNames[c];
    const auto a = sane("parameters/" + name, f.Read("parameters/" + name));
    if (static_cast<Eigen::Index>(a.size()) != p)
      f.Fail(fmt::format("reading parameters/{} ({} values for {} basis functions)", name,
                         a.size(), p));
    params[c] = Eigen::Map<const Eigen::VectorXd>(a.data(), p);
    hsize_t rows = 0, cols = 0;
    const auto C = sane("covariance/" + name, f.Read("covariance/" + name, &rows, &cols));
    if (!C.empty() && (static_cast<Eigen::Index>(rows) != p || static_cast<Eigen::Index>(cols) != p))
      f.Fail(fmt::format("reading covariance/{} (not {} x {})", name, p, p));
    covs[c] = Eigen::Map<const Eigen::MatrixXd>(C.data(), C.empty() ? 0 : p, C.empty() ? 0 : p);
    const auto s = f.Read("statistics/" + name);
    // 5 values before the misfit counts (issue 15), 7 since.
    if (s.size() != 5 && s.size() != 7) f.Fail("reading statistics/" + name);
    CoefficientStats& st = r.stats[c];
    st.rms_residual = s[0], st.cv_rms = s[1], st.noise_sigma = s[2];
    const std::string where = "statistics/" + name;
    st.outliers = static_cast<std::size_t>(f.Whole(s, 3, where, 0, kMaxCount));
    st.model_error = s[4];
    if (s.size() == 7) {
      st.misfit_kept = static_cast<std::size_t>(f.Whole(s, 5, where, 0, kMaxCount));
      st.misfit_max = s[6];
    }
    model_error[c] = sane("statistics/" + name + " (model error)", {s[4]}).front();
  }
  const double mach = f.Scalar("mach");
  if (!(mach > 0.0 && mach <= 5.0))
    f.Fail(fmt::format("checking mach ({:.6g}: a Mach number in (0, 5] expected)", mach));
  hsize_t rows = 0, cols = 0;
  const auto out = f.Read("outliers", &rows, &cols);
  for (hsize_t i = 0; i < rows && cols == 4; ++i)
    r.outliers.push_back({static_cast<std::size_t>(f.Whole(out, 4 * i, "outliers", 0, kMaxCount)),
                          static_cast<int>(f.Whole(out, 4 * i + 1, "outliers", 0, 5)),
                          out[4 * i + 2], out[4 * i + 3]});
  try {
    r.model = std::make_shared<ExpansionInterference>(b, std::move(params), std::move(covs), box,
                                                      mach, model_error);
  } catch (const std::invalid_argument& e) {
    f.Fail(std::string("checking statistics (") + e.what() + ")");
  }
  r.parameters_per_coefficient = b.NumFeatures();
  r.regularisation = o.regularisation;
  if (f.Has("hyper/chosen")) {
    const auto ch = f.Read("hyper/chosen");
    if (ch.size() != 5) f.Fail("reading hyper/chosen (wrong size)");
    r.regularisation = ch[0];
    r.selection.done = ch[1] != 0;
    r.selection.score = ch[2];
    r.selection.candidates = static_cast<int>(f.Whole(ch, 3, "hyper/chosen", 0, kMaxInt));
    r.selection.seconds = ch[4];
  }
  r.model_form = ReadModelForm(f);
  r.termination = "read from " + path;
  file.grid_configuration = f.OptionalAttribute("grid_configuration");
  file.free_air = ReadFreeAir(f, path, &file.free_stream_options);
  try {
    file.free_stream = std::make_shared<flowfield::FreeStreamTable>(
        flowfield::FreeStreamTable::FromFreeAir(file.free_air, file.free_stream_options,
                                                path + " (free_air)"));
  } catch (const std::invalid_argument& e) {  // options the table refuses
    f.Fail(std::string("checking free_air/table_options (") + e.what() + ")");
  }
  return file;
}

core::Coefficients ModelErrorSigma(const ModelFile& file, const flowfield::StorePose& pose) {
  std::array<double, 6> s = file.fit.model->Sigma(pose).ToArray();
  if (!file.fit.model_form.empty()) {
    const std::array<double, 6> mf = file.fit.model_form.Sigma(PoseVectorOf(pose)).ToArray();
    for (std::size_t k = 0; k < 6; ++k) s[k] = std::max(s[k], mf[k]);
  }
  return core::Coefficients::FromArray(s);
}

core::Coefficients ModelErrorChangeSigma(const ModelFile& file, const flowfield::StorePose& from,
                                         const flowfield::StorePose& to) {
  const ModelFormError& mf = file.fit.model_form;
  const PoseVector a = PoseVectorOf(from), b = PoseVectorOf(to);
  double d2 = 0.0;
  for (std::size_t d = 0; d < 6; ++d) {
    const double length = mf.empty() ? (d < 3 ? 1.0 : 10.0) : mf.correlation_length[d];
    const double u = (b[d] - a[d]) / length;
    d2 += u * u;
  }
  const double rho = std::exp(-0.5 * d2);
  const std::array<double, 6> sa = ModelErrorSigma(file, from).ToArray(),
                              sb = ModelErrorSigma(file, to).ToArray();
  std::array<double, 6> out{};
  // Var(e_b - e_a) = s_a^2 + s_b^2 - 2 rho s_a s_b.
  for (std::size_t k = 0; k < 6; ++k)
    out[k] = std::sqrt(std::max(0.0, sa[k] * sa[k] + sb[k] * sb[k] - 2.0 * rho * sa[k] * sb[k]));
  return core::Coefficients::FromArray(out);
}

double GridExcursion(const ModelFile& file, const flowfield::StorePose& pose) {
  const ModelFormError& mf = file.fit.model_form;
  if (mf.empty()) return 0.0;
  const PoseBox& box = file.fit.model->coverage();
  const PoseVector q = PoseVectorOf(pose);
  double worst = 0.0;
  for (std::size_t d = 0; d < 6; ++d) {
    const double spacing = 2.0 * mf.resolution[d];
    if (spacing <= 0.0) continue;  // one station: the grid does not step along it
    const double beyond = std::max({0.0, box.min[d] - q[d], q[d] - box.max[d]});
    worst = std::max(worst, beyond / spacing);
  }
  return worst;
}

std::unique_ptr<flowfield::FlowFieldAeroSource> MakeFittedAeroSource(const ModelFile& file,
                                                                     std::string label) {
  return std::make_unique<flowfield::FlowFieldAeroSource>(file.free_stream, file.fit.model,
                                                          std::move(label));
}

}  // namespace storesep::fitting
