#include "storesep/fitting/model_file.hpp"

#include <fmt/format.h>
#include <hdf5.h>

#include <cstring>
#include <stdexcept>
#include <vector>

namespace storesep::fitting {
namespace {

constexpr const char* kFormat = "storesep-model";
constexpr const char* kFamily = "direct-expansion";

class File {
 public:
  File(hid_t id, std::string path) : id_(id), path_(std::move(path)) {
    if (id_ < 0) Fail("open");
  }
  ~File() {
    if (id_ >= 0) H5Fclose(id_);
  }
  /// HDF5's own error printing off while the file is open (errors are
  /// reported by the exceptions here).
  static void Quiet(bool on) {
    static H5E_auto2_t saved = nullptr;
    static void* data = nullptr;
    if (on) {
      H5Eget_auto2(H5E_DEFAULT, &saved, &data);
      H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    } else {
      H5Eset_auto2(H5E_DEFAULT, saved, data);
    }
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  [[noreturn]] void Fail(const std::string& what) const {
    throw std::runtime_error(fmt::format("model file '{}': {} failed", path_, what));
  }

  void Write(const std::string& name, const double* data, hsize_t rows, hsize_t cols = 0) {
    const hsize_t dims[2] = {rows, cols};
    const hid_t space = H5Screate_simple(cols == 0 ? 1 : 2, dims, nullptr);
    const hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
    H5Pset_create_intermediate_group(lcpl, 1);
    const hid_t ds =
        H5Dcreate2(id_, name.c_str(), H5T_IEEE_F64LE, space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
    H5Pclose(lcpl);
    H5Sclose(space);
    if (ds < 0) Fail("creating " + name);
    const bool ok = rows * (cols == 0 ? 1 : cols) == 0 ||
                    H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0;
    H5Dclose(ds);
    if (!ok) Fail("writing " + name);
  }
  void Write(const std::string& name, const std::vector<double>& v) {
    Write(name, v.data(), v.size());
  }
  void Scalar(const std::string& name, double v) { Write(name, &v, 1); }

  std::vector<double> Read(const std::string& name, hsize_t* rows = nullptr,
                           hsize_t* cols = nullptr) const {
    if (H5Lexists(id_, name.c_str(), H5P_DEFAULT) <= 0) Fail("finding dataset " + name);
    const hid_t ds = H5Dopen2(id_, name.c_str(), H5P_DEFAULT);
    if (ds < 0) Fail("opening " + name);
    const hid_t space = H5Dget_space(ds);
    hsize_t dims[2] = {0, 0};
    const int rank = H5Sget_simple_extent_dims(space, dims, nullptr);
    H5Sclose(space);
    const hsize_t n = rank == 2 ? dims[0] * dims[1] : dims[0];
    std::vector<double> v(n);
    const bool ok = n == 0 || H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                      v.data()) >= 0;
    H5Dclose(ds);
    if (!ok || rank < 1) Fail("reading " + name);
    if (rows) *rows = dims[0];
    if (cols) *cols = rank == 2 ? dims[1] : 0;
    return v;
  }
  double Scalar(const std::string& name) const {
    const auto v = Read(name);
    if (v.size() != 1) Fail("reading scalar " + name);
    return v[0];
  }

  void Attribute(const char* name, const std::string& value) {
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, value.size() + 1);
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(id_, name, type, space, H5P_DEFAULT, H5P_DEFAULT);
    const bool ok = a >= 0 && H5Awrite(a, type, value.c_str()) >= 0;
    if (a >= 0) H5Aclose(a);
    H5Sclose(space);
    H5Tclose(type);
    if (!ok) Fail(std::string("writing attribute ") + name);
  }
  std::string Attribute(const char* name) const {
    if (H5Aexists(id_, name) <= 0) Fail(std::string("finding attribute ") + name);
    const hid_t a = H5Aopen(id_, name, H5P_DEFAULT);
    const hid_t type = H5Aget_type(a);
    const std::size_t size = H5Tget_size(type);
    std::string s(size, '\0');
    const hid_t mem = H5Tcopy(H5T_C_S1);
    H5Tset_size(mem, size);
    const bool ok = H5Aread(a, mem, s.data()) >= 0;
    H5Tclose(mem);
    H5Tclose(type);
    H5Aclose(a);
    if (!ok) Fail(std::string("reading attribute ") + name);
    s.resize(std::strlen(s.c_str()));
    return s;
  }

 private:
  hid_t id_;
  std::string path_;
};

}  // namespace

void WriteModelHdf5(const FitResult& r, const FitOptions& o, const std::string& path) {
  if (!r.model) throw std::invalid_argument("WriteModelHdf5: the result holds no model");
  File f(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), path);
  f.Attribute("format", kFormat);
  f.Attribute("format_version", "1");
  f.Attribute("family", kFamily);
  f.Attribute("description", r.model->Describe());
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
  f.Write("hyper/options",
          {o.decay_length_ft, o.decay_ratio, double(o.z_terms), double(o.max_xy_terms),
           double(o.quadratic_attitude), double(o.z_bumps), o.regularisation,
           double(static_cast<int>(o.loss)), o.huber_delta, o.outlier_threshold_sigma,
           double(o.cv_folds), double(o.cv_seed), double(o.compute_covariance),
           double(o.max_iterations)});
  f.Write("coverage/min", std::vector<double>(m.coverage().min.begin(), m.coverage().min.end()));
  f.Write("coverage/max", std::vector<double>(m.coverage().max.begin(), m.coverage().max.end()));
  f.Scalar("coverage/points", double(r.points));
  for (int c = 0; c < 6; ++c) {
    const std::string name = core::kCoefficientNames[c];
    f.Write("parameters/" + name, m.parameters()[c].data(), m.parameters()[c].size());
    const Eigen::MatrixXd& C = m.covariance()[c];  // symmetric: storage order is immaterial
    f.Write("covariance/" + name, C.data(), C.rows(), C.cols());
    const auto& s = r.stats[c];
    f.Write("statistics/" + name, {s.rms_residual, s.cv_rms, s.noise_sigma, double(s.outliers)});
  }
  std::vector<double> out;
  for (const auto& x : r.outliers)
    out.insert(out.end(), {double(x.row), double(x.coefficient), x.residual, x.residual_sigmas});
  f.Write("outliers", out.data(), r.outliers.size(), 4);
}

FitResult ReadModelHdf5(const std::string& path, FitOptions* options) {
  struct QuietGuard {
    QuietGuard() { File::Quiet(true); }
    ~QuietGuard() { File::Quiet(false); }
  } quiet;
  File f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), path);
  if (f.Attribute("format") != kFormat)
    f.Fail("checking format (not \"storesep-model\")");
  if (f.Attribute("family") != kFamily) f.Fail("checking family (not \"direct-expansion\")");
  ExpansionBasis b;
  auto lat = f.Read("basis/lateral");
  auto z = f.Read("basis/z");
  auto att = f.Read("basis/attitude");
  if (lat.size() != 6 || z.size() != 4 || att.size() != 7) f.Fail("reading basis (wrong sizes)");
  b.x_centre_ft = lat[0], b.x_scale_ft = lat[1], b.x_terms = int(lat[2]);
  b.y_centre_ft = lat[3], b.y_scale_ft = lat[4], b.y_terms = int(lat[5]);
  b.z_origin_ft = z[0], b.decay_length_ft = z[1], b.decay_ratio = z[2], b.z_terms = int(z[3]);
  for (int d = 0; d < 3; ++d) {
    b.attitude_swept[d] = att[d] != 0.0;
    b.attitude_scale_rad[d] = att[3 + d];
  }
  b.quadratic_attitude = att[6] != 0.0;
  b.bump_centres_ft = f.Read("basis/bump_centres_ft");
  b.bump_widths_ft = f.Read("basis/bump_widths_ft");
  if (options) {
    const auto h = f.Read("hyper/options");
    if (h.size() != 14) f.Fail("reading hyper/options (wrong size)");
    options->decay_length_ft = h[0], options->decay_ratio = h[1], options->z_terms = int(h[2]);
    options->max_xy_terms = int(h[3]), options->quadratic_attitude = h[4] != 0,
    options->z_bumps = h[5] != 0, options->regularisation = h[6];
    options->loss = static_cast<Loss>(int(h[7])), options->huber_delta = h[8];
    options->outlier_threshold_sigma = h[9], options->cv_folds = int(h[10]);
    options->cv_seed = static_cast<std::uint64_t>(h[11]);
    options->compute_covariance = h[12] != 0, options->max_iterations = int(h[13]);
  }
  PoseBox box;
  const auto mn = f.Read("coverage/min"), mx = f.Read("coverage/max");
  if (mn.size() != 6 || mx.size() != 6) f.Fail("reading coverage (wrong sizes)");
  for (int d = 0; d < 6; ++d) box.min[d] = mn[d], box.max[d] = mx[d];
  FitResult r;
  r.points = static_cast<std::size_t>(f.Scalar("coverage/points"));
  std::array<Eigen::VectorXd, 6> params;
  std::array<Eigen::MatrixXd, 6> covs;
  for (int c = 0; c < 6; ++c) {
    const std::string name = core::kCoefficientNames[c];
    const auto p = f.Read("parameters/" + name);
    params[c] = Eigen::Map<const Eigen::VectorXd>(p.data(), p.size());
    hsize_t rows = 0, cols = 0;
    const auto C = f.Read("covariance/" + name, &rows, &cols);
    covs[c] = Eigen::Map<const Eigen::MatrixXd>(C.data(), rows, cols == 0 ? 0 : cols);
    const auto s = f.Read("statistics/" + name);
    if (s.size() != 4) f.Fail("reading statistics/" + name);
    r.stats[c] = {s[0], s[1], s[2], static_cast<std::size_t>(s[3])};
  }
  hsize_t rows = 0, cols = 0;
  const auto out = f.Read("outliers", &rows, &cols);
  for (hsize_t i = 0; i < rows && cols == 4; ++i)
    r.outliers.push_back({static_cast<std::size_t>(out[4 * i]), int(out[4 * i + 1]),
                          out[4 * i + 2], out[4 * i + 3]});
  r.model = std::make_shared<ExpansionInterference>(b, std::move(params), std::move(covs), box,
                                                    f.Scalar("mach"));
  r.parameters_per_coefficient = b.NumFeatures();
  r.termination = "read from " + path;
  return r;
}

}  // namespace storesep::fitting
