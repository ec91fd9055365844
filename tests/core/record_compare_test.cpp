#include "storesep/core/record_compare.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/compare.hpp"

namespace storesep::core {
namespace {

using storesep::testing::kRoundoff;

/// A record of n points at t = t0 + k dt with every kColumns column. Values
/// are multiples of 1/64 (exact in binary), so that a perturbation by a
/// multiple of 1/64 gives an exactly known deviation.
TrajectoryRecord MakeRecord(std::size_t n, double t0_s = 0.0, double dt_s = 0.015625) {
  TrajectoryRecord record;
  record.header.title = "synthetic comparison record";
  record.header.build_version = "0.1.0+test";
  record.header.aero_source = "closed-form test field";
  record.finished = true;
  record.termination = {TerminationKind::kEndTime, "end time (1.0 s) reached", t0_s};
  for (std::size_t c = 0; c < kNumColumns; ++c) {
    const std::string name(kColumns[c].name);
    record.column_names.push_back(name);
    record.units[name] = std::string(kColumns[c].unit);
    std::vector<double> values(n);
    for (std::size_t k = 0; k < n; ++k) {
      values[k] =
          static_cast<double>((static_cast<long>(k) * 7 + static_cast<long>(c) * 13) % 97 - 48) /
          64.0;
    }
    record.columns[name] = std::move(values);
  }
  std::vector<double>& t = record.columns["t_s"];
  for (std::size_t k = 0; k < n; ++k) t[k] = t0_s + dt_s * static_cast<double>(k);
  record.sources.assign(n, "model");
  return record;
}

const ColumnDeviation& Find(const RecordComparison& comparison, const std::string& column) {
  for (const ColumnDeviation& dev : comparison.columns) {
    if (dev.column == column) return dev;
  }
  throw std::out_of_range("comparison has no column " + column);
}

#define EXPECT_THROW_MESSAGE(statement, exception, substring)                             \
  do {                                                                                    \
    try {                                                                                 \
      statement;                                                                          \
      ADD_FAILURE() << "expected " #exception " from " #statement;                        \
    } catch (const exception& e) {                                                        \
      EXPECT_NE(std::string(e.what()).find(substring), std::string::npos)                 \
          << "message \"" << e.what() << "\" does not contain \"" << (substring) << "\""; \
    }                                                                                     \
  } while (false)

TEST(RecordCompareTest, RecordAgainstItselfHasZeroDeviation) {
  const TrajectoryRecord a = MakeRecord(40);
  const RecordComparison comparison = CompareRecords(a, a);
  EXPECT_EQ(comparison.common_points, 40u);
  EXPECT_FALSE(comparison.interpolated);
  EXPECT_EQ(comparison.t_first_s, 0.0);
  EXPECT_EQ(comparison.t_last_s, a.column("t_s").back());
  EXPECT_EQ(comparison.columns.size(), kNumColumns - 1);  // every column but t_s
  for (const ColumnDeviation& dev : comparison.columns) {
    EXPECT_EQ(dev.max_abs, 0.0) << dev.column;
    EXPECT_EQ(dev.final_abs, 0.0) << dev.column;
    EXPECT_EQ(dev.rms, 0.0) << dev.column;
  }
  EXPECT_EQ(Find(comparison, "theta_deg").unit, "deg");
  EXPECT_TRUE(comparison.only_in_a.empty());
  EXPECT_TRUE(comparison.only_in_b.empty());
}

TEST(RecordCompareTest, PerturbationIsFoundExactlyAtItsTime) {
  constexpr std::size_t kPoints = 40, kPerturbed = 17;
  constexpr double kPerturbation_deg = 0.375;  // exact in binary, as are the values
  const TrajectoryRecord a = MakeRecord(kPoints);
  TrajectoryRecord b = a;
  b.columns["theta_deg"][kPerturbed] += kPerturbation_deg;
  b.columns["z_ft"][kPoints - 1] -= 0.5;

  const RecordComparison comparison = CompareRecords(a, b);
  const ColumnDeviation& theta = Find(comparison, "theta_deg");
  EXPECT_EQ(theta.max_abs, kPerturbation_deg);
  EXPECT_EQ(theta.t_at_max_s, a.column("t_s")[kPerturbed]);
  EXPECT_EQ(theta.final_abs, 0.0);
  EXPECT_NEAR(theta.rms, kPerturbation_deg / std::sqrt(static_cast<double>(kPoints)),
              kRoundoff * kPerturbation_deg);

  const ColumnDeviation& z = Find(comparison, "z_ft");
  EXPECT_EQ(z.max_abs, 0.5);
  EXPECT_EQ(z.final_abs, 0.5);
  EXPECT_EQ(z.t_at_max_s, a.column("t_s").back());

  for (const ColumnDeviation& dev : comparison.columns) {
    if (dev.column != "theta_deg" && dev.column != "z_ft") {
      EXPECT_EQ(dev.max_abs, 0.0) << dev.column;
    }
  }
}

TEST(RecordCompareTest, TimesMatchWithinTheTolerance) {
  const TrajectoryRecord a = MakeRecord(20);
  TrajectoryRecord b = a;
  for (double& t : b.columns["t_s"]) t += 1e-12;  // well inside the default 1e-9 s
  const RecordComparison comparison = CompareRecords(a, b);
  EXPECT_EQ(comparison.common_points, 20u);
  EXPECT_FALSE(comparison.interpolated);
  EXPECT_EQ(Find(comparison, "x_ft").max_abs, 0.0);
}

TEST(RecordCompareTest, OnlyCommonTimesAreCompared) {
  // b has every other point of a plus points after a ends.
  const TrajectoryRecord a = MakeRecord(20);
  const TrajectoryRecord full = MakeRecord(30);
  TrajectoryRecord b = full;
  for (auto& [name, values] : b.columns) {
    std::vector<double> kept;
    for (std::size_t k = 0; k < values.size(); k += 2) kept.push_back(values[k]);
    values = kept;
  }
  b.sources.assign(15, "rig");
  const RecordComparison comparison = CompareRecords(a, b);
  EXPECT_EQ(comparison.common_points, 10u);  // points 0, 2, ..., 18 of a
  EXPECT_EQ(comparison.t_first_s, 0.0);
  EXPECT_EQ(comparison.t_last_s, a.column("t_s")[18]);
  for (const ColumnDeviation& dev : comparison.columns) EXPECT_EQ(dev.max_abs, 0.0) << dev.column;
}

TEST(RecordCompareTest, NoCommonTimesInterpolatesBLinearly) {
  // b sampled half a step off a's times; a column linear in time must then
  // agree to round-off, and a's points outside b's range are left out.
  constexpr double kDt_s = 0.01;
  TrajectoryRecord a = MakeRecord(21, 0.0, kDt_s);
  TrajectoryRecord b = MakeRecord(20, 0.5 * kDt_s, kDt_s);
  for (TrajectoryRecord* r : {&a, &b}) {
    const std::vector<double>& t = r->columns["t_s"];
    std::vector<double>& x = r->columns["x_ft"];
    for (std::size_t k = 0; k < t.size(); ++k) x[k] = 3.0 - 250.0 * t[k];
  }
  const RecordComparison comparison = CompareRecords(a, b);
  EXPECT_TRUE(comparison.interpolated);
  EXPECT_EQ(comparison.common_points, 19u);  // a's t = 0.01 .. 0.19 lie inside b's range
  EXPECT_NEAR(comparison.t_first_s, 0.01, kRoundoff);
  EXPECT_NEAR(comparison.t_last_s, 0.19, kRoundoff);
  // |x| <= 50 ft: round-off of a few operations on values of that size.
  EXPECT_LE(Find(comparison, "x_ft").max_abs, 50.0 * kRoundoff);
  EXPECT_NE(FormatComparisonTable(comparison).find("interpolated"), std::string::npos);
  EXPECT_NE(ComparisonJson(comparison).find("\"interpolated\":true"), std::string::npos);
}

TEST(RecordCompareTest, DisjointRecordsAreRefused) {
  const TrajectoryRecord a = MakeRecord(10, 0.0, 0.01);
  const TrajectoryRecord b = MakeRecord(10, 5.0, 0.01);
  EXPECT_THROW_MESSAGE(CompareRecords(a, b), std::invalid_argument, "do not overlap");
  EXPECT_THROW_MESSAGE(CompareRecords(a, MakeRecord(0)), std::invalid_argument,
                       "record b has no points");
}

TEST(RecordCompareTest, DifferentUnitsAreRefused) {
  const TrajectoryRecord a = MakeRecord(5);
  TrajectoryRecord b = a;
  b.units["x_ft"] = "in";
  EXPECT_THROW_MESSAGE(CompareRecords(a, b), std::invalid_argument, "x_ft");
}

TEST(RecordCompareTest, NonFiniteValuesShowAsInfiniteDeviation) {
  const TrajectoryRecord a = MakeRecord(8);
  TrajectoryRecord b = a;
  TrajectoryRecord both = a;
  b.columns["q_degps"][5] = std::numeric_limits<double>::quiet_NaN();
  both.columns["q_degps"][5] = std::numeric_limits<double>::quiet_NaN();
  const RecordComparison comparison = CompareRecords(a, b);
  const ColumnDeviation& dev = Find(comparison, "q_degps");
  EXPECT_EQ(dev.max_abs, std::numeric_limits<double>::infinity());
  EXPECT_EQ(dev.t_at_max_s, a.column("t_s")[5]);
  EXPECT_EQ(Find(CompareRecords(both, both), "q_degps").max_abs, 0.0);
  EXPECT_NE(ComparisonJson(comparison).find("\"max_abs\":null"), std::string::npos);
}

TEST(RecordCompareTest, ColumnsInOnlyOneRecordAreListed) {
  const TrajectoryRecord a = MakeRecord(5);
  TrajectoryRecord b = a;
  b.columns.erase("lanyard_ft");
  b.columns["extra_ft"] = std::vector<double>(5, 1.0);
  b.column_names.push_back("extra_ft");
  const RecordComparison comparison = CompareRecords(a, b);
  EXPECT_EQ(comparison.only_in_a, std::vector<std::string>{"lanyard_ft"});
  EXPECT_EQ(comparison.only_in_b, std::vector<std::string>{"extra_ft"});
  EXPECT_EQ(comparison.columns.size(), kNumColumns - 2);
  EXPECT_NE(FormatComparisonTable(comparison).find("only in a: lanyard_ft"), std::string::npos);
}

TEST(RecordCompareTest, TableAndJsonCarryTheNumbers) {
  const TrajectoryRecord a = MakeRecord(10);
  TrajectoryRecord b = a;
  b.columns["Cm"][3] += 0.25;
  const RecordComparison comparison = CompareRecords(a, b);

  const std::string table = FormatComparisonTable(comparison);
  EXPECT_NE(table.find("compared 10 points"), std::string::npos) << table;
  EXPECT_NE(table.find("max |a-b|"), std::string::npos) << table;
  // One header line, one column-title line, one row per column.
  EXPECT_EQ(std::count(table.begin(), table.end(), '\n'),
            static_cast<long>(2 + comparison.columns.size()));

  const nlohmann::json json = nlohmann::json::parse(ComparisonJson(comparison));
  EXPECT_EQ(json["common_points"], 10);
  EXPECT_EQ(json["interpolated"], false);
  const auto& columns = json["columns"];
  const auto cm = std::find_if(columns.begin(), columns.end(),
                               [](const nlohmann::json& c) { return c["column"] == "Cm"; });
  ASSERT_NE(cm, columns.end()) << json;
  EXPECT_EQ((*cm)["unit"], "1");
  EXPECT_EQ((*cm)["max_abs"].get<double>(), 0.25);
  EXPECT_EQ((*cm)["t_at_max_s"].get<double>(), a.column("t_s")[3]);
  EXPECT_EQ((*cm)["final_abs"].get<double>(), 0.0);
  EXPECT_EQ(columns.size(), comparison.columns.size());
}

TEST(RecordTable1Test, SummaryHasHeaderBlockAndOneLinePerPointInEachBlock) {
  constexpr std::size_t kPoints = 6;
  TrajectoryRecord record = MakeRecord(kPoints);
  record.termination.reason = "pitch bound (45.0 deg) at t = 0.312 s";
  record.columns["theta_p_deg"][2] = 12.3456;
  record.columns["Cn"][4] = -0.12346;
  record.sources[5] = "extension";

  const std::string summary = FormatTable1Summary(record);
  for (const char* expected :
       {"synthetic comparison record", "0.1.0+test", "closed-form test field",
        "pitch bound (45.0 deg) at t = 0.312 s", "X_F", "Z_P", "dtheta", "alpha_s", "C_N", "C_n",
        "deg/s", "extension"}) {
    EXPECT_NE(summary.find(expected), std::string::npos) << expected << " missing in\n" << summary;
  }
  EXPECT_NE(summary.find("     12.35"), std::string::npos) << summary;  // 2 decimals for angles
  EXPECT_NE(summary.find("   -0.1235"), std::string::npos) << summary;  // 4 for coefficients
  // Each of the three blocks lists points 1..kPoints: "     6    0.0781" three times.
  std::size_t count = 0;
  for (std::size_t at = summary.find("\n     6    0.0781"); at != std::string::npos;
       at = summary.find("\n     6    0.0781", at + 1)) {
    ++count;
  }
  EXPECT_EQ(count, 3u) << summary;
}

TEST(RecordTable1Test, MissingColumnsPrintAsDashes) {
  TrajectoryRecord record = MakeRecord(2);
  record.columns.erase("x_p_ft");
  const std::string summary = FormatTable1Summary(record);
  EXPECT_NE(summary.find("         -"), std::string::npos) << summary;
}

}  // namespace
}  // namespace storesep::core
