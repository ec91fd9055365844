// The byte encoding of snapshots (snapshot_codec.hpp). Layout: "SSNP", the
// version (u32), then three sections (reals, integers, strings), each a u32
// count of entries; an entry is its name (u32 length, bytes) and its value:
// reals a u64 count and that many f64, integers one i64, strings a u32
// length and bytes. All little-endian.
#include "storesep/core/snapshot_codec.hpp"

#include <fmt/format.h>

#include <bit>
#include <cstring>
#include <limits>

namespace storesep::core {

namespace {

static_assert(std::endian::native == std::endian::little,
              "the snapshot encoding copies native words as little-endian");

constexpr std::uint8_t kMagic[4] = {'S', 'S', 'N', 'P'};
/// No key or string of a snapshot comes near this; a larger length is damage.
constexpr std::uint32_t kMaxTextBytes = 1u << 20;

class Writer {
 public:
  template <typename T>
  void Put(T value) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
    out_.insert(out_.end(), p, p + sizeof(T));
  }
  void Text(const std::string& s) {
    if (s.size() > kMaxTextBytes) {
      throw std::invalid_argument(fmt::format("snapshot text of {} bytes is too long", s.size()));
    }
    Put(static_cast<std::uint32_t>(s.size()));
    out_.insert(out_.end(), s.begin(), s.end());
  }
  void Bytes(const std::uint8_t* p, std::size_t n) { out_.insert(out_.end(), p, p + n); }
  std::vector<std::uint8_t> Take() { return std::move(out_); }

 private:
  std::vector<std::uint8_t> out_;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> in) : in_(in) {}
  template <typename T>
  T Get(const char* what) {
    Need(sizeof(T), what);
    T value;
    std::memcpy(&value, in_.data() + at_, sizeof(T));
    at_ += sizeof(T);
    return value;
  }
  std::string Text(const char* what) {
    const auto n = Get<std::uint32_t>(what);
    if (n > kMaxTextBytes) Bad(fmt::format("{} claims {} bytes", what, n));
    Need(n, what);
    std::string s(reinterpret_cast<const char*>(in_.data() + at_), n);
    at_ += n;
    return s;
  }
  void Need(std::size_t n, const char* what) const {
    if (in_.size() - at_ < n) {
      Bad(fmt::format("truncated in {} (byte {} of {})", what, at_, in_.size()));
    }
  }
  bool AtEnd() const { return at_ == in_.size(); }
  [[noreturn]] static void Bad(const std::string& why) {
    throw SnapshotFormatError("snapshot encoding: " + why);
  }

 private:
  std::span<const std::uint8_t> in_;
  std::size_t at_ = 0;
};

template <typename Map>
void RequireNew(const Map& map, const std::string& key) {
  if (map.count(key) != 0) Reader::Bad(fmt::format("key '{}' appears twice", key));
}

}  // namespace

std::vector<std::uint8_t> EncodeSnapshot(const StateSnapshot& s) {
  Writer w;
  w.Bytes(kMagic, sizeof kMagic);
  w.Put(kSnapshotEncodingVersion);
  w.Put(static_cast<std::uint32_t>(s.reals.size()));
  for (const auto& [name, values] : s.reals) {
    w.Text(name);
    w.Put(static_cast<std::uint64_t>(values.size()));
    w.Bytes(reinterpret_cast<const std::uint8_t*>(values.data()), values.size() * sizeof(double));
  }
  w.Put(static_cast<std::uint32_t>(s.integers.size()));
  for (const auto& [name, value] : s.integers) {
    w.Text(name);
    w.Put(value);
  }
  w.Put(static_cast<std::uint32_t>(s.strings.size()));
  for (const auto& [name, value] : s.strings) {
    w.Text(name);
    w.Text(value);
  }
  return w.Take();
}

StateSnapshot DecodeSnapshot(std::span<const std::uint8_t> bytes) {
  Reader r(bytes);
  r.Need(sizeof kMagic, "the magic");
  if (std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0) Reader::Bad("no 'SSNP' magic");
  r.Get<std::uint32_t>("the magic");
  const auto version = r.Get<std::uint32_t>("the version");
  if (version != kSnapshotEncodingVersion) {
    Reader::Bad(fmt::format("version {}, but this build reads version {}", version,
                            kSnapshotEncodingVersion));
  }
  StateSnapshot s;
  const auto n_reals = r.Get<std::uint32_t>("the count of real arrays");
  for (std::uint32_t i = 0; i < n_reals; ++i) {
    std::string name = r.Text("a real array's name");
    RequireNew(s.reals, name);
    const auto n = r.Get<std::uint64_t>("a real array's length");
    if (n > bytes.size() / sizeof(double)) Reader::Bad(fmt::format("'{}' claims {} values", name, n));
    std::vector<double> values(static_cast<std::size_t>(n));
    for (double& v : values) v = r.Get<double>("a real array");
    s.reals.emplace(std::move(name), std::move(values));
  }
  const auto n_integers = r.Get<std::uint32_t>("the count of integers");
  for (std::uint32_t i = 0; i < n_integers; ++i) {
    std::string name = r.Text("an integer's name");
    RequireNew(s.integers, name);
    s.integers.emplace(std::move(name), r.Get<std::int64_t>("an integer"));
  }
  const auto n_strings = r.Get<std::uint32_t>("the count of strings");
  for (std::uint32_t i = 0; i < n_strings; ++i) {
    std::string name = r.Text("a string's name");
    RequireNew(s.strings, name);
    s.strings.emplace(std::move(name), r.Text("a string"));
  }
  if (!r.AtEnd()) Reader::Bad("bytes after the last section");
  return s;
}

const std::vector<double>& SnapshotReals(const StateSnapshot& s, const std::string& key,
                                         std::size_t size, std::string_view owner) {
  const auto it = s.reals.find(key);
  if (it == s.reals.end() || (size > 0 && it->second.size() != size)) {
    throw std::runtime_error(fmt::format("snapshot lacks {} '{}' ({} values): not its snapshot",
                                         owner, key, size));
  }
  return it->second;
}

std::int64_t SnapshotInteger(const StateSnapshot& s, const std::string& key,
                             std::string_view owner) {
  const auto it = s.integers.find(key);
  if (it == s.integers.end())
    throw std::runtime_error(fmt::format("snapshot lacks {} '{}': not its snapshot", owner, key));
  return it->second;
}

std::uint64_t SnapshotChecksum(std::span<const std::uint8_t> bytes) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::uint8_t b : bytes) {
    h ^= b;
    h *= 0x100000001b3ull;
  }
  return h;
}

}  // namespace storesep::core
