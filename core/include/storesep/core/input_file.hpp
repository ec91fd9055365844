#pragma once
// The one check every reader makes before it opens an input file (issue 18):
// a FIFO or a device would block a reader for ever, a folder is not a file,
// and a text input may not make a reader allocate without limit.
#include <cstdint>
#include <optional>
#include <string>

namespace storesep::core {

/// The largest text input (deck, study, setup, schedule, field config, CSV
/// grid) a reader reads whole, bytes.
inline constexpr std::uintmax_t kMaxTextInputBytes = std::uintmax_t{64} << 20;

/// What stops `path` being read as an input file, or nothing: "no such
/// file", "not a regular file (a FIFO, device or folder)", or larger than
/// `max_bytes`. Each reader throws its own error with it, naming the file.
std::optional<std::string> InputFileProblem(const std::string& path,
                                            std::uintmax_t max_bytes = UINTMAX_MAX);

}  // namespace storesep::core
