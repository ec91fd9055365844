#pragma once
// The HDF5 helpers every storesep file format uses (trajectory records, sweep
// results, grid sets): RAII handles, every call checked, error messages that
// name the file and carry HDF5's own detail, HDF5's error printing off while
// we call it. For the libraries' file code, not a user API.
#include <fmt/format.h>
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <new>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace storesep::core::hdf5 {

/// Turns HDF5's automatic error-stack printing off for the guard's lifetime and
/// restores the previous setting.
class QuietHdf5Errors {
 public:
  QuietHdf5Errors() {
    saved_ok_ = H5Eget_auto2(H5E_DEFAULT, &saved_func_, &saved_data_) >= 0;
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5Errors() {
    if (saved_ok_) H5Eset_auto2(H5E_DEFAULT, saved_func_, saved_data_);
  }
  QuietHdf5Errors(const QuietHdf5Errors&) = delete;
  QuietHdf5Errors& operator=(const QuietHdf5Errors&) = delete;

 private:
  H5E_auto2_t saved_func_ = nullptr;
  void* saved_data_ = nullptr;
  bool saved_ok_ = false;
};

/// The most specific message on HDF5's error stack, then clears the stack.
inline std::string TakeHdf5ErrorDetail() {
  std::string detail;
  auto walk = [](unsigned n, const H5E_error2_t* err, void* data) -> herr_t {
    if (n == 0 && err != nullptr && err->desc != nullptr) {
      *static_cast<std::string*>(data) = err->desc;
    }
    return 0;
  };
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walk, &detail);
  H5Eclear2(H5E_DEFAULT);
  return detail;
}

/// Builds the exception thrown for a failed HDF5 call: `make(message)`.
using ErrorFactory = std::function<void(const std::string& message)>;

/// Checks HDF5 results (negative = failure) and throws through a factory that
/// knows what kind of error the caller reports (std::runtime_error for the
/// writer, GridError for the reader).
class Checker {
 public:
  Checker(std::string path, std::string_view what, ErrorFactory raise)
      : path_(std::move(path)), what_(what), raise_(std::move(raise)) {}
  template <typename T>
  T operator()(T result, std::string_view operation) const {
    if (result < 0) Fail(operation);
    return result;
  }
  [[noreturn]] void Fail(std::string_view operation) const {
    const std::string detail = TakeHdf5ErrorDetail();
    raise_(fmt::format("{} failed{}{}", operation, detail.empty() ? "" : ": HDF5 says ", detail));
    throw std::logic_error("error factory returned");  // never reached
  }
  /// A file whose content is not what the reader expects (no HDF5 error
  /// behind it): the message as given.
  [[noreturn]] void Refuse(const std::string& message) const {
    raise_(message);
    throw std::logic_error("error factory returned");  // never reached
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::string what_;
  ErrorFactory raise_;
};

/// Owns one HDF5 identifier and closes it with the matching H5*close.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Handle() {
    if (id_ >= 0) closer_(id_);
  }
  Handle(Handle&& other) noexcept : id_(other.id_), closer_(other.closer_) { other.id_ = -1; }
  Handle& operator=(Handle&& other) noexcept {
    if (this != &other) {
      if (id_ >= 0) closer_(id_);
      id_ = other.id_;
      closer_ = other.closer_;
      other.id_ = -1;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;

  hid_t get() const { return id_; }
  /// Closes now and checks the result.
  void Close(const Checker& check, std::string_view operation) {
    if (id_ < 0) return;
    const hid_t id = id_;
    id_ = -1;
    check(closer_(id), operation);
  }

 private:
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

inline Handle File(hid_t id, const Checker& c, std::string_view op) {
  return {c(id, op), H5Fclose};
}
inline Handle Group(hid_t id, const Checker& c, std::string_view op) {
  return {c(id, op), H5Gclose};
}
inline Handle Dataset(hid_t id, const Checker& c, std::string_view op) {
  return {c(id, op), H5Dclose};
}
inline Handle Attribute(hid_t id, const Checker& c, std::string_view op) {
  return {c(id, op), H5Aclose};
}
inline Handle Space(hid_t id, const Checker& c, std::string_view op) {
  return {c(id, op), H5Sclose};
}
inline Handle Type(hid_t id, const Checker& c, std::string_view op) {
  return {c(id, op), H5Tclose};
}
inline Handle Plist(hid_t id, const Checker& c, std::string_view op) {
  return {c(id, op), H5Pclose};
}

/// Variable-length UTF-8 string type (what h5py and h5dump show as text): for
/// reading files written before storesep wrote fixed-length strings.
inline Handle VariableStringType(const Checker& c) {
  Handle type = Type(H5Tcopy(H5T_C_S1), c, "creating a string type");
  c(H5Tset_size(type.get(), H5T_VARIABLE), "creating a string type");
  c(H5Tset_cset(type.get(), H5T_CSET_UTF8), "creating a string type");
  return type;
}

/// File access properties of every storesep writer: the HDF5 1.10 file format,
/// whose metadata (superblock, object headers, group heaps and B-trees, chunk
/// indexes) carries checksums, so that a damaged byte there is an HDF5 error
/// rather than garbage the library follows (docs/hardening.md). Read by HDF5
/// 1.10 and later.
inline Handle ChecksummedFormatAccess(const Checker& c) {
  Handle fapl = Plist(H5Pcreate(H5P_FILE_ACCESS), c, "creating file access properties");
  c(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V110, H5F_LIBVER_V110),
    "requesting the HDF5 1.10 file format");
  return fapl;
}

/// A NUL-terminated UTF-8 string type of `bytes` bytes (at least 1). storesep
/// writes fixed-length strings only: variable-length ones live in the global
/// heap, which has no checksum, and a damaged reference into it crashes
/// libhdf5 (H5HG_read) instead of failing.
inline Handle FixedStringType(std::size_t bytes, const Checker& c) {
  Handle type = Type(H5Tcopy(H5T_C_S1), c, "creating a string type");
  c(H5Tset_size(type.get(), std::max<std::size_t>(bytes, 1)), "creating a string type");
  c(H5Tset_strpad(type.get(), H5T_STR_NULLTERM), "creating a string type");
  c(H5Tset_cset(type.get(), H5T_CSET_UTF8), "creating a string type");
  return type;
}

/// Strings packed for a FixedStringType as wide as the longest plus its NUL;
/// refuses a string holding NUL, which would come back shorter.
struct PackedStrings {
  std::size_t width = 1;
  std::string bytes;
};
inline PackedStrings PackStrings(const std::vector<std::string>& values, const Checker& c,
                                 std::string_view what) {
  PackedStrings packed;
  for (const std::string& v : values) {
    if (v.find('\0') != std::string::npos)
      c.Refuse(fmt::format("{} contains a NUL character, which HDF5 strings cannot hold", what));
    packed.width = std::max(packed.width, v.size() + 1);
  }
  packed.bytes.assign(values.size() * packed.width, '\0');
  for (std::size_t i = 0; i < values.size(); ++i) {
    std::copy(values[i].begin(), values[i].end(), packed.bytes.begin() + i * packed.width);
  }
  return packed;
}

inline void WriteStringAttribute(hid_t object, const std::string& name, const std::string& value,
                                 const Checker& c) {
  const std::string op = fmt::format("writing string attribute '{}'", name);
  const PackedStrings packed = PackStrings({value}, c, fmt::format("attribute '{}'", name));
  Handle type = FixedStringType(packed.width, c);
  Handle space = Space(H5Screate(H5S_SCALAR), c, op);
  Handle attr = Attribute(
      H5Acreate2(object, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), c, op);
  c(H5Awrite(attr.get(), type.get(), packed.bytes.data()), op);
  attr.Close(c, op);
}

/// Writes `values` as a fixed-length string dataset: one-dimensional, or a
/// scalar holding values[0] when `scalar`; `dcpl` its creation properties.
inline void WriteStringDataset(hid_t parent, const std::string& name,
                               const std::vector<std::string>& values, bool scalar, hid_t dcpl,
                               const Checker& c) {
  const std::string op = fmt::format("writing string dataset '{}'", name);
  if (scalar && values.size() != 1) throw std::logic_error(op + ": a scalar holds one string");
  const PackedStrings packed = PackStrings(values, c, fmt::format("dataset '{}'", name));
  Handle type = FixedStringType(packed.width, c);
  const hsize_t n = values.size();
  Handle space = Space(scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), c, op);
  Handle d = Dataset(
      H5Dcreate2(parent, name.c_str(), type.get(), space.get(), H5P_DEFAULT, dcpl, H5P_DEFAULT), c,
      op);
  if (n > 0) c(H5Dwrite(d.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, packed.bytes.data()), op);
  d.Close(c, op);
}

inline void WriteInt64Attribute(hid_t object, const std::string& name, std::int64_t value,
                                const Checker& c) {
  const std::string op = fmt::format("writing integer attribute '{}'", name);
  Handle space = Space(H5Screate(H5S_SCALAR), c, op);
  Handle attr = Attribute(
      H5Acreate2(object, name.c_str(), H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), c,
      op);
  c(H5Awrite(attr.get(), H5T_NATIVE_INT64, &value), op);
  attr.Close(c, op);
}

inline void WriteDoubleAttribute(hid_t object, const std::string& name, double value,
                                 const Checker& c) {
  const std::string op = fmt::format("writing real attribute '{}'", name);
  Handle space = Space(H5Screate(H5S_SCALAR), c, op);
  Handle attr = Attribute(
      H5Acreate2(object, name.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), c,
      op);
  c(H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, &value), op);
  attr.Close(c, op);
}

inline bool HasAttribute(hid_t object, const char* name, const Checker& c) {
  return c(H5Aexists(object, name), fmt::format("looking for attribute '{}'", name)) > 0;
}

inline bool HasLink(hid_t group, const char* name, const Checker& c) {
  return c(H5Lexists(group, name, H5P_DEFAULT), fmt::format("looking for '{}'", name)) > 0;
}

namespace detail {
struct CollectedNames {
  std::vector<std::string>* names;
  bool failed = false;
};
inline herr_t AddName(const char* name, void* data) {
  auto* out = static_cast<CollectedNames*>(data);
  try {
    out->names->emplace_back(name);
    return 0;
  } catch (...) {
    out->failed = true;  // Never let a C++ exception cross HDF5's C frames.
    return -1;
  }
}
inline herr_t AddLinkName(hid_t, const char* name, const H5L_info_t*, void* data) {
  return AddName(name, data);
}
inline herr_t AddAttributeName(hid_t, const char* name, const H5A_info_t*, void* data) {
  return AddName(name, data);
}
}  // namespace detail

/// The names of a group's links (`links`) or an object's attributes by
/// `index`; false when HDF5 fails (its error left on the stack) or the index
/// is not kept. HDF5 is asked for its native order, and names are sorted
/// here: libhdf5 1.10.8's sorted iteration of a dense link or attribute
/// table, on failing part-way, frees entries it never filled (HDFGroup/hdf5
/// #5375; docs/hardening.md). By creation order, native order is the
/// index's own where the order is indexed (storesep's record and grid
/// writers), else the order of the link or attribute messages (creation
/// order unless members were deleted), or hash order for a dense group
/// without that index.
inline bool ListNames(hid_t object, bool links, H5_index_t index,
                      std::vector<std::string>* names) {
  detail::CollectedNames collected{names};
  hsize_t position = 0;
  names->clear();
  const herr_t status =
      links ? H5Literate(object, index, H5_ITER_NATIVE, &position, detail::AddLinkName, &collected)
            : H5Aiterate2(object, index, H5_ITER_NATIVE, &position, detail::AddAttributeName,
                          &collected);
  if (collected.failed) throw std::bad_alloc();
  if (status < 0) return false;
  if (index == H5_INDEX_NAME) std::sort(names->begin(), names->end());
  return true;
}

/// The most any one dataset or attribute read may allocate: a damaged file
/// can claim any extent, and a read must not allocate without limit.
inline constexpr std::uint64_t kMaxReadBytes = std::uint64_t{1} << 30;

/// Elements of a dataspace, after checking that `element_bytes` each stay
/// within kMaxReadBytes.
inline std::size_t CheckedElements(hid_t space, std::size_t element_bytes, const Checker& c,
                                   std::string_view op) {
  const hssize_t n = c(H5Sget_simple_extent_npoints(space), op);
  if (element_bytes == 0) c.Refuse(fmt::format("{}: elements of size 0", op));
  if (static_cast<std::uint64_t>(n) > kMaxReadBytes / element_bytes) {
    c.Refuse(fmt::format("{}: {} elements of {} bytes exceed the {} bytes a read may take", op, n,
                       element_bytes, kMaxReadBytes));
  }
  return static_cast<std::size_t>(n);
}

/// Reads every element of a string attribute or dataset (fixed or variable
/// length, the file's type checked first: reading another type as strings
/// would hand back pointers that are not) through `read(mem_type, buffer)`,
/// H5Aread or H5Dread bound to the object.
template <typename ReadFn>
std::vector<std::string> ReadStringElements(hid_t file_type, hid_t space, ReadFn read,
                                            const Checker& c, std::string_view op) {
  if (H5Tget_class(file_type) != H5T_STRING) c.Refuse(fmt::format("{}: not a string", op));
  std::vector<std::string> out;
  if (c(H5Tis_variable_str(file_type), op) > 0) {
    const std::size_t n = CheckedElements(space, sizeof(char*), c, op);
    Handle mem_type = VariableStringType(c);
    std::vector<char*> text(n, nullptr);
    if (n > 0) c(read(mem_type.get(), text.data()), op);
    out.reserve(n);
    for (const char* t : text) out.emplace_back(t != nullptr ? t : "");
    if (n > 0) c(H5Dvlen_reclaim(mem_type.get(), space, H5P_DEFAULT, text.data()), op);
    return out;
  }
  const std::size_t size = H5Tget_size(file_type);
  const std::size_t n = CheckedElements(space, size, c, op);
  const H5T_str_t pad = H5Tget_strpad(file_type);
  if (pad == H5T_STR_ERROR) c.Fail(op);
  Handle mem_type = Type(H5Tcopy(file_type), c, op);
  std::string buffer(n * size, '\0');
  if (n > 0) c(read(mem_type.get(), buffer.data()), op);
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::string s = buffer.substr(i * size, size);
    if (pad == H5T_STR_SPACEPAD) {
      s.erase(s.find_last_not_of(' ') + 1);
    } else {
      s.resize(std::strlen(s.c_str()));  // NULLTERM, NULLPAD: up to the first NUL
    }
    out.push_back(std::move(s));
  }
  return out;
}

/// Reads a scalar string attribute (fixed or variable length).
inline std::string ReadStringAttribute(hid_t object, const std::string& name, const Checker& c) {
  const std::string op = fmt::format("reading string attribute '{}'", name);
  Handle attr = Attribute(H5Aopen(object, name.c_str(), H5P_DEFAULT), c, op);
  Handle type = Type(H5Aget_type(attr.get()), c, op);
  Handle space = Space(H5Aget_space(attr.get()), c, op);
  std::vector<std::string> v = ReadStringElements(
      type.get(), space.get(),
      [&](hid_t mem_type, void* buffer) { return H5Aread(attr.get(), mem_type, buffer); }, c, op);
  if (v.size() != 1) c.Refuse(op + ": not a single string");
  return std::move(v.front());
}

/// Reads a string dataset whole (any rank, in storage order).
inline std::vector<std::string> ReadStringDataset(hid_t parent, const std::string& name,
                                                  const Checker& c) {
  const std::string op = fmt::format("reading string dataset '{}'", name);
  Handle d = Dataset(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), c, op);
  Handle type = Type(H5Dget_type(d.get()), c, op);
  Handle space = Space(H5Dget_space(d.get()), c, op);
  return ReadStringElements(
      type.get(), space.get(),
      [&](hid_t mem_type, void* buffer) {
        return H5Dread(d.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer);
      },
      c, op);
}

/// Reads a dataset holding one string.
inline std::string ReadTextDataset(hid_t parent, const std::string& name, const Checker& c) {
  std::vector<std::string> v = ReadStringDataset(parent, name, c);
  if (v.size() != 1) c.Refuse(fmt::format("reading dataset '{}': not a single string", name));
  return std::move(v.front());
}

/// What a datatype class holds, for messages.
inline const char* ClassName(H5T_class_t cls) {
  switch (cls) {
    case H5T_INTEGER:
      return "integer";
    case H5T_FLOAT:
      return "floating-point";
    case H5T_STRING:
      return "string";
    case H5T_COMPOUND:
      return "compound";
    default:
      return "non-numeric";
  }
}

/// Reads a numeric dataset whole as `T` (double or std::int64_t: a real
/// dataset read as integers is refused, not truncated), its extent in *dims
/// if given. Checks the class, the rank (at most `max_rank`) and the size.
template <typename T>
std::vector<T> ReadNumericDataset(hid_t parent, const std::string& name, const Checker& c,
                                  int max_rank = 1, std::vector<hsize_t>* dims = nullptr) {
  static_assert(std::is_same_v<T, double> || std::is_same_v<T, std::int64_t>);
  const std::string op = fmt::format("reading dataset '{}'", name);
  Handle d = Dataset(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), c, op);
  Handle type = Type(H5Dget_type(d.get()), c, op);
  const H5T_class_t cls = H5Tget_class(type.get());
  if (std::is_same_v<T, double> ? (cls != H5T_FLOAT && cls != H5T_INTEGER) : cls != H5T_INTEGER)
    c.Refuse(fmt::format("{}: not numeric ({} data, {} expected)", op, ClassName(cls),
                         std::is_same_v<T, double> ? "numbers" : "integers"));
  Handle space = Space(H5Dget_space(d.get()), c, op);
  const int rank = c(H5Sget_simple_extent_ndims(space.get()), op);
  if (rank > max_rank) c.Refuse(fmt::format("{}: rank {}, at most {} expected", op, rank, max_rank));
  if (dims != nullptr) {
    dims->assign(static_cast<std::size_t>(rank), 0);
    c(H5Sget_simple_extent_dims(space.get(), dims->data(), nullptr), op);
  }
  std::vector<T> v(CheckedElements(space.get(), sizeof(T), c, op));
  const hid_t mem = std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE : H5T_NATIVE_INT64;
  if (!v.empty()) c(H5Dread(d.get(), mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), op);
  return v;
}

/// Reads a numeric attribute holding one value as `T` (double or
/// std::int64_t: a real read as an integer is refused, not truncated). One
/// value: H5Aread writes as many elements as the attribute holds.
template <typename T>
T ReadNumericAttribute(hid_t object, const std::string& name, const Checker& c) {
  static_assert(std::is_same_v<T, double> || std::is_same_v<T, std::int64_t>);
  constexpr bool kReal = std::is_same_v<T, double>;
  const std::string op = fmt::format("reading {} attribute '{}'", kReal ? "real" : "integer", name);
  Handle attr = Attribute(H5Aopen(object, name.c_str(), H5P_DEFAULT), c, op);
  Handle type = Type(H5Aget_type(attr.get()), c, op);
  const H5T_class_t cls = H5Tget_class(type.get());
  if (kReal ? (cls != H5T_FLOAT && cls != H5T_INTEGER) : cls != H5T_INTEGER)
    c.Refuse(fmt::format("{}: not {}", op, kReal ? "a number" : "an integer"));
  Handle space = Space(H5Aget_space(attr.get()), c, op);
  if (CheckedElements(space.get(), sizeof(T), c, op) != 1) c.Refuse(op + ": not a single value");
  T value{};
  c(H5Aread(attr.get(), kReal ? H5T_NATIVE_DOUBLE : H5T_NATIVE_INT64, &value), op);
  return value;
}

inline std::int64_t ReadInt64Attribute(hid_t object, const std::string& name, const Checker& c) {
  return ReadNumericAttribute<std::int64_t>(object, name, c);
}

inline double ReadDoubleAttribute(hid_t object, const std::string& name, const Checker& c) {
  return ReadNumericAttribute<double>(object, name, c);
}

/// Refuses a value of `values` (read from `name`) that is not finite or
/// beyond +/-`limit`, naming the element: NaN or 1e300 in a file is damage,
/// and a NaN cast to an integer is undefined behaviour.
inline void RequireWithin(const std::vector<double>& values, std::string_view name, double limit,
                          const Checker& c) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!(std::abs(values[i]) <= limit)) {
      c.Refuse(fmt::format("'{}' element {}: {:.6g}, finite and within +/-{:.6g} expected", name, i,
                           values[i], limit));
    }
  }
}

/// A whole number in [lo, hi] read as a double (a count or an enumeration
/// stored among reals), refused otherwise: casting a NaN or an out-of-range
/// double to an integer is undefined behaviour.
inline double RequireWhole(double value, std::string_view name, double lo, double hi,
                           const Checker& c) {
  if (!(value >= lo && value <= hi && value == std::floor(value))) {
    c.Refuse(fmt::format("'{}': {:.6g}, a whole number in [{:.6g}, {:.6g}] expected", name, value,
                         lo, hi));
  }
  return value;
}

/// Reads attribute `name` as `T` (std::string, double or std::int64_t),
/// refusing a missing one by name.
template <typename T>
T ReadAttribute(hid_t object, const std::string& name, const Checker& c) {
  if (!HasAttribute(object, name.c_str(), c)) c.Refuse(fmt::format("attribute '{}' is missing", name));
  if constexpr (std::is_same_v<T, std::string>) {
    return ReadStringAttribute(object, name, c);
  } else {
    return ReadNumericAttribute<T>(object, name, c);
  }
}

}  // namespace storesep::core::hdf5
