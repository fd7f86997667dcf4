// The deployment files of configs/systemd: the service unit passes `systemd-analyze verify`
// without a warning (unknown keys, bad values, a missing executable), and the sysusers file
// passes `systemd-sysusers --dry-run` into an empty root. (configs/udev has no offline checker
// in systemd 252: its rules are reviewed, not machine-verified.)
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {
// Runs a shell command; returns its exit status and its combined output.
std::pair<int, std::string> run(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  REQUIRE(p);
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int st = ::pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}
std::string slurp(const fs::path& f) {
  std::ifstream in(f);
  REQUIRE(in);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

TEST_CASE("configs/systemd: the furrow-run unit and the sysusers file are valid", "[deploy]") {
  const fs::path src = fs::path(FURROW_SOURCE_DIR) / "configs" / "systemd";
  const fs::path tmp = fs::temp_directory_path() / ("furrow-deploy-" + std::to_string(::getpid()));
  fs::create_directories(tmp / "root" / "etc");
  SECTION("the unit") {
    // as `cmake --install` writes it, with the default prefix
    std::string unit = slurp(src / "furrow-run@.service.in");
    const std::string key = "@CMAKE_INSTALL_FULL_BINDIR@/furrow-run";
    const std::size_t at = unit.find(key);
    REQUIRE(at != std::string::npos);
    unit.replace(at, key.size(), "/usr/local/bin/furrow-run");
    CHECK(unit.find("furrow-run --config \"$${CONFIGURATION_DIRECTORY}/%i.yaml\"") != std::string::npos);
    CHECK(unit.find("User=furrow") != std::string::npos);
    {
      std::ofstream(tmp / "furrow-run@.service") << unit;
    }
    const auto [rc, out] = run("systemd-analyze verify " + (tmp / "furrow-run@rosario_like.service").string());
    INFO(out);
    CHECK(rc == 0);
    CHECK(out.find("furrow-run@") == std::string::npos);  // no warning about the unit (others: the host's)
    // the check can fail: a misspelt key is reported
    {
      std::ofstream(tmp / "furrow-run@.service") << unit << "\n[Service]\nRestartSecs=2\n";
    }
    const auto [rc2, out2] = run("systemd-analyze verify " + (tmp / "furrow-run@rosario_like.service").string());
    CHECK(out2.find("RestartSecs") != std::string::npos);
  }
  SECTION("the users and groups") {
    const auto [rc, out] = run("systemd-sysusers --dry-run --root=" + (tmp / "root").string() + " " +
                               (src / "furrow.sysusers").string());
    INFO(out);
    CHECK(rc == 0);
    CHECK(out.find("Creating user 'furrow'") != std::string::npos);
  }
  fs::remove_all(tmp);
}
