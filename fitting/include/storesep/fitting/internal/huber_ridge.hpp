#pragma once
// The robust ridge fit of one coefficient in closed form: Newton's method on
// the Huber function's active set, on a Gram matrix shared by the six
// coefficients and the cross-validation folds (docs/fitting.md, "The fit").
// Not API: fit.cpp, model_form_error.cpp and the tests use it.
//
// The objective is what the Ceres problem of fit.cpp minimised (PointCost
// under ceres::HuberLoss(delta) on r = e / s, plus RegularisationCost),
// times s^2:
//
//     Phi(a) = sum_{r in rows} h(y_r - f_r a) + 1/2 a' diag(ridge) a,
//     h(e) = e^2 / 2 for |e| <= t,  t |e| - t^2 / 2 beyond,  t = delta s.
//
// Phi is convex and piecewise quadratic: on the piece where the rows inside
// the threshold (and the signs of those beyond) are fixed, its Hessian is
// the Gram of the inside rows plus diag(ridge), so a Newton step lands on
// that piece's minimum, and when the step stays on its piece it is Phi's
// minimum (to round-off). The Hessian changes between steps only by the
// rows that crossed the threshold: a rank update of those rows.
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace storesep::fitting::internal {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// A Gram matrix of some rows of a design matrix F, and which rows it holds.
struct RowGram {
  /// sum over the rows held of f_r f_r' (p x p); the lower triangle only
  /// (the upper is not kept up to date).
  Eigen::MatrixXd lower;
  std::vector<char> held;  ///< per row of F: 1 if f_r f_r' is in `lower`
};

/// lower += sum_{i} weight_i f_{rows_i} f_{rows_i}' (lower triangle; a
/// negative weight takes rows out), by a blocked rank update. `weights`
/// empty: every weight is `sign`.
void AddRows(const RowMatrix& F, const std::vector<int>& rows, double sign,
             Eigen::MatrixXd* lower, const std::vector<double>& weights = {});

/// How the solves below add rows to a Gram: AddRows on F, or something
/// faster that gives the same sums (fit.cpp: the basis's station Grams,
/// internal/station_gram.hpp). Same contract as AddRows with weights >= 0
/// (each row counts sign x weight); may write the upper triangle too.
using GramUpdate = std::function<void(const std::vector<int>& rows, double sign,
                                      Eigen::MatrixXd* lower, const std::vector<double>& weights)>;

/// The Gram of `rows` of F (lower triangle), by `update` (null: AddRows).
RowGram GramOf(const RowMatrix& F, const std::vector<int>& rows,
               const GramUpdate* update = nullptr);

/// Changes `gram` to hold exactly the rows with want[r] != 0.
void MakeHold(const RowMatrix& F, const std::vector<char>& want, RowGram* gram,
              const GramUpdate* update = nullptr);

struct HuberRidgeFit {
  Eigen::VectorXd a;
  /// The Gram of the rows inside the threshold at `a` (the Hessian less
  /// diag(ridge)); a good start for a fit of nearby rows.
  RowGram inside;
  int iterations = 0;  ///< Newton steps taken
  bool converged = false;
  std::string report;  ///< one line, like Ceres's BriefReport
};

/// Minimises Phi (above) over the parameters a, from `start`. `threshold` t
/// in data units (> 0; infinity: ridge least squares, one step). `gram`:
/// any Gram of rows of F (the solver adds and takes out rows to reach the
/// inside set: cheapest when it is close, e.g. the Gram of `rows`, or
/// another fit's `inside`). Stops when a full step leaves the piece
/// unchanged, when Phi no longer decreases (round-off), or after
/// `max_iterations` steps. A tiny relative jitter keeps a rank-deficient
/// Hessian (ridge 0, few inside rows) factorable.
HuberRidgeFit FitHuberRidge(const RowMatrix& F, const Eigen::VectorXd& y,
                            const std::vector<int>& rows, const Eigen::VectorXd& ridge,
                            double threshold, Eigen::VectorXd start, RowGram gram,
                            int max_iterations, const GramUpdate* update = nullptr);

/// The covariance factor the Ceres problem's Jacobian gave at a Huber
/// solution (ceres::Covariance of the corrected residuals: rows beyond the
/// threshold weighted by t / |e|): (sum_r w_r f_r f_r' + diag(ridge))^-1,
/// rows of `fit.inside` at weight 1 plus the other `rows` at t / |e_r|. A
/// pseudo-inverse (eigenvalues below 1e-14 of the largest dropped, as
/// Ceres's DENSE_SVD) if the matrix is not positive definite.
Eigen::MatrixXd HuberInverseHessian(const RowMatrix& F, const Eigen::VectorXd& y,
                                    const std::vector<int>& rows, const Eigen::VectorXd& ridge,
                                    double threshold, const HuberRidgeFit& fit,
                                    const GramUpdate* update = nullptr);

}  // namespace storesep::fitting::internal
