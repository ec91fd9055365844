#pragma once
// Gram matrices of the expansion basis over many grid points from small
// Grams per z station (docs/fitting.md, "Fit time"). Not API: fit.cpp,
// ridge_cv.cpp, model_form_error.cpp and the tests use it.
//
// A feature is f_m = s_m(z) h_{u_m}(pose) (ExpansionBasis::ZFactors,
// PoseFactors), so over the points of one z station
//     sum_i f_a f_b = s_a s_b Q(u_a, u_b),  Q = sum_i h_i h_i',
// with Q about 100 x 100 where the basis has several hundred functions, and
// Q does not depend on the decay length or origin. A grid's points share a
// few z stations; a rig grid's scattered depths do not (then each point is
// its own station and nothing is gained: `worth_it` says so).
#include <vector>

#include <Eigen/Core>

#include "storesep/fitting/expansion_model.hpp"

namespace storesep::fitting::internal {

class StationGram {
 public:
  /// The small Grams of `shape`'s pose factors over `rows` of (poses, Y),
  /// grouped by exact z (Y may be null: no right-hand sides), each row's
  /// outer product weighted by `weights[i]` (empty: 1).
  StationGram(const ExpansionBasis& shape, const std::vector<flowfield::StorePose>& poses,
              const Eigen::MatrixXd* Y, const std::vector<int>& rows,
              const std::vector<double>& weights = {});

  /// True if the rows share few depths (at most one station per 8 rows).
  static bool WorthIt(const std::vector<flowfield::StorePose>& poses,
                      const std::vector<int>& rows);

  /// G += sum over rows of w f f' (both triangles) and B += sum f y' for
  /// `basis` (equal to the shape but for its decay length and origin)
  /// restricted to `columns` (empty: all). B may be null.
  void AddTo(const ExpansionBasis& basis, const std::vector<int>& columns, Eigen::MatrixXd* G,
             Eigen::MatrixXd* B) const;

  /// sum over the rows of y'y per coefficient.
  const Eigen::VectorXd& yy() const { return yy_; }
  bool empty() const { return z_.empty(); }

 private:
  std::vector<double> z_;           // the stations' z, ft
  std::vector<Eigen::MatrixXd> Q_;  // per station, nh x nh (both triangles)
  std::vector<Eigen::MatrixXd> R_;  // per station, nh x 6
  Eigen::VectorXd yy_ = Eigen::VectorXd::Zero(6);
};

}  // namespace storesep::fitting::internal
