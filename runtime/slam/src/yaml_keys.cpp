#include "furrow/slam/yaml_keys.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "furrow/common/error.hpp"

namespace furrow::slam {
namespace fs = std::filesystem;

YAML::Node loadYamlFile(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw InvalidInput(file.string() + ": cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  if (text.rfind("%YAML:", 0) == 0) text.replace(0, text.find('\n'), "");  // OpenCV's header
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InvalidInput(file.string() + ":" + std::to_string(e.mark.line + 1) + ": YAML: " + e.msg);
  }
}

YamlKeys::YamlKeys(const fs::path& file, const YAML::Node& root, bool scalars_only) : file_(file) {
  if (!root.IsMap()) fail("the file must be a YAML mapping of keys", 0);
  for (auto it = root.begin(); it != root.end(); ++it) {
    const int line = it->first.Mark().line + 1;
    if (!it->first.IsScalar()) fail("a key must be a plain name", line);
    const std::string key = it->first.as<std::string>();
    if (nodes_.count(key)) fail("key '" + key + "' appears twice", line);
    if (scalars_only && !it->second.IsScalar())
      fail("key '" + key + "': a single value is expected (keys are flat, e.g. gnss.baud)", line);
    nodes_[key] = it->second;
    lines_[key] = line;
  }
}

void YamlKeys::fail(const std::string& what, int line) const {
  std::ostringstream os;
  os << file_.string();
  if (line > 0) os << ":" << line;
  os << ": " << what;
  throw InvalidInput(os.str());
}

void YamlKeys::failKey(const std::string& key, const std::string& what) const {
  fail("key '" + key + "': " + what, lines_.count(key) ? lines_.at(key) : 0);
}

double YamlKeys::number(const std::string& key, std::optional<double> def, double lo, double hi, const char* unit) {
  used_.insert(key);
  if (!has(key)) {
    if (!def) fail("missing required key '" + key + "' [" + unit + "]", 0);
    return *def;
  }
  double v = 0;
  try {
    v = nodes_.at(key).as<double>();
  } catch (const YAML::Exception&) {
    failKey(key, "a number is expected");
  }
  if (!std::isfinite(v)) failKey(key, "must be finite");
  if (v < lo || v > hi) {
    std::ostringstream os;
    os << "value " << v << " is outside the plausible range [" << lo << ", " << hi << "] " << unit
       << " (check the units)";
    failKey(key, os.str());
  }
  return v;
}

int YamlKeys::integer(const std::string& key, int def, int lo, int hi) {
  used_.insert(key);
  if (!has(key)) return def;
  int v = 0;
  try {
    v = nodes_.at(key).as<int>();
  } catch (const YAML::Exception&) {
    failKey(key, "an integer is expected");
  }
  if (v < lo || v > hi)
    failKey(key, "value " + std::to_string(v) + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return v;
}

int YamlKeys::oneOf(const std::string& key, int def, std::span<const int> allowed) {
  const int v = integer(key, def, -1'000'000, 1'000'000);
  for (int a : allowed)
    if (a == v) return v;
  std::string list;
  for (int a : allowed) list += (list.empty() ? "" : ", ") + std::to_string(a);
  failKey(key, "value " + std::to_string(v) + " is not one of " + list);
}

bool YamlKeys::boolean(const std::string& key, bool def) {
  used_.insert(key);
  if (!has(key)) return def;
  try {
    return nodes_.at(key).as<bool>();
  } catch (const YAML::Exception&) {
    failKey(key, "true or false is expected");
  }
}

std::string YamlKeys::text(const std::string& key, const std::string& def) {
  used_.insert(key);
  if (!has(key)) return def;
  const YAML::Node& n = nodes_.at(key);
  if (n.IsNull()) return {};
  try {
    return n.as<std::string>();
  } catch (const YAML::Exception&) {
    failKey(key, "a string is expected");
  }
}

std::optional<std::vector<double>> YamlKeys::numbers(const std::string& key, std::size_t n) {
  used_.insert(key);
  if (!has(key)) return std::nullopt;
  const YAML::Node node = nodes_.at(key);
  YAML::Node data = node;
  if (node.IsMap()) {
    if (!node["data"]) failKey(key, "matrix without 'data'");
    data = node["data"];
  }
  std::vector<double> v;
  try {
    v = data.as<std::vector<double>>();
  } catch (const YAML::Exception&) {
    failKey(key, "a list of numbers is expected");
  }
  if (v.size() != n) failKey(key, std::to_string(n) + " numbers expected, got " + std::to_string(v.size()));
  for (double x : v)
    if (!std::isfinite(x)) failKey(key, "must be finite");
  return v;
}

void YamlKeys::rejectUnknown(const std::function<bool(const std::string&)>& ignore, const std::string& hint) const {
  for (const auto& [key, node] : nodes_) {
    if (used_.count(key) || (ignore && ignore(key))) continue;
    failKey(key, "unknown key" + hint);
  }
}

}  // namespace furrow::slam
