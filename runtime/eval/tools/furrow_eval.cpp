// furrow-eval: trajectory evaluation (APE/RPE, plots, tables, map export). See --help.
#include <iostream>
#include <string>
#include <vector>

#include "furrow/eval/cli.hpp"

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  return furrow::eval::runCli(args, std::cout, std::cerr);
}
