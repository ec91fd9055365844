// libFuzzer harness (issue 18), structure-aware: the fuzzer's bytes are a
// short list of edits applied through the HDF5 API to a valid storesep file
// (tests/fuzz/seeds: a record, a grid set, a model file, a sweep result), and
// the edited file goes to its reader. Byte-level damage mostly meets HDF5's
// checksums; edits made through HDF5 leave a well-formed file whose content
// is wrong (another type, shape or value, a part missing), which is what
// storesep's own checks must refuse (docs/hardening.md).
//
// Input: byte 0 picks the seed; then edits of an operation byte, a target
// byte and operands, while bytes last (at most kMaxEdits).
#include <hdf5.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "hdf5_fuzz.hpp"
#include "storesep/core/hdf5_util.hpp"

namespace {

namespace hdf5 = storesep::core::hdf5;
using hdf5::Handle;

constexpr int kMaxEdits = 8;
constexpr hsize_t kMaxEditedElements = 1 << 16;

struct Seed {
  const char* file;
  void (*read)(const std::string&);
};
const std::array<Seed, 4> kSeeds = {{{"record.h5", storesep::fuzz::ReadRecord},
                                     {"grid.h5", storesep::fuzz::ReadGrid},
                                     {"model.h5", storesep::fuzz::ReadModel},
                                     {"sweep_result.h5", storesep::fuzz::ReadSweepResult}}};

/// The fuzzer's bytes, consumed front to back; zeros once they run out.
class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  bool empty() const { return at_ >= size_; }
  std::uint8_t Next() { return at_ < size_ ? data_[at_++] : 0; }
  /// A value that probes a check: NaN, infinities, huge, negative, fractional,
  /// beyond 2^53, or eight bytes taken as a double.
  double Real() {
    static constexpr std::array<double, 11> kSpecial = {
        std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
        -std::numeric_limits<double>::infinity(), 1e300, -1.0, 0.0, 0.5, 1e9, 9007199254740993.0,
        -0.0, 7.0};
    const std::uint8_t pick = Next();
    if (pick < 2 * kSpecial.size()) return kSpecial[pick % kSpecial.size()];
    std::uint64_t bits = 0;
    for (int i = 0; i < 8; ++i) bits = bits << 8 | Next();
    double x;
    std::memcpy(&x, &bits, sizeof x);
    return x;
  }
  std::string Text() {
    std::string s(Next() % 12, 'a');
    for (char& ch : s) ch = static_cast<char>(Next() % 95 + 32);
    return s;
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t at_ = 0;
};

/// Every object of the file by path ("." the root), and which are datasets.
struct Objects {
  std::vector<std::string> paths{"."};
  std::vector<bool> dataset{false};
};

Objects ListObjects(hid_t file, const hdf5::Checker& c) {
  Objects objects;
  auto visit = [](hid_t, const char* name, const H5L_info_t* info, void* data) -> herr_t {
    if (info->type != H5L_TYPE_HARD) return 0;
    auto* out = static_cast<Objects*>(data);
    out->paths.emplace_back(name);
    out->dataset.push_back(false);
    return 0;
  };
  c(H5Lvisit(file, H5_INDEX_NAME, H5_ITER_INC, visit, &objects), "listing objects");
  for (std::size_t i = 1; i < objects.paths.size(); ++i) {
    const Handle o(c(H5Oopen(file, objects.paths[i].c_str(), H5P_DEFAULT), "opening"), H5Oclose);
    objects.dataset[i] = H5Iget_type(o.get()) == H5I_DATASET;
  }
  return objects;
}

/// A dataspace of rank 0-2, each extent 0-4.
Handle EditedSpace(Bytes& in, const hdf5::Checker& c) {
  const int rank = in.Next() % 3;
  if (rank == 0) return hdf5::Space(H5Screate(H5S_SCALAR), c, "a space");
  std::array<hsize_t, 2> dims{};
  for (int d = 0; d < rank; ++d) dims[d] = in.Next() % 5;
  return hdf5::Space(H5Screate_simple(rank, dims.data(), nullptr), c, "a space");
}

/// Values of a new attribute or dataset: int64, double, a fixed-length or a
/// variable-length string, one per element of `space`.
struct Values {
  Handle file_type;
  hid_t memory_type = -1;
  std::vector<std::int64_t> ints;
  std::vector<double> reals;
  std::string fixed;
  std::vector<std::string> texts;
  std::vector<const char*> pointers;
  const void* data() const {
    if (!ints.empty()) return ints.data();
    if (!reals.empty()) return reals.data();
    if (!pointers.empty()) return pointers.data();
    return fixed.data();
  }
};

Values EditedValues(Bytes& in, hid_t space, const hdf5::Checker& c) {
  const auto n = static_cast<std::size_t>(c(H5Sget_simple_extent_npoints(space), "counting"));
  Values v;
  switch (in.Next() % 4) {
    case 0:
      v.file_type = hdf5::Type(H5Tcopy(H5T_STD_I64LE), c, "a type");
      v.memory_type = H5T_NATIVE_INT64;
      for (std::size_t i = 0; i < n; ++i) v.ints.push_back(static_cast<std::int8_t>(in.Next()));
      break;
    case 1:
      v.file_type = hdf5::Type(H5Tcopy(H5T_IEEE_F64LE), c, "a type");
      v.memory_type = H5T_NATIVE_DOUBLE;
      for (std::size_t i = 0; i < n; ++i) v.reals.push_back(in.Real());
      break;
    case 2: {
      const std::size_t width = in.Next() % 16 + 1;
      v.file_type = hdf5::FixedStringType(width, c);
      v.memory_type = v.file_type.get();
      v.fixed.assign(n * width, '\0');
      for (std::size_t i = 0; i < n; ++i) {
        const std::string t = in.Text();
        std::copy_n(t.begin(), std::min(t.size(), width), v.fixed.begin() + i * width);
      }
      break;
    }
    default:
      v.file_type = hdf5::VariableStringType(c);
      v.memory_type = v.file_type.get();
      for (std::size_t i = 0; i < n; ++i) v.texts.push_back(in.Text());
      for (const std::string& t : v.texts) v.pointers.push_back(t.c_str());
      break;
  }
  return v;
}

std::string AttributeName(hid_t object, hsize_t index, const hdf5::Checker& c) {
  std::array<char, 256> name{};
  c(H5Aget_name_by_idx(object, ".", H5_INDEX_NAME, H5_ITER_INC, index, name.data(), name.size(),
                       H5P_DEFAULT),
    "naming an attribute");
  return name.data();
}

/// Replaces the attribute `name` (or adds it) with new values.
void WriteAttribute(hid_t object, const std::string& name, Bytes& in, const hdf5::Checker& c) {
  if (hdf5::HasAttribute(object, name.c_str(), c)) c(H5Adelete(object, name.c_str()), "deleting");
  const Handle space = EditedSpace(in, c);
  const Values v = EditedValues(in, space.get(), c);
  const Handle a = hdf5::Attribute(
      H5Acreate2(object, name.c_str(), v.file_type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
      c, "creating an attribute");
  c(H5Awrite(a.get(), v.memory_type, v.data()), "writing an attribute");
}

/// Replaces the dataset at `path` with one of another type, shape or values.
void WriteDataset(hid_t file, const std::string& path, Bytes& in, const hdf5::Checker& c) {
  c(H5Ldelete(file, path.c_str(), H5P_DEFAULT), "deleting");
  const Handle space = EditedSpace(in, c);
  const Values v = EditedValues(in, space.get(), c);
  const Handle d = hdf5::Dataset(H5Dcreate2(file, path.c_str(), v.file_type.get(), space.get(),
                                            H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                                 c, "creating a dataset");
  c(H5Dwrite(d.get(), v.memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), "writing");
}

/// Sets one element of a numeric dataset to a probing value, the rest kept.
void PokeDataset(hid_t file, const std::string& path, Bytes& in, const hdf5::Checker& c) {
  const Handle d = hdf5::Dataset(H5Dopen2(file, path.c_str(), H5P_DEFAULT), c, "opening");
  const Handle type = hdf5::Type(H5Dget_type(d.get()), c, "typing");
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls != H5T_FLOAT && cls != H5T_INTEGER) return;
  const Handle space = hdf5::Space(H5Dget_space(d.get()), c, "a space");
  const hssize_t n = c(H5Sget_simple_extent_npoints(space.get()), "counting");
  if (n <= 0 || static_cast<hsize_t>(n) > kMaxEditedElements) return;
  std::vector<double> v(static_cast<std::size_t>(n));
  c(H5Dread(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), "reading");
  const std::size_t at = (std::size_t{in.Next()} << 8 | in.Next()) % v.size();
  v[at] = in.Real();
  if (cls == H5T_INTEGER) v[at] = std::isfinite(v[at]) ? std::clamp(v[at], -1e18, 1e18) : 0.0;
  c(H5Dwrite(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), "writing");
}

/// One edit; false when the bytes are spent.
bool Edit(hid_t file, Bytes& in, const hdf5::Checker& c) {
  if (in.empty()) return false;
  const std::uint8_t op = in.Next() % 5;
  const Objects objects = ListObjects(file, c);
  const std::size_t target = in.Next() % objects.paths.size();
  const std::string& path = objects.paths[target];
  const Handle object(c(H5Oopen(file, path.c_str(), H5P_DEFAULT), "opening"), H5Oclose);
  H5O_info_t info;
  c(H5Oget_info2(object.get(), &info, H5O_INFO_NUM_ATTRS), "inspecting");
  switch (op) {
    case 0:  // an attribute deleted
      if (info.num_attrs > 0) {
        c(H5Adelete_by_idx(object.get(), ".", H5_INDEX_NAME, H5_ITER_INC,
                           in.Next() % info.num_attrs, H5P_DEFAULT),
          "deleting an attribute");
      }
      break;
    case 1:  // an attribute replaced, or one of the names storesep reads added
      if (info.num_attrs > 0) {
        WriteAttribute(object.get(), AttributeName(object.get(), in.Next() % info.num_attrs, c),
                       in, c);
      } else {
        WriteAttribute(object.get(), in.Next() % 2 ? "units" : "format", in, c);
      }
      break;
    case 2:  // an object deleted
      if (target != 0) c(H5Ldelete(file, path.c_str(), H5P_DEFAULT), "deleting an object");
      break;
    case 3:  // a dataset replaced
      if (objects.dataset[target]) WriteDataset(file, path, in, c);
      break;
    default:  // a value changed
      if (objects.dataset[target]) PokeDataset(file, path, in, c);
      break;
  }
  return true;
}

std::vector<char> SeedBytes(const char* name) {
  std::ifstream in(std::string(STORESEP_FUZZ_SEED_DIR "/") + name, std::ios::binary);
  if (!in) throw std::logic_error(std::string("fuzz harness: no seed file ") + name);
  return {std::istreambuf_iterator<char>(in), {}};
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::array<std::vector<char>, 4> kSeedBytes = {
      SeedBytes(kSeeds[0].file), SeedBytes(kSeeds[1].file), SeedBytes(kSeeds[2].file),
      SeedBytes(kSeeds[3].file)};
  Bytes in(data, size);
  const std::size_t kind = in.Next() % kSeeds.size();
  const std::vector<char>& seed = kSeedBytes[kind];
  const storesep::fuzz::BytesFile file(reinterpret_cast<const std::uint8_t*>(seed.data()),
                                       seed.size(), "edited.h5");
  {
    // The edits are the harness's own work: an HDF5 error there (an edit the
    // library refuses) ends the edits, the file as far as it got.
    const hdf5::QuietHdf5Errors quiet;
    const hdf5::Checker c(file.path(), "editing", [](const std::string& m) {
      throw std::invalid_argument(m);
    });
    try {
      const Handle fapl = hdf5::ChecksummedFormatAccess(c);
      Handle f = hdf5::File(H5Fopen(file.path().c_str(), H5F_ACC_RDWR, fapl.get()), c, "opening");
      try {
        for (int i = 0; i < kMaxEdits && Edit(f.get(), in, c); ++i) {
        }
      } catch (const std::invalid_argument&) {
      }
      f.Close(c, "closing");
    } catch (const std::invalid_argument&) {
    }
  }
  kSeeds[kind].read(file.path());
  return 0;
}
