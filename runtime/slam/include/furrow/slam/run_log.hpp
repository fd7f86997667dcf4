#pragma once
/// @file
/// The run log: one JSON object per line (JSON Lines), written and flushed line by line so that
/// nothing is lost when a run stops. Thread-safe: tracking and local mapping both write to it.
///
///     {"t_ns":1600000000066666667,"event":"frame","track_ms":9.8,"inliers":412,...}
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <mutex>
#include <string>
#include <string_view>
#include "furrow/common/error.hpp"

namespace furrow::slam {

/// Builder of one JSON object (flat: string, number, boolean and number-array fields).
class JsonLine {
 public:
  explicit JsonLine(std::string_view event) { add("event", event); }
  JsonLine& add(std::string_view key, std::string_view value) {
    key_(key);
    s_ += '"';
    for (char c : value) {
      switch (c) {
        case '"': s_ += "\\\""; break;
        case '\\': s_ += "\\\\"; break;
        case '\n': s_ += "\\n"; break;
        case '\t': s_ += "\\t"; break;
        default:
          if (static_cast<unsigned char>(c) < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            s_ += buf;
          } else {
            s_ += c;
          }
      }
    }
    s_ += '"';
    return *this;
  }
  JsonLine& add(std::string_view key, const char* value) { return add(key, std::string_view(value)); }
  JsonLine& add(std::string_view key, bool value) {
    key_(key);
    s_ += value ? "true" : "false";
    return *this;
  }
  JsonLine& add(std::string_view key, std::int64_t value) {
    key_(key);
    s_ += std::to_string(value);
    return *this;
  }
  JsonLine& add(std::string_view key, int value) { return add(key, static_cast<std::int64_t>(value)); }
  JsonLine& add(std::string_view key, std::size_t value) { return add(key, static_cast<std::int64_t>(value)); }
  /// Non-finite numbers are written as null (JSON has no NaN).
  JsonLine& add(std::string_view key, double value) {
    key_(key);
    number_(value);
    return *this;
  }
  /// A JSON array of numbers (non-finite ones as null), e.g. a 3-vector.
  JsonLine& add(std::string_view key, std::initializer_list<double> values) {
    key_(key);
    s_ += '[';
    bool first = true;
    for (double v : values) {
      s_ += first ? "" : ",";
      first = false;
      number_(v);
    }
    s_ += ']';
    return *this;
  }
  std::string str() const { return s_ + '}'; }

 private:
  void key_(std::string_view k) {
    s_ += s_.size() > 1 ? "," : "";
    s_ += '"';
    s_ += k;
    s_ += "\":";
  }
  void number_(double v) {
    if (!std::isfinite(v)) {
      s_ += "null";
      return;
    }
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    s_ += buf;
  }
  std::string s_ = "{";
};

/// Appends JSON lines to a file (or discards them when opened without a path).
class RunLog {
 public:
  RunLog() = default;
  /// Opens (truncates) `path`; throws furrow::Error when it cannot be written.
  explicit RunLog(const std::filesystem::path& path) : out_(path, std::ios::trunc) {
    if (!out_) throw Error("furrow::slam::RunLog: cannot write " + path.string());
    open_ = true;
  }
  void write(const JsonLine& line) {
    if (!open_) return;
    std::lock_guard<std::mutex> lock(mutex_);
    out_ << line.str() << '\n';
    out_.flush();
    if (!out_) throw Error("furrow::slam::RunLog: write failed (disk full?)");
  }

 private:
  std::mutex mutex_;
  std::ofstream out_;
  bool open_ = false;
};

}  // namespace furrow::slam
