#include "storesep/core/input_file.hpp"

#include <fmt/format.h>

#include <filesystem>

namespace storesep::core {

std::optional<std::string> InputFileProblem(const std::string& path, std::uintmax_t max_bytes) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) return "no such file";
  if (!std::filesystem::is_regular_file(status))
    return "not a regular file (a FIFO, device or folder)";
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (!ec && size > max_bytes)
    return fmt::format("{} bytes: larger than the {} bytes such a file may have", size, max_bytes);
  return std::nullopt;
}

}  // namespace storesep::core
