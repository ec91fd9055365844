// The shared pieces of the --json summaries (core/summary_json.hpp).
#include "storesep/core/summary_json.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include <nlohmann/json.hpp>

namespace {

using storesep::core::Column;
using storesep::core::kColumns;
using storesep::core::kNumRequiredCsvColumns;

TEST(SummaryJson, APointHasItsCsvColumnsByNameAndNullWhereAValueIsNotFinite) {
  storesep::core::TrajectoryPoint p;
  for (std::size_t i = 0; i < p.values.size(); ++i) p.values[i] = 0.1 * static_cast<double>(i) - 1.0;
  p[Column::kX] = std::numeric_limits<double>::quiet_NaN();
  p[Column::kCn] = -std::numeric_limits<double>::infinity();
  const std::string text = storesep::core::JsonText(storesep::core::PointJson(p));
  const nlohmann::json j = nlohmann::json::parse(text);  // valid JSON: no nan, no inf
  ASSERT_EQ(j.size(), kNumRequiredCsvColumns);
  for (std::size_t i = 0; i < kNumRequiredCsvColumns; ++i) {
    const std::string name(kColumns[i].name);
    if (i == static_cast<std::size_t>(Column::kX) || i == static_cast<std::size_t>(Column::kCn)) {
      EXPECT_TRUE(j.at(name).is_null()) << name;
    } else {
      EXPECT_EQ(j.at(name).get<double>(), p.values[i]) << name;  // read back to the same bits
    }
  }
}

TEST(SummaryJson, ATerminationHasItsKindNameReasonAndTime) {
  const storesep::core::Termination t{storesep::core::TerminationKind::kMissDistance,
                                      "miss distance 1.5 ft \xff", 0.25};
  const nlohmann::json j = nlohmann::json::parse(
      storesep::core::JsonText(storesep::core::TerminationJson(t)));
  EXPECT_EQ(j.at("kind"), "miss_distance");
  EXPECT_EQ(j.at("reason"), "miss distance 1.5 ft \xef\xbf\xbd");  // invalid UTF-8 as U+FFFD
  EXPECT_EQ(j.at("t_s"), 0.25);
}

}  // namespace
