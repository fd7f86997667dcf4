#pragma once
/// @file
/// The validated reader of furrow's flat YAML configuration files (internal): the rig files of
/// `slam::loadRigConfig` and the robot files of `live::loadRobotConfig`. A file is one mapping
/// of dotted keys; every accessor validates its key (type, plausible range with its unit) and
/// marks it as used, so that `rejectUnknown` can refuse the keys nobody asked for. Every error
/// is a furrow::InvalidInput naming the file, the line and the key ("FILE:LINE: key 'K': ...").
#include <filesystem>
#include <functional>
#include <initializer_list>
#include <map>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace furrow::slam {

/// Reads a YAML file (an OpenCV `%YAML:1.0` first line is accepted). Throws
/// furrow::InvalidInput naming the file (and the line of a syntax error).
YAML::Node loadYamlFile(const std::filesystem::path& file);

/// The flat key → node map of one configuration file, with the line of each key and the keys
/// used so far.
class YamlKeys {
 public:
  /// `root` must be a mapping; a key appearing twice is refused. With `scalars_only`, a key
  /// whose value is a list or a mapping is refused too (files whose keys are all flat).
  YamlKeys(const std::filesystem::path& file, const YAML::Node& root, bool scalars_only = false);

  /// Throws InvalidInput "FILE[:LINE]: what" (no line when `line` ≤ 0).
  [[noreturn]] void fail(const std::string& what, int line) const;
  /// Throws InvalidInput "FILE:LINE: key 'KEY': what" (the key's line, if the file has the key).
  [[noreturn]] void failKey(const std::string& key, const std::string& what) const;

  bool has(const std::string& key) const { return nodes_.count(key) != 0; }

  /// A finite number in [lo, hi] (`unit` names the unit in messages); `def` when the key is
  /// absent, or an error when `def` is nullopt (a required key).
  double number(const std::string& key, std::optional<double> def, double lo, double hi, const char* unit);
  /// An integer in [lo, hi]; `def` when absent.
  int integer(const std::string& key, int def, int lo, int hi);
  /// An integer that must be one of `allowed` (the message lists them); `def` when absent.
  int oneOf(const std::string& key, int def, std::span<const int> allowed);
  int oneOf(const std::string& key, int def, std::initializer_list<int> allowed) {
    return oneOf(key, def, std::span<const int>(allowed.begin(), allowed.size()));
  }
  /// true / false; `def` when absent.
  bool boolean(const std::string& key, bool def);
  /// A string; `def` when absent, "" for an empty value.
  std::string text(const std::string& key, const std::string& def);
  /// A list of `n` finite numbers, either a plain sequence or an OpenCV matrix
  /// {rows, cols, data}; nullopt when absent.
  std::optional<std::vector<double>> numbers(const std::string& key, std::size_t n);

  /// Refuses the first key (in key order) that no accessor asked for, unless `ignore(key)`;
  /// `hint` is appended to the message ("unknown key" + hint).
  void rejectUnknown(const std::function<bool(const std::string&)>& ignore = {}, const std::string& hint = "") const;

 private:
  std::filesystem::path file_;
  std::map<std::string, YAML::Node> nodes_;
  std::map<std::string, int> lines_;
  std::set<std::string> used_;
};

}  // namespace furrow::slam
