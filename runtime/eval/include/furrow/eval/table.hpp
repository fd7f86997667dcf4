#pragma once
/// @file
/// Paper-style results table (the format of Table 1 of Cremona et al., 2023): for several runs
/// per method and sequence, mean (std) of the ATE per cell, the best mean of each sequence in
/// bold, and the relative change of each method against a chosen baseline.
///
/// Input, one run per line (CSV, `#` comments and a header line `method,sequence,ate...` allowed):
///   `method,sequence,ate_m` — ate_m a number, or `lost`/`fail`/`nan` for a failed run (counted,
///   shown in the cell, left out of the statistics).

#include <iosfwd>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace furrow::eval {

struct RunRecord {
  std::string method, sequence;
  std::optional<double> ate_m;  ///< nullopt: the run failed
};

/// Parse the CSV above; throws InvalidInput with file:line on malformed lines.
std::vector<RunRecord> readRunRecords(const std::string& path);

struct TableOptions {
  std::optional<std::string> baseline;  ///< method to compare against (relative change column)
  int digits = 3;                       ///< decimals of the ATE values [m]
};

/// A cell of the table.
struct CellStats {
  double mean = 0, std = 0;  ///< over the successful runs [m]; std is the sample std (n - 1)
  int runs = 0, failed = 0;
};

/// The Markdown table: rows = sequences (in first-appearance order) plus a mean row, columns =
/// methods (first-appearance order), then one "Δ vs <baseline>" column per other method.
std::string markdownTable(const std::vector<RunRecord>& runs, const TableOptions& opt);

/// Cell statistics keyed by (sequence, method).
std::map<std::pair<std::string, std::string>, CellStats> tableCells(const std::vector<RunRecord>& runs);

}  // namespace furrow::eval
