#include "storesep/core/csv_table.hpp"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "storesep/core/input_file.hpp"

namespace storesep::core {

namespace {

std::string Where(std::size_t row, std::size_t line, const std::string& column) {
  std::string where;
  if (row > 0) where = line > 0 ? fmt::format("row {} (line {})", row, line) : fmt::format("row {}", row);
  else if (line > 0) where = fmt::format("line {}", line);
  if (!column.empty()) where += fmt::format("{}column '{}'", where.empty() ? "" : ", ", column);
  return where.empty() ? where : where + ": ";
}

}  // namespace

TableError::TableError(const std::string& kind, const std::string& path, std::size_t row,
                       std::size_t line, const std::string& column, const std::string& detail)
    : std::runtime_error(
          fmt::format("{} '{}': {}{}", kind, path, Where(row, line, column), detail)),
      row_(row),
      line_(line),
      column_(column) {}

std::size_t CsvTable::Find(std::string_view name) const {
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return i;
  }
  return std::string::npos;
}

std::string_view TrimCsvField(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r");
  return s.substr(first, last - first + 1);
}

bool ParseCsvNumber(std::string_view text, double* out) {
  if (text.empty()) return false;
  if (text.front() == '+') text.remove_prefix(1);
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, *out);
  // Out-of-range magnitudes come back as ec == result_out_of_range: refuse them.
  return ec == std::errc() && ptr == end;
}

namespace {

std::string ReadWholeFile(const std::string& path, const std::string& kind) {
  if (const auto problem = InputFileProblem(path, kMaxCsvTableBytes))
    throw TableError(kind, path, 0, 0, "", *problem);
  std::ifstream in(path, std::ios::in | std::ios::binary);
  if (!in) throw TableError(kind, path, 0, 0, "", fmt::format("cannot open: {}", std::strerror(errno)));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string_view> SplitCells(std::string_view line) {
  std::vector<std::string_view> cells;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    cells.push_back(TrimCsvField(
        line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start)));
    if (comma == std::string_view::npos) return cells;
    start = comma + 1;
  }
}

}  // namespace

CsvTable ReadCsvTable(const std::string& path, const std::string& kind) {
  const std::string text = ReadWholeFile(path, kind);
  CsvTable table;
  bool have_header = false;
  std::size_t line_no = 0, pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string_view line = TrimCsvField(std::string_view(text.data() + pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (line.empty() || line.front() == '#') continue;
    const std::vector<std::string_view> cells = SplitCells(line);
    if (!have_header) {
      have_header = true;
      table.header_line = line_no;
      for (std::string_view cell : cells) {
        if (cell.empty()) throw TableError(kind, path, 0, line_no, "", "an empty column name in the header");
        if (table.Find(cell) != std::string::npos) {
          throw TableError(kind, path, 0, line_no, std::string(cell), "column appears twice in the header");
        }
        table.names.emplace_back(cell);
      }
      table.columns.resize(table.names.size());
      continue;
    }
    const std::size_t row = table.rows() + 1;
    if (cells.size() != table.names.size()) {
      throw TableError(kind, path, row, line_no, "",
                       fmt::format("{} fields, but the header (line {}) has {}", cells.size(),
                                   table.header_line, table.names.size()));
    }
    for (std::size_t k = 0; k < cells.size(); ++k) {
      const std::string_view cell = cells[k];
      const std::string& column = table.names[k];
      if (cell.empty()) throw TableError(kind, path, row, line_no, column, "empty cell");
      double v = 0.0;
      if (!ParseCsvNumber(cell, &v)) {
        throw TableError(kind, path, row, line_no, column, fmt::format("'{}' is not a number", cell));
      }
      if (std::isnan(v)) throw TableError(kind, path, row, line_no, column, "value is NaN");
      if (!std::isfinite(v)) throw TableError(kind, path, row, line_no, column, "value is infinite");
      table.columns[k].push_back(v);
    }
    table.lines.push_back(line_no);
  }
  if (!have_header) {
    throw TableError(kind, path, 0, 0, "", "the file is empty: expected a header line of column names");
  }
  if (table.rows() == 0) {
    throw TableError(kind, path, 0, table.header_line, "", "a header line but no data rows");
  }
  return table;
}

}  // namespace storesep::core
