// ReadingScatter (fitting/extension.hpp) on captive records of the virtual
// tunnel (rig::RunCaptive in process): a noise-free record reads no
// scatter, a record with known balance scatter reads it (issue 15 point 5;
// docs/extension.md, "Uncertainty band").
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "storesep/core/deck.hpp"
#include "storesep/fitting/extension.hpp"
#include "storesep/rig/captive.hpp"
#include "storesep/rig/reduction.hpp"
#include "storesep/rig/setup.hpp"
#include "storesep/rig/transport.hpp"
#include "storesep/rig/virtual_tunnel.hpp"
#include "support/scratch_dir.hpp"

namespace storesep::fitting {
namespace {

const std::string kData = STORESEP_DATA_DIR;

class ReadingScatterTest : public storesep::testing::ScratchDirTest {
 protected:
  /// The sample store's captive run to 1 s on `vt` (in process), read back.
  core::TrajectoryRecord Captive(const rig::VirtualTunnelConfig& vt, const std::string& name) {
    const core::Deck deck = core::LoadDecks({kData + "/decks/finned_store_2000lb.toml"});
    rig::VirtualTunnel tunnel(vt);
    {
      const auto writer = core::MakeHdf5RecordWriter(Path(name));
      rig::RunCaptive(deck.config, deck.merged_toml, vt.setup,
                      std::make_unique<rig::RigClient>(rig::ConnectInProcess(&tunnel, 5.0, "sim:test")),
                      writer.get(), rig::CaptiveOptions{"sim:test", nullptr, {}});
    }
    return core::ReadTrajectoryRecord(Path(name));
  }
};

/// The balance scatter of `vt` as coefficient scatter: the net loads about
/// the cg (rig::BalanceReduction::NetLoads, linear in the gross loads) over
/// q A_m (l_m), at the tunnel's dynamic pressure `q_psf`.
std::array<double, 6> CoefficientScatter(const rig::VirtualTunnelConfig& vt, double q_psf) {
  const rig::BalanceReduction reduction(vt.setup);
  const std::array<double, 6> sigma = vt.scatter_sigma.ToArray();
  std::array<double, 6> var{};
  const core::Mat3 level = core::Mat3::Identity();  // tares cancel in the difference
  const rig::Loads6 zero{};
  const std::array<double, 6> c0 = reduction.Coefficients(zero, level, q_psf).ToArray();
  for (std::size_t i = 0; i < 6; ++i) {
    std::array<double, 6> unit{};
    unit[i] = 1.0;
    const std::array<double, 6> c =
        reduction.Coefficients(rig::Loads6::FromArray(unit), level, q_psf).ToArray();
    for (std::size_t k = 0; k < 6; ++k) var[k] += std::pow((c[k] - c0[k]) * sigma[i], 2);
  }
  for (double& v : var) v = std::sqrt(v);
  return var;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

TEST_F(ReadingScatterTest, ANoiseFreeCaptiveRecordReadsNoScatter) {
  const rig::VirtualTunnelConfig vt = rig::LoadVirtualTunnel(kData + "/rig/vt_ideal.toml");
  for (const double s : vt.scatter_sigma.ToArray()) ASSERT_EQ(s, 0.0);
  const core::TrajectoryRecord captive = Captive(vt, "ideal.h5");
  ASSERT_GT(captive.column("t_s").back(), 0.99);  // the whole second: stroke and pitch-up
  constexpr double kNoScatter = 1e-4;  // issue 15 point 5; the old estimate read CN 0.0084
  const std::array<double, 6> s = ReadingScatter(captive).ToArray();
  for (std::size_t c = 0; c < 6; ++c) {
    std::printf("    %s: noise-free record, estimated %.2e\n", core::kCoefficientNames[c], s[c]);
    EXPECT_LT(s[c], kNoScatter) << core::kCoefficientNames[c];
  }
}

// The ideal installation with the demo balance's scatter (data/rig/vt_demo.toml),
// three seeds, each record on its own: the estimate within 30 % of the
// injected scatter for every coefficient (issue 15 point 5). About 95
// fourth-order residuals a record, correlated (lag correlations -0.8, 0.4,
// -0.11, 0.01), and trimmed: a relative standard error of about 0.13 a
// record, so 30 % is about 2.3 of them (measured by hand over seeds 1-12:
// deviations -34 % .. +27 %, one of the 72 beyond 30 %).
TEST_F(ReadingScatterTest, ARecordWithKnownScatterReadsItWithin30Percent) {
  rig::VirtualTunnelConfig vt = rig::LoadVirtualTunnel(kData + "/rig/vt_ideal.toml");
  vt.scatter_sigma = rig::LoadVirtualTunnel(kData + "/rig/vt_demo.toml").scatter_sigma;
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    vt.seed = seed;
    const core::TrajectoryRecord captive = Captive(vt, "noisy.h5");
    const std::array<double, 6> truth =
        CoefficientScatter(vt, Median(captive.aux.at("rig").column("q_psf")));
    const std::array<double, 6> s = ReadingScatter(captive).ToArray();
    for (std::size_t c = 0; c < 6; ++c) {
      std::printf("    seed %d %s: injected %.5f, estimated %.5f (%+.0f %%)\n",
                  static_cast<int>(seed), core::kCoefficientNames[c], truth[c], s[c],
                  100.0 * (s[c] / truth[c] - 1.0));
      EXPECT_NEAR(s[c], truth[c], 0.3 * truth[c]) << core::kCoefficientNames[c] << " seed " << seed;
    }
  }
}

}  // namespace
}  // namespace storesep::fitting
