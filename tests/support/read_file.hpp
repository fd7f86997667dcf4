#pragma once
// The whole content of a file as a string (empty when it cannot be read), for tests that check
// what a run wrote.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace furrow::test {

inline std::string readFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace furrow::test
