// Grid sets (grid_set.hpp): lossless HDF5 and CSV round trips, the units and
// metadata in the files, validation on load (each malformed class gives a
// GridError naming file, row and column), and the coverage report.
#include "storesep/flowfield/grid_set.hpp"

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

namespace storesep::flowfield {
namespace {

namespace fs = std::filesystem;

/// A fresh folder per test.
fs::path TestDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const fs::path dir = fs::temp_directory_path() / (std::string("storesep_flowfield_") +
                                                    info->test_suite_name() + "_" + info->name());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

::testing::AssertionResult Identical(const GridSet& a, const GridSet& b) {
  const GridMetadata &ma = a.metadata, &mb = b.metadata;
  if (ma.aircraft_configuration != mb.aircraft_configuration ||
      !SameBits(ma.aircraft_alpha_deg, mb.aircraft_alpha_deg) || !SameBits(ma.mach, mb.mach) ||
      ma.axis_system != mb.axis_system || ma.synthetic != mb.synthetic ||
      ma.free_air != mb.free_air || ma.content != mb.content || ma.description != mb.description) {
    return ::testing::AssertionFailure() << "metadata differ";
  }
  if (a.points.size() != b.points.size()) {
    return ::testing::AssertionFailure()
           << a.points.size() << " vs " << b.points.size() << " points";
  }
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    for (std::size_t c = 0; c < kNumGridColumns; ++c) {
      const GridColumn col = static_cast<GridColumn>(c);
      if (!SameBits(GridValue(a.points[i], col), GridValue(b.points[i], col))) {
        return ::testing::AssertionFailure()
               << "row " << i + 1 << " column " << kGridColumns[c].name << ": "
               << GridValue(a.points[i], col) << " vs " << GridValue(b.points[i], col);
      }
    }
  }
  return ::testing::AssertionSuccess();
}

/// A structured grid over x (3) and z (4) with awkward values: random bits,
/// -0, a subnormal, large run numbers; metadata strings with quotes, commas,
/// a newline, a backslash and UTF-8.
GridSet SampleSet() {
  GridSet s;
  s.metadata.aircraft_configuration = "F-4C, \"left inboard\" pylon, TER station 1";
  s.metadata.aircraft_alpha_deg = 2.0 / 3.0;
  s.metadata.mach = 0.95;
  s.metadata.axis_system = GridAxisSystem::kPylon;
  s.metadata.synthetic = true;
  s.metadata.free_air = false;
  s.metadata.content = GridContent::kCoefficients;
  s.metadata.description =
      "line one\nline two with a \\ backslash, tab\there; Mach \u2248 0.95; bell \x07, DEL \x7f";
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::int64_t ndx = 0;
  for (double x : {-1.0, 0.0, 1.0 / 3.0}) {
    for (double z : {0.0, 0.1, 0.7, 2.0}) {
      GridPoint p;
      p.x_ft = x;
      p.z_ft = z;
      p.y_ft = -0.0;
      p.dtheta_deg = 5.0;
      p.alpha_deg = 5.0 + 1e-13;
      p.beta_deg = 4.9406564584124654e-324;  // the smallest subnormal
      p.coefficients = {u(rng), u(rng), u(rng), u(rng) * 1e-7, u(rng) * 1e5, u(rng)};
      p.mach = 0.95 + u(rng) * 1e-3;
      p.q_psf = 512.25;
      p.run = 123456789012LL;
      p.ndx = ++ndx;
      s.points.push_back(p);
    }
  }
  return s;
}

TEST(GridSetTest, Hdf5RoundTripIsLossless) {
  const fs::path dir = TestDir();
  const GridSet set = SampleSet();
  WriteGridHdf5(set, (dir / "g.h5").string());
  const GridSet back = ReadGridHdf5((dir / "g.h5").string());
  EXPECT_TRUE(Identical(set, back));
  EXPECT_TRUE(back.notes.empty());
}

// Bounded work (issue 18): a set of more points than the limit is refused
// before its points are stored, naming the key that raises it; at the limit
// it reads whole.
TEST(GridSetTest, ASetBeyondItsPointLimitIsRefusedNamingTheKey) {
  const fs::path dir = TestDir();
  const GridSet set = SampleSet();
  const std::size_t n = set.points.size();
  WriteGridHdf5(set, (dir / "g.h5").string());
  WriteGridCsv(set, (dir / "g.csv").string());
  const GridPointLimit below{n - 1, "the.key"}, at{n, "the.key"};
  for (const char* name : {"g.h5", "g.csv"}) {
    const std::string path = (dir / name).string();
    try {
      (void)ReadGridSet(path, below);
      ADD_FAILURE() << name << " read with " << n << " points, limit " << n - 1;
    } catch (const GridError& e) {
      const std::string what = e.what();
      EXPECT_THAT(what, ::testing::HasSubstr(path));
      EXPECT_THAT(what, ::testing::HasSubstr(fmt::format(
                            "{} {} points, more than the.key = {}",
                            std::string(name) == "g.h5" ? "holds" : "at least", n, n - 1)));
    }
    EXPECT_TRUE(Identical(set, ReadGridSet(path, at))) << name;
  }
}

TEST(GridSetTest, CsvRoundTripIsLosslessAndStable) {
  const fs::path dir = TestDir();
  const GridSet set = SampleSet();
  WriteGridCsv(set, (dir / "g.csv").string());
  const GridSet back = ReadGridCsv((dir / "g.csv").string());
  EXPECT_TRUE(Identical(set, back));
  // CSV -> HDF5 -> CSV gives the same bytes.
  WriteGridHdf5(back, (dir / "g.h5").string());
  WriteGridCsv(ReadGridHdf5((dir / "g.h5").string()), (dir / "g2.csv").string());
  EXPECT_EQ(ReadText(dir / "g.csv"), ReadText(dir / "g2.csv"));
}

// A \uXXXX escape reads as its UTF-8, a surrogate pair as the one character
// beyond the basic plane it encodes (a hand-edited file may carry one; the
// writer escapes only control characters).
TEST(GridSetTest, CsvReadsUnicodeEscapesAsUtf8) {
  const fs::path dir = TestDir();
  WriteGridCsv(SampleSet(), (dir / "g.csv").string());
  std::string text = ReadText(dir / "g.csv");
  const std::size_t at = text.find("# description = ");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, text.find('\n', at) - at,
               "# description = \"Mach \\u2248 0.95, \\u00e9t\\u00E9 \\ud83d\\ude00\"");
  std::ofstream(dir / "u.csv") << text;
  EXPECT_EQ(ReadGridCsv((dir / "u.csv").string()).metadata.description,
            "Mach \u2248 0.95, \u00e9t\u00e9 \xf0\x9f\x98\x80");
}

TEST(GridSetTest, CsvHasMetadataCommentsThenTheHeader) {
  const fs::path dir = TestDir();
  WriteGridCsv(SampleSet(), (dir / "g.csv").string());
  const std::string text = ReadText(dir / "g.csv");
  EXPECT_EQ(text.rfind("# format = \"storesep-grid\"\n# format_version = 1\n", 0), 0u);
  EXPECT_NE(text.find("# synthetic = true\n"), std::string::npos);
  EXPECT_NE(text.find("# axis_system = \"pylon\"\n"), std::string::npos);
  // Control characters as JSON writes them; UTF-8 as it is.
  EXPECT_NE(text.find("Mach \u2248 0.95; bell \\u0007, DEL \\u007f\"\n"), std::string::npos);
  EXPECT_NE(
      text.find("\nx_ft,y_ft,z_ft,dpsi_deg,dtheta_deg,dphi_deg,alpha_deg,beta_deg,CN,CY,CA,Cl,Cm,"
                "Cn,mach,q_psf,run,ndx\n"),
      std::string::npos);
}

TEST(GridSetTest, Hdf5CarriesUnitsAndMetadataAttributes) {
  const fs::path dir = TestDir();
  const std::string path = (dir / "g.h5").string();
  WriteGridHdf5(SampleSet(), path);
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  auto string_attr = [](hid_t obj, const char* name) {
    const hid_t attr = H5Aopen(obj, name, H5P_DEFAULT);
    // The writer's strings are fixed-length, NUL-terminated UTF-8 (no global
    // heap, docs/hardening.md): read with the file's own type.
    const hid_t type = H5Aget_type(attr);
    EXPECT_EQ(H5Tget_class(type), H5T_STRING);
    EXPECT_EQ(H5Tis_variable_str(type), 0);
    EXPECT_EQ(H5Tget_cset(type), H5T_CSET_UTF8);
    std::string buffer(H5Tget_size(type), '\0');
    H5Aread(attr, type, buffer.data());
    std::string value = buffer.c_str();
    H5Tclose(type);
    H5Aclose(attr);
    return value;
  };
  EXPECT_EQ(string_attr(file, "format"), "storesep-grid");
  EXPECT_EQ(string_attr(file, "axis_system"), "pylon");
  for (const GridColumnInfo& info : kGridColumns) {
    const std::string name = "points/" + std::string(info.name);
    const hid_t ds = H5Dopen2(file, name.c_str(), H5P_DEFAULT);
    ASSERT_GE(ds, 0) << name;
    EXPECT_EQ(string_attr(ds, "units"), info.unit) << name;
    H5Dclose(ds);
  }
  std::int64_t version = 0;
  const hid_t attr = H5Aopen(file, "format_version", H5P_DEFAULT);
  H5Aread(attr, H5T_NATIVE_INT64, &version);
  H5Aclose(attr);
  EXPECT_EQ(version, 1);
  H5Fclose(file);
}

// ---------------------------------------------------------------------------
// Malformed files: each class names the file, the row and the column.

/// The CSV of a small valid set, as text, to corrupt.
std::string ValidCsv(const fs::path& dir) {
  GridSet s;
  s.metadata.mach = 0.95;
  for (int i = 0; i < 3; ++i) {
    GridPoint p;
    p.z_ft = i;
    p.coefficients.CN = 0.1 * i;
    p.mach = 0.95;
    s.points.push_back(p);
  }
  WriteGridCsv(s, (dir / "valid.csv").string());
  return ReadText(dir / "valid.csv");
}

/// The line number (1-based) of the first line of `text` that starts with `prefix`.
std::size_t LineOf(const std::string& text, const std::string& prefix) {
  std::istringstream in(text);
  std::string line;
  for (std::size_t n = 1; std::getline(in, line); ++n) {
    if (line.rfind(prefix, 0) == 0) return n;
  }
  return 0;
}

::testing::AssertionResult ThrowsGridError(const std::string& path, std::size_t row,
                                           const std::string& column, const std::string& detail,
                                           std::size_t line = 0) {
  try {
    ReadGridSet(path);
  } catch (const GridError& e) {
    const std::string what = e.what();
    if (e.path() != path || e.row() != row || e.column() != column ||
        what.find(detail) == std::string::npos || (line > 0 && e.line() != line) ||
        what.find(path) == std::string::npos) {
      return ::testing::AssertionFailure()
             << "wrong GridError: " << what << " (row " << e.row() << ", line " << e.line()
             << ", column '" << e.column() << "')";
    }
    // The message names all three.
    if (what.find(fmt::format("row {}", row)) == std::string::npos ||
        (!column.empty() && what.find("column '" + column + "'") == std::string::npos)) {
      return ::testing::AssertionFailure() << "message does not name row and column: " << what;
    }
    return ::testing::AssertionSuccess() << what;
  } catch (const std::exception& e) {
    return ::testing::AssertionFailure() << "not a GridError: " << e.what();
  }
  return ::testing::AssertionFailure() << "no error";
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

TEST(GridSetTest, CsvMissingColumnNamesTheColumn) {
  const fs::path dir = TestDir();
  const std::string text = Replace(ValidCsv(dir), ",Cm,", ",Cmq,");
  WriteText(dir / "bad.csv", text);
  EXPECT_TRUE(ThrowsGridError((dir / "bad.csv").string(), 0, "Cm", "required column missing",
                              LineOf(text, "x_ft")));
}

TEST(GridSetTest, CsvNaNNamesRowAndColumn) {
  const fs::path dir = TestDir();
  std::string text = ValidCsv(dir);
  // Row 2 is z = 1: its CN is 0.10000000000000001.
  text = Replace(text, "0.10000000000000001", "nan");
  WriteText(dir / "bad.csv", text);
  EXPECT_TRUE(
      ThrowsGridError((dir / "bad.csv").string(), 2, "CN", "NaN", LineOf(text, "x_ft") + 2));
}

TEST(GridSetTest, CsvNonNumericCellNamesRowAndColumn) {
  const fs::path dir = TestDir();
  std::string text = Replace(ValidCsv(dir), "0.10000000000000001", "0.1O");  // letter O
  WriteText(dir / "bad.csv", text);
  EXPECT_TRUE(ThrowsGridError((dir / "bad.csv").string(), 2, "CN", "'0.1O' is not a number"));
  text = Replace(ValidCsv(dir), "0.10000000000000001", "");
  WriteText(dir / "empty_cell.csv", text);
  EXPECT_TRUE(ThrowsGridError((dir / "empty_cell.csv").string(), 2, "CN", "empty cell"));
}

TEST(GridSetTest, CsvContradictoryDuplicateNamesBothRows) {
  const fs::path dir = TestDir();
  std::string text = ValidCsv(dir);
  // Row 3 moved onto row 2's pose (z = 1) with another CN.
  text = Replace(text, "0,0,2,", "0,0,1,");
  WriteText(dir / "bad.csv", text);
  EXPECT_TRUE(ThrowsGridError((dir / "bad.csv").string(), 3, "CN", "contradicts row 2"));
}

TEST(GridSetTest, IdenticalDuplicatesAreMergedWithANote) {
  const fs::path dir = TestDir();
  std::string text = ValidCsv(dir);
  const std::size_t header = LineOf(text, "x_ft");
  std::istringstream in(text);
  std::string line, row2;
  for (std::size_t n = 1; std::getline(in, line); ++n) {
    if (n == header + 2) row2 = line;
  }
  text += row2 + "\n";
  WriteText(dir / "dup.csv", text);
  const GridSet set = ReadGridCsv((dir / "dup.csv").string());
  EXPECT_EQ(set.points.size(), 3u);
  ASSERT_FALSE(set.notes.empty());
  EXPECT_NE(set.notes.back().find("row 4 repeats row 2 exactly"), std::string::npos)
      << set.notes.back();
}

TEST(GridSetTest, CsvEmptyFilesAreRefused) {
  const fs::path dir = TestDir();
  WriteText(dir / "zero.csv", "");
  EXPECT_TRUE(ThrowsGridError((dir / "zero.csv").string(), 0, "", "the file is empty"));
  WriteText(dir / "comments.csv", "# format = \"storesep-grid\"\n# mach = 0.95\n\n");
  EXPECT_TRUE(ThrowsGridError((dir / "comments.csv").string(), 0, "", "the file is empty"));
  const std::string text = ValidCsv(dir);
  WriteText(dir / "header_only.csv", text.substr(0, text.find('\n', text.find("x_ft")) + 1));
  EXPECT_TRUE(ThrowsGridError((dir / "header_only.csv").string(), 0, "", "no data rows"));
}

TEST(GridSetTest, CsvShortRowAndBadMetadataAreNamed) {
  const fs::path dir = TestDir();
  std::string text = ValidCsv(dir);
  text = text.substr(0, text.rfind(',')) + "\n";  // last row loses its ndx
  WriteText(dir / "short.csv", text);
  EXPECT_TRUE(ThrowsGridError((dir / "short.csv").string(), 3, "ndx", "17 fields"));
  text = Replace(ValidCsv(dir), "# mach = 0.94999999999999996", "# mach = fast");
  WriteText(dir / "meta.csv", text);
  EXPECT_TRUE(ThrowsGridError((dir / "meta.csv").string(), 0, "mach", "not a finite number", 5));
}

TEST(GridSetTest, CsvColumnsInAnyOrderAndUnknownColumnsNoted) {
  const fs::path dir = TestDir();
  WriteText(dir / "g.csv",
            "# free_air = true\n"
            "ndx,run,q_psf,mach,Cn,Cm,Cl,CA,CY,CN,beta_deg,alpha_deg,dphi_deg,dtheta_deg,dpsi_deg,"
            "z_ft,y_ft,x_ft,comment\n"
            "1,7,500,0.8,0,0,0,0.3,0,0.1,0,2,0,2,0,0,0,0,9\n");
  const GridSet set = ReadGridCsv((dir / "g.csv").string());
  ASSERT_EQ(set.points.size(), 1u);
  EXPECT_EQ(set.points[0].run, 7);
  EXPECT_EQ(set.points[0].alpha_deg, 2.0);
  EXPECT_EQ(set.points[0].coefficients.CA, 0.3);
  EXPECT_TRUE(set.metadata.free_air);
  bool noted = false;
  for (const std::string& n : set.notes)
    noted |= n.find("'comment' is not a grid column") != std::string::npos;
  EXPECT_TRUE(noted);
}

TEST(GridSetTest, Hdf5MalformedClassesNameTheColumn) {
  const fs::path dir = TestDir();
  // Missing column: delete /points/Cl.
  {
    const std::string path = (dir / "missing.h5").string();
    WriteGridHdf5(SampleSet(), path);
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(H5Ldelete(file, "points/Cl", H5P_DEFAULT), 0);
    H5Fclose(file);
    EXPECT_TRUE(ThrowsGridError(path, 0, "Cl", "required column missing"));
  }
  // NaN at row 5.
  {
    GridSet s = SampleSet();
    s.points[4].coefficients.Cm = std::numeric_limits<double>::quiet_NaN();
    const std::string path = (dir / "nan.h5").string();
    WriteGridHdf5(s, path);
    EXPECT_TRUE(ThrowsGridError(path, 5, "Cm", "NaN"));
  }
  // Contradictory duplicate: row 7 moved onto row 2's pose.
  {
    GridSet s = SampleSet();
    s.points[6].x_ft = s.points[1].x_ft;
    s.points[6].z_ft = s.points[1].z_ft;
    s.points[6].mach = s.points[1].mach;
    const std::string path = (dir / "dup.h5").string();
    WriteGridHdf5(s, path);
    EXPECT_TRUE(ThrowsGridError(path, 7, "CN", "contradicts row 2"));
  }
  // Non-numeric: /points/CY holds strings.
  {
    const std::string path = (dir / "text.h5").string();
    WriteGridHdf5(SampleSet(), path);
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    H5Ldelete(file, "points/CY", H5P_DEFAULT);
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, 4);
    const hsize_t n = 12;
    const hid_t space = H5Screate_simple(1, &n, nullptr);
    const hid_t ds =
        H5Dcreate2(file, "points/CY", type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    H5Dclose(ds);
    H5Sclose(space);
    H5Tclose(type);
    H5Fclose(file);
    EXPECT_TRUE(ThrowsGridError(path, 0, "CY", "not numeric"));
  }
  // Empty: no points; and a 0-byte file.
  {
    GridSet s = SampleSet();
    s.points.clear();
    const std::string path = (dir / "empty.h5").string();
    WriteGridHdf5(s, path);
    EXPECT_TRUE(ThrowsGridError(path, 0, "", "the set is empty"));
    WriteText(dir / "zero.h5", "");
    EXPECT_TRUE(ThrowsGridError((dir / "zero.h5").string(), 0, "", "the file is empty"));
    WriteText(dir / "text.hdf5", "x_ft,y_ft\n");
    EXPECT_TRUE(ThrowsGridError((dir / "text.hdf5").string(), 0, "", "not an HDF5 file"));
  }
}

TEST(GridSetTest, UnknownExtensionAndMissingFileAreGridErrors) {
  const fs::path dir = TestDir();
  EXPECT_TRUE(ThrowsGridError((dir / "g.txt").string(), 0, "", "unknown grid file extension"));
  EXPECT_TRUE(ThrowsGridError((dir / "absent.h5").string(), 0, "", "no such file"));
}

// ---------------------------------------------------------------------------
// Coverage.

TEST(GridSetTest, CoverageReportsRangesSweptAxesAndProductStructure) {
  const GridSet set = SampleSet();
  const GridCoverage cov = Coverage(set);
  EXPECT_EQ(cov.points, 12u);
  EXPECT_TRUE(cov.structured) << cov.structure_problem;
  EXPECT_EQ(cov.swept_structure_axes(), (std::vector<GridAxis>{GridAxis::kX, GridAxis::kZ}));
  EXPECT_EQ(cov.axis(GridAxis::kX).nodes, (std::vector<double>{-1.0, 0.0, 1.0 / 3.0}));
  EXPECT_EQ(cov.axis(GridAxis::kZ).nodes, (std::vector<double>{0.0, 0.1, 0.7, 2.0}));
  EXPECT_EQ(cov.axis(GridAxis::kDtheta).nodes.size(), 1u);
  EXPECT_DOUBLE_EQ(cov.axis(GridAxis::kZ).max, 2.0);
  // Mach scatters (1e-3) but is not a structure axis of a grid.
  EXPECT_GT(cov.axis(GridAxis::kMach).nodes.size(), 1u);
  const std::string report = cov.Report();
  EXPECT_NE(report.find("swept: x_ft, z_ft"), std::string::npos) << report;
  EXPECT_NE(report.find("z_ft = [0, 0.1, 0.7, 2]"), std::string::npos) << report;
}

TEST(GridSetTest, CoverageNamesAMissingCombination) {
  GridSet set = SampleSet();
  set.points.erase(set.points.begin() + 5);  // x = 0, z = 0.1
  const GridCoverage cov = Coverage(set);
  EXPECT_FALSE(cov.structured);
  EXPECT_NE(cov.structure_problem.find("x_ft = 0, z_ft = 0.1 is missing"), std::string::npos)
      << cov.structure_problem;
  // A point off the product: another dtheta for one point.
  set = SampleSet();
  set.points[3].dtheta_deg = 6.0;
  EXPECT_FALSE(Coverage(set).structured);
}

}  // namespace
}  // namespace storesep::flowfield
