#pragma once
// The byte encoding of a StateSnapshot that a record's /snapshots table holds
// per point (docs/file-formats.md, "Per-point snapshots"): self-describing
// (every key named), versioned, with a checksum, so that a row that a kill
// left half written is recognised and refused rather than resumed from.
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "storesep/core/record.hpp"

namespace storesep::core {

/// Version of the encoding (its first word after the magic).
inline constexpr std::uint32_t kSnapshotEncodingVersion = 1;

/// A snapshot that cannot be decoded (truncated, another version, a key
/// twice); the message says which.
class SnapshotFormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The snapshot as bytes (little-endian; doubles by their bits, so the
/// decoded snapshot is bit-identical).
std::vector<std::uint8_t> EncodeSnapshot(const StateSnapshot& snapshot);

/// The inverse of EncodeSnapshot. Throws SnapshotFormatError.
StateSnapshot DecodeSnapshot(std::span<const std::uint8_t> bytes);

/// The reals at `key` (exactly `size` of them; any number if `size` is 0) and
/// the integer at `key`, for a driver restoring its own keys. Throw
/// std::runtime_error naming the key and `owner` ("the rig session's") if the
/// snapshot lacks them: it is not that driver's snapshot.
const std::vector<double>& SnapshotReals(const StateSnapshot& s, const std::string& key,
                                         std::size_t size, std::string_view owner);
std::int64_t SnapshotInteger(const StateSnapshot& s, const std::string& key,
                             std::string_view owner);

/// FNV-1a, 64 bits: the per-row check of /snapshots (a torn row, not an
/// attacker, is what it guards against).
std::uint64_t SnapshotChecksum(std::span<const std::uint8_t> bytes);

}  // namespace storesep::core
