#include "storesep/core/atmosphere.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <stdexcept>

namespace storesep::core {
namespace {

// Expectations are published U.S. Standard Atmosphere table values (English
// units), independent of the App. A curve fit; the fit reproduces them to a
// few tenths of a percent, the tolerance used here.
constexpr double kFitTolerance = 0.003;  // relative

TEST(AtmosphereTest, SeaLevel) {
  const FreeStream fs = StandardAtmosphere(0.0, 1.0);
  EXPECT_DOUBLE_EQ(fs.T_R, 518.67);
  EXPECT_DOUBLE_EQ(fs.p_psf, 2116.216);
  EXPECT_NEAR(fs.rho_slugft3, 0.0023769, 0.0023769 * kFitTolerance);
  EXPECT_NEAR(fs.U_fps, 1116.45, 1116.45 * kFitTolerance);  // speed of sound at M = 1
}

TEST(AtmosphereTest, TwentySixThousandFeet) {
  const FreeStream fs = StandardAtmosphere(26000.0, 0.95);
  EXPECT_NEAR(fs.T_R, 425.9, 425.9 * kFitTolerance);
  EXPECT_NEAR(fs.p_psf, 753.5, 753.5 * kFitTolerance);
  EXPECT_NEAR(fs.rho_slugft3, 0.0010307, 0.0010307 * kFitTolerance);
  EXPECT_NEAR(fs.U_fps, 0.95 * 1011.6, 0.95 * 1011.6 * kFitTolerance);
  // Dynamic pressure identity: q = 0.7 p M^2 for a perfect gas with gamma = 1.4.
  EXPECT_NEAR(fs.q_psf, 0.7 * fs.p_psf * 0.95 * 0.95, 1e-9 * fs.q_psf);
}

TEST(AtmosphereTest, Stratosphere) {
  const FreeStream fs = StandardAtmosphere(50000.0, 1.5);
  EXPECT_DOUBLE_EQ(fs.T_R, 389.97);
  EXPECT_NEAR(fs.p_psf, 243.6, 243.6 * kFitTolerance);
}

TEST(AtmosphereTest, RejectsAltitudeOutsideTheFit) {
  EXPECT_THAT([] { StandardAtmosphere(70000.0, 0.9); },
              ::testing::ThrowsMessage<std::invalid_argument>(::testing::HasSubstr("65800")));
  EXPECT_THROW(StandardAtmosphere(-10.0, 0.9), std::invalid_argument);
  EXPECT_THROW(StandardAtmosphere(1000.0, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace storesep::core
