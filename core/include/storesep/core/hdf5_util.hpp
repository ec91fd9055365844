#pragma once
// The HDF5 helpers every storesep file format uses (trajectory records, sweep
// results, grid sets): RAII handles, every call checked, error messages that
// name the file and carry HDF5's own detail, HDF5's error printing off while
// we call it. For the libraries' file code, not a user API.
#include <fmt/format.h>
#include <hdf5.h>

#include <cstdint>
#include <cstring>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>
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

/// Variable-length UTF-8 string type (what h5py and h5dump show as text).
inline Handle VariableStringType(const Checker& c) {
  Handle type = Type(H5Tcopy(H5T_C_S1), c, "creating a string type");
  c(H5Tset_size(type.get(), H5T_VARIABLE), "creating a string type");
  c(H5Tset_cset(type.get(), H5T_CSET_UTF8), "creating a string type");
  return type;
}

inline void WriteStringAttribute(hid_t object, const std::string& name, const std::string& value,
                                 const Checker& c) {
  if (value.find('\0') != std::string::npos) {
    throw std::invalid_argument(fmt::format(
        "grid file '{}': attribute '{}' contains a NUL character, which HDF5 strings cannot hold",
        c.path(), name));
  }
  const std::string op = fmt::format("writing string attribute '{}'", name);
  Handle type = VariableStringType(c);
  Handle space = Space(H5Screate(H5S_SCALAR), c, op);
  Handle attr = Attribute(
      H5Acreate2(object, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), c, op);
  const char* text = value.c_str();
  c(H5Awrite(attr.get(), type.get(), &text), op);
  attr.Close(c, op);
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

/// Reads a scalar string attribute (fixed or variable length).
inline std::string ReadStringAttribute(hid_t object, const std::string& name, const Checker& c) {
  const std::string op = fmt::format("reading string attribute '{}'", name);
  Handle attr = Attribute(H5Aopen(object, name.c_str(), H5P_DEFAULT), c, op);
  Handle type = Type(H5Aget_type(attr.get()), c, op);
  Handle space = Space(H5Aget_space(attr.get()), c, op);
  if (H5Tget_class(type.get()) != H5T_STRING) c.Fail(op + ": not a string");
  if (c(H5Sget_simple_extent_npoints(space.get()), op) != 1) c.Fail(op + ": not a single string");
  if (c(H5Tis_variable_str(type.get()), op) > 0) {
    Handle mem_type = VariableStringType(c);
    char* text = nullptr;
    c(H5Aread(attr.get(), mem_type.get(), &text), op);
    std::string value = text != nullptr ? std::string(text) : std::string();
    c(H5Dvlen_reclaim(mem_type.get(), space.get(), H5P_DEFAULT, &text), op);
    return value;
  }
  const std::size_t size = H5Tget_size(type.get());
  if (size == 0) c.Fail(op);
  std::string buffer(size, '\0');
  c(H5Aread(attr.get(), type.get(), buffer.data()), op);
  if (H5Tget_strpad(type.get()) == H5T_STR_SPACEPAD) {
    buffer.erase(buffer.find_last_not_of(' ') + 1);
  } else {
    buffer.resize(std::strlen(buffer.c_str()));
  }
  return buffer;
}

inline std::int64_t ReadInt64Attribute(hid_t object, const std::string& name, const Checker& c) {
  const std::string op = fmt::format("reading integer attribute '{}'", name);
  Handle attr = Attribute(H5Aopen(object, name.c_str(), H5P_DEFAULT), c, op);
  Handle type = Type(H5Aget_type(attr.get()), c, op);
  if (H5Tget_class(type.get()) != H5T_INTEGER) c.Fail(op + ": not an integer");
  std::int64_t value = 0;
  c(H5Aread(attr.get(), H5T_NATIVE_INT64, &value), op);
  return value;
}

inline double ReadDoubleAttribute(hid_t object, const std::string& name, const Checker& c) {
  const std::string op = fmt::format("reading real attribute '{}'", name);
  Handle attr = Attribute(H5Aopen(object, name.c_str(), H5P_DEFAULT), c, op);
  Handle type = Type(H5Aget_type(attr.get()), c, op);
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls != H5T_FLOAT && cls != H5T_INTEGER) c.Fail(op + ": not a number");
  double value = 0.0;
  c(H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &value), op);
  return value;
}

}  // namespace storesep::core::hdf5
