// Issue 18: bad input that used to crash or hang a command, each reproduced
// here first. Every case: exit code 2, the problem named, nothing written.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <hdf5.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "storesep/flowfield/grid_set.hpp"
#include "support/cli.hpp"
#include "support/damaged_hdf5.hpp"
#include "support/scratch_dir.hpp"

namespace {

namespace fs = std::filesystem;
using storesep::testing::CliResult;
using storesep::testing::Storesep;
using ::testing::HasSubstr;

class HardeningCli : public storesep::testing::ScratchDirTest {
 protected:
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  /// `COMMAND DECK extra.toml` (with -o for `run`) must refuse: exit 2, the
  /// text `expected` in its message, nothing written.
  void ExpectRefusedBeforeItRuns(const std::string& command, const std::string& deck,
                                 const std::string& expected) {
    const std::string out = Path("out.h5");
    const CliResult r = Storesep(command + " " + deck + " " + Path("extra.toml") +
                                 (command == "run" ? " -o " + out : ""));
    EXPECT_EQ(r.exit_code, 2) << command << r.output;
    EXPECT_THAT(r.output, HasSubstr(expected)) << command;
    EXPECT_FALSE(fs::exists(out)) << command;
  }
  /// `plot FILE` must refuse FILE: exit 2, the file named, no figure.
  void ExpectPlotRefuses(const std::string& file) {
    const std::string svg = Path("figure.svg");
    fs::remove(svg);
    const CliResult r = Storesep("plot " + file + " -o " + svg);
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_THAT(r.output, HasSubstr(file));
    EXPECT_FALSE(fs::exists(svg));
  }
};

/// An HDF5 file whose root attribute `format` is `type` holding `value`.
void WriteFormatAttribute(const std::string& path, hid_t type, const void* value) {
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hid_t space = H5Screate(H5S_SCALAR);
  const hid_t attr = H5Acreate2(file, "format", type, space, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(attr, type, value);
  H5Aclose(attr);
  H5Sclose(space);
  H5Fclose(file);
}

// Was exit 139: the sweep reader read the attribute with the file's own type
// into a char*.
TEST_F(HardeningCli, PlotRefusesAFormatAttributeThatIsAnInteger) {
  const std::int64_t seven = 7;
  WriteFormatAttribute(Path("int_format.h5"), H5T_NATIVE_INT64, &seven);
  ExpectPlotRefuses(Path("int_format.h5"));
}

TEST_F(HardeningCli, PlotRefusesAFixedLengthFormatStringWithNothingBehindIt) {
  for (const char* text : {"storesep-sweep", "storesep-trajectory"}) {
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, std::string(text).size());
    WriteFormatAttribute(Path("fixed_format.h5"), type, text);
    H5Tclose(type);
    ExpectPlotRefuses(Path("fixed_format.h5"));
  }
}

// Was exit 139: a bit flipped in a file's metadata crashed libhdf5 itself.
// Flips of bit 4 at every 5th byte of the first 6 KB of a 4-case result
// file: 20 of 1200 crashed, each in H5HG_read under H5Aread (a
// variable-length string whose global-heap reference was damaged; the global
// heap has no checksum), reached through the record reader that `plot` tries
// first. storesep now writes fixed-length strings in the checksummed 1.10
// format (docs/hardening.md). A sample of 300 flips, every 20th byte of the
// first 6 KB, a different bit each time.
TEST_F(HardeningCli, PlotNeverCrashesOnABitFlippedSweepResult) {
  const std::string study = Path("study.toml");
  std::ofstream(study) << "[study]\nname = \"flip\"\ndecks = [\"" STORESEP_DATA_DIR
                          "/decks/finned_store_2000lb.toml\"]\nseed = 3\nsamples = 4\n"
                          "[[parameter]]\nkey = \"store.cmq_per_rad\"\n"
                          "distribution = \"uniform\"\nlow = 0.5\nhigh = 1.5\nrelative = true\n"
                          "[[parameter]]\nkey = \"flight.mach\"\ndistribution = \"uniform\"\n"
                          "low = 0.6\nhigh = 0.95\n"
                          "[safety]\nclearance_ft = 2.5\nclearance_time_s = 0.3\n";
  const CliResult sweep = Storesep("sweep " + study + " -o " + Path("result.h5"));
  ASSERT_EQ(sweep.exit_code, 0) << sweep.output;
  std::ostringstream bytes;
  bytes << std::ifstream(Path("result.h5"), std::ios::binary).rdbuf();
  const std::string original = bytes.str();
  ASSERT_GT(original.size(), 6000u);
  int refused = 0, read = 0, crashed = 0;
  for (std::size_t at = 0; at < 6000; at += 20) {
    std::string damaged = original;
    damaged[at] = static_cast<char>(damaged[at] ^ (1 << (at / 20 % 8)));
    std::ofstream(Path("flipped.h5"), std::ios::binary) << damaged;
    const std::string svg = Path("flipped.svg");
    fs::remove(svg);
    const CliResult r = Storesep("plot " + Path("flipped.h5") + " -o " + svg);
    if (r.exit_code == 2) {
      ++refused;
      EXPECT_FALSE(fs::exists(svg)) << "byte " << at;
    } else if (r.exit_code == 0) {
      ++read;
    } else {
      ++crashed;
      ADD_FAILURE() << "byte " << at << ": exit " << r.exit_code << "\n" << r.output;
    }
  }
  std::printf("bit flips: %d refused, %d still read, %d crashed\n", refused, read, crashed);
}

/// Every attribute and dataset of `path` in checksummed form: the 1.10
/// format (superblock version 3) and no variable-length string, whose global
/// heap has no checksum.
void ExpectChecksummedWithoutVariableStrings(const std::string& path) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file, 0) << path;
  H5F_info2_t info;
  ASSERT_GE(H5Fget_info2(file, &info), 0);
  EXPECT_EQ(info.super.version, 3u) << path;
  struct Found {
    std::vector<std::string> variable;
    int strings = 0;
  } found;
  auto check_type = [](hid_t type, const std::string& where, Found* f) {
    if (H5Tget_class(type) != H5T_STRING) return;
    ++f->strings;
    if (H5Tis_variable_str(type) > 0) f->variable.push_back(where);
  };
  auto attributes = [&](hid_t object, const std::string& where) {
    H5O_info_t oinfo;
    H5Oget_info2(object, &oinfo, H5O_INFO_NUM_ATTRS);
    for (hsize_t i = 0; i < oinfo.num_attrs; ++i) {
      const hid_t a = H5Aopen_by_idx(object, ".", H5_INDEX_NAME, H5_ITER_INC, i, H5P_DEFAULT,
                                     H5P_DEFAULT);
      const hid_t t = H5Aget_type(a);
      check_type(t, where + " attribute " + std::to_string(i), &found);
      H5Tclose(t);
      H5Aclose(a);
    }
  };
  attributes(file, "/");
  std::vector<std::string> names;
  H5Lvisit(
      file, H5_INDEX_NAME, H5_ITER_INC,
      [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
        static_cast<std::vector<std::string>*>(data)->emplace_back(name);
        return 0;
      },
      &names);
  for (const std::string& name : names) {
    const hid_t o = H5Oopen(file, name.c_str(), H5P_DEFAULT);
    attributes(o, name);
    if (H5Iget_type(o) == H5I_DATASET) {
      const hid_t t = H5Dget_type(o);
      check_type(t, name, &found);
      H5Tclose(t);
    }
    H5Oclose(o);
  }
  H5Fclose(file);
  EXPECT_GT(found.strings, 0) << path;
  EXPECT_TRUE(found.variable.empty())
      << path << ": " << found.variable.size() << " variable-length, the first "
      << found.variable.front();
}

// The cause of the crash above, for every kind of file storesep writes: a
// record, a sweep result, a grid set and a model file.
TEST_F(HardeningCli, EveryWriterMakesChecksummedFilesWithoutVariableLengthStrings) {
  const std::string deck = STORESEP_DATA_DIR "/decks/finned_store_2000lb.toml";
  ASSERT_EQ(Storesep("run " + deck + " -o " + Path("run.h5")).exit_code, 0);
  ExpectChecksummedWithoutVariableStrings(Path("run.h5"));
  std::ofstream(Path("study.toml"))
      << "[study]\ndecks = [\"" << deck << "\"]\n[[parameter]]\nkey = \"flight.mach\"\n"
      << "values = [0.6, 0.8]\n[safety]\nclearance_ft = 2.5\nclearance_time_s = 0.3\n";
  const CliResult sweep = Storesep("sweep " + Path("study.toml") + " -o " + Path("sweep.h5"));
  ASSERT_EQ(sweep.exit_code, 0) << sweep.output;
  ExpectChecksummedWithoutVariableStrings(Path("sweep.h5"));
  storesep::flowfield::GridSet grid =
      storesep::flowfield::ReadGridSet(STORESEP_DATA_DIR "/grids/wing_pylon_grid.h5");
  std::erase_if(grid.points, [](const storesep::flowfield::GridPoint& p) {
    return p.dpsi_deg != 0.0 || p.dphi_deg != 0.0 || p.z_ft > 4.0;
  });
  storesep::flowfield::WriteGridSet(grid, Path("grid.h5"));
  ExpectChecksummedWithoutVariableStrings(Path("grid.h5"));
  const CliResult fit = Storesep("fit " + Path("grid.h5") + " --freestream " STORESEP_DATA_DIR
                                 "/grids/finned_store_free_air.h5 --folds 0 -o " +
                                 Path("model.h5"));
  ASSERT_EQ(fit.exit_code, 0) << fit.output;
  ExpectChecksummedWithoutVariableStrings(Path("model.h5"));
}

// Were unbounded: runs until killed (t_final 1e308, 1e6; dt 1e-9), or
// accepted and then failing (dt 5e-324: `run` exit 1, `crosscheck` never
// ending). Now refused before anything runs, the limit named.
TEST_F(HardeningCli, ARunBeyondItsStepLimitIsRefusedBeforeItStarts) {
  const std::string deck = STORESEP_DATA_DIR "/decks/finned_store_2000lb.toml";
  for (const char* extra : {"[termination]\nt_final_s = 1e308\n", "[termination]\nt_final_s = 1e6\n",
                            "[integration]\ndt_s = 1e-9\n", "[integration]\ndt_s = 5e-324\n"}) {
    std::ofstream(Path("extra.toml")) << extra;
    SCOPED_TRACE(extra);
    for (const char* command : {"run", "crosscheck"}) {
      ExpectRefusedBeforeItRuns(command, deck, "termination.max_steps = 2000000");
    }
  }
  // The limit is a key: raised, the same deck is valid.
  std::ofstream(Path("extra.toml")) << "[termination]\nt_final_s = 3000\nmax_steps = 4000000\n";
  const CliResult r = Storesep("deck " + deck + " " + Path("extra.toml"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

// A run's record points are bounded like its steps (issue 18 point 2): a
// point every data cycle (dt_s x kint) or every step with record_every_step,
// counted before anything runs; 1,000,000 points is termination.max_points.
TEST_F(HardeningCli, ARunBeyondItsPointLimitIsRefusedBeforeItStarts) {
  const std::string deck =
      STORESEP_DATA_DIR "/decks/finned_store_2000lb.toml";  // dt 0.001, kint 10
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[integration]\nrecord_every_step = true\n[termination]\nt_final_s = 1500\n",
       "is 1.5e+06 record points"},
      {"[integration]\nkint = 1\n[termination]\nt_final_s = 1500\n", "is 1.5e+06 record points"},
      {"[termination]\nt_final_s = 15000\nmax_steps = 20000000\n",
       "10 steps a point is 1.5e+06 record points"}};
  for (const auto& [extra, expected] : cases) {
    std::ofstream(Path("extra.toml")) << extra;
    SCOPED_TRACE(extra);
    for (const char* command : {"run", "deck"}) {
      ExpectRefusedBeforeItRuns(command, deck, expected);
      ExpectRefusedBeforeItRuns(command, deck, "termination.max_points = 1000000");
    }
  }
  std::ofstream(Path("extra.toml")) << "[termination]\nt_final_s = 1500\nmax_points = 0\n";
  EXPECT_THAT(Storesep("deck " + deck + " " + Path("extra.toml")).output,
              HasSubstr("extra.toml:3: termination.max_points: must be >= 1 (got 0)"));
  // Raised, the same deck is valid.
  std::ofstream(Path("extra.toml"))
      << "[integration]\nkint = 1\n[termination]\nt_final_s = 1500\nmax_points = 1500000\n";
  const CliResult r = Storesep("deck " + deck + " " + Path("extra.toml"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

// A fit's memory is estimated from its points and basis functions before
// the design matrix is allocated (issue 18 point 2); the limit is a flag.
TEST_F(HardeningCli, AFitBeyondItsMemoryLimitIsRefusedBeforeItAllocates) {
  const std::string fit = "fit " STORESEP_DATA_DIR
                          "/grids/wing_pylon_interference.h5 --freestream " STORESEP_DATA_DIR
                          "/grids/finned_store_free_air.h5 -o " +
                          Path("model.h5");
  const CliResult r = Storesep(fit + " --max-memory-mb 0.01");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("basis functions need about"));
  EXPECT_THAT(r.output, HasSubstr("more than the fit's memory limit max_memory_mb = 0.01"));
  EXPECT_THAT(r.output, HasSubstr("--max-memory-mb"));
  EXPECT_FALSE(fs::exists(Path("model.h5")));
  const CliResult zero = Storesep(fit + " --max-memory-mb 0");
  EXPECT_EQ(zero.exit_code, 2) << zero.output;
  EXPECT_THAT(zero.output, HasSubstr("must be positive"));
  EXPECT_FALSE(fs::exists(Path("model.h5")));
}

// A grid reader allocated whatever a file held: a CSV grid grew with its
// file, an HDF5 grid up to the checked layer's 1 GiB a dataset (issue 18
// point 2). Each file's points are bounded by a named limit, checked before
// they are stored: `fit --max-grid-points`, the deck key
// aero.flowfield.max_grid_points for a tabulated aero source.
TEST_F(HardeningCli, AGridFileBeyondItsPointLimitIsRefusedBeforeItIsStored) {
  const std::string h5 = STORESEP_DATA_DIR "/grids/wing_pylon_interference.h5";
  const std::string free_air = STORESEP_DATA_DIR "/grids/finned_store_free_air.h5";
  const std::size_t grid_points = storesep::flowfield::ReadGridSet(h5).points.size();
  const std::size_t free_air_points = storesep::flowfield::ReadGridSet(free_air).points.size();
  ASSERT_GT(grid_points, free_air_points + 1);
  const std::string csv = Path("grid.csv");
  storesep::flowfield::WriteGridCsv(storesep::flowfield::ReadGridSet(h5), csv);
  const std::string limit = std::to_string(free_air_points + 1);
  const std::string model = Path("model.h5");
  // Above the free-air set's points, below the grid's: the grid is refused, by its extent (HDF5)
  // or at the first row past the limit (CSV).
  const CliResult r = Storesep("fit " + h5 + " --freestream " + free_air + " -o " + model +
                               " --max-grid-points " + limit);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr(h5));
  EXPECT_THAT(r.output, HasSubstr("holds " + std::to_string(grid_points) +
                                  " points, more than --max-grid-points = " + limit));
  const CliResult c = Storesep("fit " + csv + " --freestream " + free_air + " -o " + model +
                               " --max-grid-points " + limit);
  EXPECT_EQ(c.exit_code, 2) << c.output;
  EXPECT_THAT(c.output, HasSubstr(csv));
  EXPECT_THAT(c.output, HasSubstr("at least " + std::to_string(free_air_points + 2) +
                                  " points, more than --max-grid-points = " + limit));
  // The free-air file is bounded too.
  const CliResult f = Storesep("fit " + h5 + " --freestream " + free_air + " -o " + model +
                               " --max-grid-points 10");
  EXPECT_EQ(f.exit_code, 2) << f.output;
  EXPECT_THAT(f.output, HasSubstr(free_air));
  EXPECT_THAT(f.output, HasSubstr("more than --max-grid-points = 10"));
  EXPECT_FALSE(fs::exists(model));
  // A deck's tabulated source: the deck key named; at the grid's own size it runs.
  const std::string base = STORESEP_DATA_DIR "/decks/finned_store_2000lb.toml ";
  const std::string tabulated = STORESEP_DATA_DIR "/decks/wing_pylon_tabulated.toml";
  std::ofstream(Path("extra.toml")) << "[aero.flowfield]\nmax_grid_points = " << limit << "\n";
  ExpectRefusedBeforeItRuns("run", base + tabulated,
                            "more than aero.flowfield.max_grid_points = " + limit);
  ExpectRefusedBeforeItRuns("deck", base + tabulated, "aero.flowfield.max_grid_points");
  std::ofstream(Path("extra.toml")) << "[aero.flowfield]\nmax_grid_points = " << grid_points
                                    << "\n";
  const CliResult d = Storesep("deck " + base + tabulated + " " + Path("extra.toml"));
  EXPECT_EQ(d.exit_code, 0) << d.output;
  std::ofstream(Path("extra.toml")) << "[aero.flowfield]\nmax_grid_points = 0\n";
  ExpectRefusedBeforeItRuns("run", base + tabulated, "aero.flowfield.max_grid_points");
}

// A study's result arrays were bounded through study.max_cases only (issue
// 18 point 2): their memory is estimated from the cases, the kept
// trajectories and the points a case can record, and checked against
// study.max_memory_mb while the study is read.
TEST_F(HardeningCli, AStudyBeyondItsMemoryEstimateIsRefusedBeforeAnythingIsWritten) {
  // 200 cases of the 2000-lb store's 1-s run (dt 0.001 s, a point every 10
  // steps: 101 points), every trajectory kept: at least 200 x 101 points of
  // 8-byte values, more than 1 MiB whatever a point's columns.
  const std::string rest = "decks = [\"" STORESEP_DATA_DIR
                           "/decks/finned_store_2000lb.toml\"]\n"
                           "[[parameter]]\nkey = \"flight.mach\"\n"
                           "range = { from = 0.6, to = 0.9, count = 200 }\n"
                           "[output]\ntrajectories = \"all\"\n";
  std::ofstream(Path("study.toml")) << "[study]\nmax_memory_mb = 1\n" << rest;
  const std::string out = Path("result.h5");
  const CliResult r = Storesep("sweep " + Path("study.toml") + " -o " + out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("study.max_memory_mb"));
  EXPECT_THAT(r.output, HasSubstr("200 cases, 200 kept trajectories of up to 101 points"));
  EXPECT_THAT(r.output, HasSubstr("more than study.max_memory_mb = 1 (raise it"));
  EXPECT_FALSE(fs::exists(out));
  for (const auto& entry : fs::directory_iterator(dir_))
    EXPECT_EQ(entry.path().filename().string().find("journal"), std::string::npos) << entry.path();
  std::ofstream(Path("study.toml")) << "[study]\nmax_memory_mb = -1\n" << rest;
  const CliResult negative = Storesep("sweep " + Path("study.toml") + " -o " + out);
  EXPECT_EQ(negative.exit_code, 2) << negative.output;
  EXPECT_THAT(negative.output, HasSubstr("study.max_memory_mb: must be > 0, got -1"));
  EXPECT_FALSE(fs::exists(out));
}

// Was exit 1 with a partial record: a title holding a NUL character.
TEST_F(HardeningCli, ATitleWithANulCharacterIsRefusedWithNothingWritten) {
  std::ofstream(Path("title.toml")) << "title = \"a\\u0000b\"\n";
  const std::string out = Path("out.h5");
  const CliResult r = Storesep("run " STORESEP_DATA_DIR "/decks/finned_store_2000lb.toml " +
                               Path("title.toml") + " -o " + out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("title"));
  EXPECT_FALSE(fs::exists(out));
}

// Were unbounded or silently wrong: range.count = 1e12 grew by 300 MB/s,
// step = 1e-300 ran past 60 s, samples = 1e12 ended in a bare bad_alloc and
// a left .journal/ folder, a reversed range with count was accepted.
TEST_F(HardeningCli, AStudyBeyondItsCaseLimitOrWithAReversedRangeIsRefused) {
  const std::string head = "[study]\ndecks = [\"" STORESEP_DATA_DIR
                           "/decks/finned_store_2000lb.toml\"]\n";
  const std::string mach = "[[parameter]]\nkey = \"flight.mach\"\n";
  const std::string safety = "[safety]\nclearance_ft = 2.5\nclearance_time_s = 0.3\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {head + mach + "range = { from = 0.6, to = 0.9, count = 1000000000000 }\n" + safety,
       "study.max_cases = 1000000"},
      {head + mach + "range = { from = 0.6, to = 0.9, step = 1e-300 }\n" + safety,
       "study.max_cases = 1000000"},
      {"[study]\nsamples = 1000000000000\n" + head.substr(8) + mach +
           "distribution = \"uniform\"\nlow = 0.6\nhigh = 0.9\n" + safety,
       "study.max_cases = 1000000"},
      {head + mach + "range = { from = 0.6, to = 0.9, count = 1001 }\n" + "[[parameter]]\n"
           "key = \"store.cmq_per_rad\"\nrange = { from = 1, to = 2, count = 1001 }\n" + safety,
       "1002001"},
      {head + mach + "range = { from = 0.9, to = 0.6, count = 4 }\n" + safety, "reversed range"}};
  for (const auto& [text, expected] : cases) {
    std::ofstream(Path("study.toml")) << text;
    const std::string out = Path("result.h5");
    const CliResult r = Storesep("sweep " + Path("study.toml") + " -o " + out);
    EXPECT_EQ(r.exit_code, 2) << text << r.output;
    EXPECT_THAT(r.output, HasSubstr(expected)) << text;
    EXPECT_FALSE(fs::exists(out));
    for (const auto& entry : fs::directory_iterator(dir_))
      EXPECT_EQ(entry.path().filename().string().find("journal"), std::string::npos) << entry.path();
  }
}

// Blocked for ever: a FIFO given as any input. Every reader now checks for
// a regular file first (core/input_file.hpp). (A hang is this test's
// timeout, a failure.)
TEST_F(HardeningCli, AFifoAsAnyInputIsRefusedAtOnce) {
  const std::string fifo = Path("input");
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  const std::string deck = STORESEP_DATA_DIR "/decks/finned_store_2000lb.toml";
  for (const std::string& args :
       {"run " + fifo + " -o " + Path("o.h5"), "run " + deck + " " + fifo + " -o " + Path("o.h5"),
        "deck " + fifo, "show " + fifo, "compare " + fifo + " " + fifo, "plot " + fifo + " -o " + Path("o.svg"),
        "sweep " + fifo + " -o " + Path("o.h5"), "grid " + fifo + " --rig sim:" + fifo + " -o " + Path("o.h5"),
        "extend " + fifo + " --model " + fifo + " -o " + Path("o.h5")}) {
    const CliResult r = Storesep(args);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
    EXPECT_THAT(r.output, HasSubstr("not a regular file")) << args;
  }
  EXPECT_FALSE(fs::exists(Path("o.h5")));
  EXPECT_FALSE(fs::exists(Path("o.svg")));
}

/// Overwrites `count` doubles of dataset or attribute `name` (under `group`)
/// in the HDF5 file `path`, from element 0.
void Overwrite(const std::string& path, const std::string& group, const std::string& name,
               bool attribute, std::vector<double> values) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  const hid_t g = H5Gopen2(file, group.c_str(), H5P_DEFAULT);
  if (attribute) {
    const hid_t a = H5Aopen(g, name.c_str(), H5P_DEFAULT);
    H5Awrite(a, H5T_NATIVE_DOUBLE, values.data());
    H5Aclose(a);
  } else {
    const hid_t d = H5Dopen2(g, name.c_str(), H5P_DEFAULT);
    const hid_t space = H5Dget_space(d);
    std::vector<double> all(static_cast<std::size_t>(H5Sget_simple_extent_npoints(space)));
    H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, all.data());
    std::copy(values.begin(), values.end(), all.begin());
    H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, all.data());
    H5Sclose(space);
    H5Dclose(d);
  }
  H5Gclose(g);
  H5Fclose(file);
}

// Were accepted: a grid whose mach attribute is NaN or -1 fitted to a model
// with Mach NaN; model files with NaN or 1e300 in their Mach, parameters,
// covariance or basis loaded.
TEST_F(HardeningCli, GridAndModelFilesWithNonsenseNumbersAreRefused) {
  const std::string free_air = STORESEP_DATA_DIR "/grids/finned_store_free_air.h5";
  for (double mach : {std::nan(""), -1.0}) {
    fs::copy_file(STORESEP_DATA_DIR "/grids/wing_pylon_grid.h5", Path("grid.h5"),
                  fs::copy_options::overwrite_existing);
    Overwrite(Path("grid.h5"), "/", "mach", true, {mach});
    const CliResult r = Storesep("fit " + Path("grid.h5") + " --freestream " + free_air +
                                 " --folds 0 -o " + Path("bad.h5"));
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_THAT(r.output, HasSubstr("mach"));
    EXPECT_FALSE(fs::exists(Path("bad.h5")));
  }
  const CliResult fit = Storesep("fit " STORESEP_DATA_DIR "/grids/wing_pylon_grid.h5 --freestream " +
                                 free_air + " --folds 0 -o " + Path("model.h5"));
  ASSERT_EQ(fit.exit_code, 0) << fit.output;
  std::ofstream(Path("fitted.toml")) << "[aero]\nsource = \"flowfield\"\n[aero.flowfield]\n"
                                        "model = \"fitted\"\nmodel_file = \"" << Path("damaged.h5")
                                     << "\"\n";
  const std::string deck = STORESEP_DATA_DIR "/decks/finned_store_2000lb.toml";
  struct Damage {
    std::string group, name;
    bool attribute;
    double value;
    std::string named;
  };
  for (const Damage& d : std::vector<Damage>{{"/", "mach", false, std::nan(""), "mach"},
                                             {"/parameters", "CN", false, std::nan(""), "parameters/CN"},
                                             {"/covariance", "CY", false, 1e300, "covariance/CY"},
                                             {"/basis", "lateral", false, 1e300, "basis/lateral"}}) {
    fs::copy_file(Path("model.h5"), Path("damaged.h5"), fs::copy_options::overwrite_existing);
    Overwrite(Path("damaged.h5"), d.group, d.name, d.attribute, {d.value});
    const CliResult r = Storesep("run " + deck + " " + Path("fitted.toml") + " -o " + Path("run.h5"));
    EXPECT_EQ(r.exit_code, 2) << d.named << "\n" << r.output;
    EXPECT_THAT(r.output, HasSubstr(d.named));
    EXPECT_FALSE(fs::exists(Path("run.h5"))) << d.named;
  }
}

// Were accepted by `deck` and refused by `run`: a deck naming files that are
// not there. `deck` builds the aero source as `run` does.
TEST_F(HardeningCli, DeckRefusesWhatRunWouldRefuse) {
  const std::string deck = STORESEP_DATA_DIR "/decks/finned_store_2000lb.toml";
  const std::string missing = Path("nowhere.toml");
  for (const std::string& text :
       {std::string("[aero]\nsource = \"bogus\"\n"),
        "[aero]\nsource = \"flowfield\"\n[aero.flowfield]\nmodel = \"analytic\"\nfield_config = \"" +
            missing + "\"\n",
        "[aero]\nsource = \"flowfield\"\n[aero.flowfield]\nmodel = \"fitted\"\nmodel_file = \"" +
            missing + "\"\n"}) {
    std::ofstream(Path("aero.toml")) << text;
    const CliResult d = Storesep("deck " + deck + " " + Path("aero.toml"));
    const CliResult r = Storesep("run " + deck + " " + Path("aero.toml") + " -o " + Path("o.h5"));
    EXPECT_EQ(d.exit_code, 2) << text << d.output;
    EXPECT_EQ(r.exit_code, 2) << text << r.output;
    EXPECT_FALSE(fs::exists(Path("o.h5")));
  }
}

// Was exit 2, "envelope key ''": the result of a one-parameter study could
// not be plotted. Its cases are drawn against their miss distance.
TEST_F(HardeningCli, AOneParameterSweepIsPlottedAgainstMissDistance) {
  std::ofstream(Path("one.toml")) << "[study]\nname = \"one\"\ndecks = [\"" STORESEP_DATA_DIR
                                     "/decks/finned_store_2000lb.toml\"]\nsamples = 5\n"
                                     "[[parameter]]\nkey = \"flight.mach\"\n"
                                     "distribution = \"uniform\"\nlow = 0.6\nhigh = 0.95\n"
                                     "[safety]\nclearance_ft = 2.5\nclearance_time_s = 0.3\n";
  const CliResult sweep = Storesep("sweep " + Path("one.toml") + " -o " + Path("one.h5"));
  ASSERT_EQ(sweep.exit_code, 0) << sweep.output;
  const CliResult plot = Storesep("plot " + Path("one.h5") + " -o " + Path("one.svg"));
  ASSERT_EQ(plot.exit_code, 0) << plot.output;
  std::ostringstream svg;
  svg << std::ifstream(Path("one.svg")).rdbuf();
  std::size_t markers = 0;
  for (const char* mark : {"<circle", "l6,6 m0,-6"})
    for (std::size_t at = svg.str().find(mark); at != std::string::npos; at = svg.str().find(mark, at + 1))
      ++markers;
  EXPECT_EQ(markers, 5u + 2u);  // the cases and the legend's two swatches
  EXPECT_THAT(svg.str(), HasSubstr("miss distance, ft"));
  EXPECT_THAT(svg.str(), HasSubstr(">flight.mach<"));
}

// Were accepted (show, compare, plot) or exit 1 / exit 0 with NaN columns
// written (extend): records with a column taken out.
TEST_F(HardeningCli, ARecordMissingAColumnIsRefusedByEveryReader) {
  const CliResult run = Storesep("run " STORESEP_DATA_DIR "/decks/finned_store_2000lb.toml -o " +
                                 Path("whole.h5"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const CliResult fit = Storesep("fit " STORESEP_DATA_DIR "/grids/wing_pylon_grid.h5 --freestream " STORESEP_DATA_DIR
                                 "/grids/finned_store_free_air.h5 --folds 0 -o " + Path("model.h5"));
  ASSERT_EQ(fit.exit_code, 0) << fit.output;
  for (const char* column : {"x_e_ft", "theta_deg", "CN"}) {
    fs::copy_file(Path("whole.h5"), Path("cut.h5"), fs::copy_options::overwrite_existing);
    const hid_t file = H5Fopen(Path("cut.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(H5Ldelete(file, (std::string("/points/") + column).c_str(), H5P_DEFAULT), 0) << column;
    H5Fclose(file);
    for (const std::string& args :
         {"show " + Path("cut.h5"), "compare " + Path("whole.h5") + " " + Path("cut.h5"),
          "plot " + Path("cut.h5") + " -o " + Path("o.svg"),
          "extend " + Path("cut.h5") + " --model " + Path("model.h5") + " -o " + Path("o.h5")}) {
      const CliResult r = Storesep(args);
      EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
      EXPECT_THAT(r.output, HasSubstr(std::string("/points/") + column + " is missing")) << args;
    }
    EXPECT_FALSE(fs::exists(Path("o.svg")));
    EXPECT_FALSE(fs::exists(Path("o.h5")));
  }
}

/// The fuzzer's findings of tests/fuzz/crashes/NAME, one file each.
std::string FuzzFinding(const std::string& harness) {
  const fs::path dir = fs::path(STORESEP_DATA_DIR) / ".." / "tests" / "fuzz" / "crashes" / harness;
  for (const auto& entry : fs::directory_iterator(dir)) return entry.path().string();
  return "";
}

// The record fuzz finding crashed libhdf5 (1.10.8) itself under ASan: a
// checksum failure part-way through a dense group's links made H5Literate
// free a link table it had never filled (HDFGroup/hdf5 #5375); the damaged
// global heap of WriteFileWithADamagedGlobalHeap crashes it in any build
// where a reader takes the string with the file's own type. Every reader
// lists names in native order; every one but the record's has the file's
// structure walked in a child process first.
TEST_F(HardeningCli, AFileTheHdf5LibraryFailsOnIsRefusedByEveryReaderNamingIt) {
  const std::string heap = Path("heap.h5");
  ASSERT_TRUE(storesep::testing::WriteFileWithADamagedGlobalHeap(heap));
  const std::string deck = STORESEP_DATA_DIR "/decks/finned_store_2000lb.toml";
  const std::string grid = STORESEP_DATA_DIR "/grids/wing_pylon_grid.h5";
  const std::string free_air = STORESEP_DATA_DIR "/grids/finned_store_free_air.h5";
  const std::string model = Path("model.h5");
  const CliResult fit = Storesep("fit " + grid + " --freestream " + free_air + " --folds 0 -o " + model);
  ASSERT_EQ(fit.exit_code, 0) << fit.output;
  const CliResult run = Storesep("run " + deck + " -o " + Path("whole.h5"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const std::string whole = Path("whole.h5");
  std::vector<std::string> commands;
  // crosscheck tells a record from a deck by its extension.
  const std::string finding = Path("finding.h5");
  fs::copy_file(FuzzFinding("record_h5"), finding);
  // A record is read without the walk (core/src/record.cpp says why): its
  // reader's own checks refuse these two, naming the file and HDF5's reason.
  for (const std::string& bad : {finding, heap}) {
    for (const std::string& args :
         {"show " + bad, "compare " + whole + " " + bad, "plot " + bad + " -o " + Path("o.svg"),
          "crosscheck " + bad, "run " + deck + " --resume " + bad,
          "extend " + bad + " --model " + model + " -o " + Path("o.h5")}) {
      const CliResult r = Storesep(args);
      EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
      EXPECT_THAT(r.output, HasSubstr("trajectory record '" + bad + "'")) << args;
      EXPECT_THAT(r.output, HasSubstr("HDF5 says")) << args;
    }
  }
  for (const std::string& args :
       {"fit " + heap + " --freestream " + free_air + " --folds 0 -o " + Path("o.h5"),
        "fit " + grid + " --freestream " + heap + " --folds 0 -o " + Path("o.h5"),
        "extend " + whole + " --model " + heap + " -o " + Path("o.h5")}) {
    commands.push_back(args);
  }
  for (const std::string& args : commands) {
    const CliResult r = Storesep(args);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
    EXPECT_THAT(r.output, HasSubstr("damaged HDF5 file")) << args;
  }
  // The other harnesses' findings: damaged grid, model and sweep files.
  for (const auto& [args, file] : std::vector<std::pair<std::string, std::string>>{
           {"fit " + FuzzFinding("grid_h5") + " --freestream " + free_air + " --folds 0 -o " + Path("o.h5"),
            FuzzFinding("grid_h5")},
           {"extend " + whole + " --model " + FuzzFinding("model_h5") + " -o " + Path("o.h5"),
            FuzzFinding("model_h5")},
           {"plot " + FuzzFinding("sweep_h5") + " -o " + Path("o.svg"), FuzzFinding("sweep_h5")}}) {
    const CliResult r = Storesep(args);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
    EXPECT_THAT(r.output, HasSubstr(file)) << args;
  }
  EXPECT_FALSE(fs::exists(Path("o.svg")));
  EXPECT_FALSE(fs::exists(Path("o.h5")));
}

}  // namespace
