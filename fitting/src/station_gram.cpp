// Gram matrices from small per-station Grams (internal/station_gram.hpp).
#include "storesep/fitting/internal/station_gram.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace storesep::fitting::internal {

namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

std::vector<double> DepthsOf(const std::vector<flowfield::StorePose>& poses,
                             const std::vector<int>& rows) {
  std::vector<double> z;
  z.reserve(rows.size());
  for (int r : rows) z.push_back(poses[r].p_cg_P_ft.z());
  std::sort(z.begin(), z.end());
  z.erase(std::unique(z.begin(), z.end()), z.end());
  return z;
}

}  // namespace

bool StationGram::WorthIt(const std::vector<flowfield::StorePose>& poses,
                          const std::vector<int>& rows) {
  return !rows.empty() && DepthsOf(poses, rows).size() * 8 <= rows.size();
}

StationGram::StationGram(const ExpansionBasis& shape,
                         const std::vector<flowfield::StorePose>& poses, const Eigen::MatrixXd* Y,
                         const std::vector<int>& rows, const std::vector<double>& weights) {
  if (!weights.empty() && weights.size() != rows.size())
    throw std::logic_error("StationGram: one weight per row");
  z_ = DepthsOf(poses, rows);
  const int m = static_cast<int>(z_.size());
  const int nh = shape.NumPoseFactors();
  std::vector<std::vector<int>> at(m);  // indices into rows
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double z = poses[rows[i]].p_cg_P_ft.z();
    at[std::lower_bound(z_.begin(), z_.end(), z) - z_.begin()].push_back(static_cast<int>(i));
  }
  Q_.resize(m);
  R_.resize(m);
  for (int g = 0; g < m; ++g) {
    const std::size_t k = at[g].size();
    RowMatrix H(k, nh);
    Eigen::MatrixXd Yg(k, 6);
    for (std::size_t i = 0; i < k; ++i) {
      const int r = rows[at[g][i]];
      shape.PoseFactors(poses[r], H.row(i).data());
      const double w = weights.empty() ? 1.0 : weights[at[g][i]];
      if (w != 1.0) H.row(i) *= std::sqrt(w);
      if (Y != nullptr) {
        Yg.row(i) = Y->row(r);
        yy_ += Y->row(r).transpose().cwiseAbs2();
      }
    }
    Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(nh, nh);
    Q.selfadjointView<Eigen::Lower>().rankUpdate(H.transpose());
    Q_[g] = Q.selfadjointView<Eigen::Lower>();
    if (Y != nullptr) R_[g] = H.transpose() * Yg;
  }
}

void StationGram::AddTo(const ExpansionBasis& basis, const std::vector<int>& columns,
                        Eigen::MatrixXd* G, Eigen::MatrixXd* B) const {
  const int pm = basis.NumFeatures();
  std::vector<int> cols = columns;
  if (cols.empty()) {
    cols.resize(pm);
    std::iota(cols.begin(), cols.end(), 0);
  }
  const int p = static_cast<int>(cols.size());
  const std::vector<int> u_all = basis.PoseFactorIndex();
  std::vector<int> u(p);
  for (int a = 0; a < p; ++a) u[a] = u_all[cols[a]];
  std::vector<double> s_all(pm);
  Eigen::VectorXd s(p);
  for (std::size_t g = 0; g < z_.size(); ++g) {
    basis.ZFactors(z_[g], s_all.data());
    for (int a = 0; a < p; ++a) s[a] = s_all[cols[a]];
    const Eigen::MatrixXd& Q = Q_[g];
    // G(a, b) += s_a s_b Q(u_a, u_b).
    for (int b = 0; b < p; ++b) {
      const double sb = s[b];
      const double* q = Q.col(u[b]).data();
      double* out = G->col(b).data();
      for (int a = 0; a < p; ++a) out[a] += s[a] * sb * q[u[a]];
    }
    if (B != nullptr && R_[g].size() != 0)
      for (int a = 0; a < p; ++a) B->row(a) += s[a] * R_[g].row(u[a]);
  }
}

}  // namespace storesep::fitting::internal
