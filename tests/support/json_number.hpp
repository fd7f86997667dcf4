#pragma once
// A number from a one-line JSON object as furrow writes them (run logs, furrow-eval --json):
// the value after the first "key":, or NaN when the key is missing, its value is null or it is
// not a number. Enough for the tests' flat objects; not a JSON parser.
#include <cmath>
#include <cstdlib>
#include <string>

namespace furrow::test {

inline double jsonNumber(const std::string& json, const std::string& key) {
  const std::string tag = "\"" + key + "\":";
  const auto at = json.find(tag);
  if (at == std::string::npos) return std::nan("");
  const char* begin = json.c_str() + at + tag.size();
  char* end = nullptr;
  const double v = std::strtod(begin, &end);
  return end == begin ? std::nan("") : v;
}

}  // namespace furrow::test
