#pragma once
// Test helpers in the manner of Drake's CompareMatrices: readable failures.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <sstream>

namespace storesep::testing {

/// Round-off scale for O(1) quantities built from a few dozen operations.
inline constexpr double kRoundoff = 64 * std::numeric_limits<double>::epsilon();

template <typename A, typename B>
::testing::AssertionResult CompareMatrices(const Eigen::MatrixBase<A>& a,
                                           const Eigen::MatrixBase<B>& b, double tolerance) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) {
    return ::testing::AssertionFailure() << "size mismatch";
  }
  const double err = (a - b).cwiseAbs().maxCoeff();
  if (err <= tolerance) return ::testing::AssertionSuccess();
  std::ostringstream os;
  os << "max |a - b| = " << err << " > tolerance " << tolerance << "\na =\n"
     << a << "\nb =\n"
     << b;
  return ::testing::AssertionFailure() << os.str();
}

}  // namespace storesep::testing
