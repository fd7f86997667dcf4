// The run log's JSON lines (furrow/slam/run_log.hpp): escaping, numbers (non-finite as null),
// number arrays, and a file that is complete after each line.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include "furrow/slam/run_log.hpp"

using furrow::slam::JsonLine;

TEST_CASE("JsonLine writes flat fields, escapes strings and writes non-finite numbers as null", "[run_log]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::string s = JsonLine("e").add("s", "a\"b\\c\n").add("i", 3).add("b", true).add("x", 0.5).add("n", nan).str();
  CHECK(s == R"({"event":"e","s":"a\"b\\c\n","i":3,"b":true,"x":0.5,"n":null})");
}

TEST_CASE("JsonLine writes number arrays, non-finite entries as null", "[run_log]") {
  const double inf = std::numeric_limits<double>::infinity();
  CHECK(JsonLine("e").add("v", {1.0, -2.5, 1e-9}).str() == R"({"event":"e","v":[1,-2.5,1e-09]})");
  CHECK(JsonLine("e").add("v", {inf, 0.0}).add("k", 1).str() == R"({"event":"e","v":[null,0],"k":1})");
  CHECK(JsonLine("e").add("v", std::initializer_list<double>{}).str() == R"({"event":"e","v":[]})");
}

TEST_CASE("RunLog flushes each line, so the file is complete while it is still open", "[run_log]") {
  const auto path = std::filesystem::temp_directory_path() / "furrow_test_run_log.jsonl";
  furrow::slam::RunLog log(path);
  log.write(JsonLine("a").add("v", {1.0, 2.0, 3.0}));
  log.write(JsonLine("b"));
  std::ifstream in(path);
  std::string l1, l2;
  REQUIRE(std::getline(in, l1));
  REQUIRE(std::getline(in, l2));
  CHECK(l1 == R"({"event":"a","v":[1,2,3]})");
  CHECK(l2 == R"({"event":"b"})");
  std::filesystem::remove(path);
}
