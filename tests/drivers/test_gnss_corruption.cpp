// Robustness of the lexer and assembler on the real captures with injected line errors: bit
// flips, dropped bytes and inserted garbage cost only the frames they touch.
#include <catch2/catch.hpp>

#include <filesystem>
#include <random>

#include "gpsd_reference.hpp"

namespace fs = std::filesystem;
using namespace furrow::drivers::gnss;

namespace {
std::uint64_t framesOf(const std::vector<std::uint8_t>& bytes, std::vector<Solution>* sols = nullptr) {
  LexerStats st;
  auto s = gpsdref::decode(bytes, &st);
  if (sols) *sols = std::move(s);
  return st.nmea_sentences + st.ubx_frames;
}
}  // namespace

TEST_CASE("line errors cost at most the frames they touch", "[gnss][lexer][robustness]") {
  const fs::path dir = fs::path(FURROW_SHARED_DATA_DIR) / "gpsd";
  std::mt19937 rng(2024);
  int logs = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".log") continue;
    ++logs;
    INFO(e.path().filename().string());
    const auto clean = gpsdref::readBytes(e.path());
    const std::uint64_t clean_frames = framesOf(clean);
    for (int trial = 0; trial < 8; ++trial) {
      auto bytes = clean;
      std::uniform_int_distribution<std::size_t> pos(0, bytes.size() - 1);
      const int errors = 1 + trial;
      for (int k = 0; k < errors; ++k) {
        const std::size_t p = pos(rng);
        switch (k % 3) {
          case 0: bytes[p] ^= static_cast<std::uint8_t>(1u << (rng() % 8)); break;  // bit flip
          case 1: bytes.erase(bytes.begin() + static_cast<long>(p)); break;          // lost byte
          default: bytes.insert(bytes.begin() + static_cast<long>(p), {0xB5, 0x62, 0x01, 0x07, 0xFF, 0x10});  // false header
        }
      }
      std::vector<Solution> sols;
      const std::uint64_t got = framesOf(bytes, &sols);
      // each error damages the frame it hits and possibly the one it merges with
      CHECK(got + 2u * errors >= clean_frames);
      CHECK(got <= clean_frames);
      for (const auto& s : sols) {
        CHECK(s.fix.cov_enu_m2.allFinite());
        if (s.has_position) CHECK((std::abs(s.fix.lat_deg) <= 90.0 && std::abs(s.fix.lon_deg) <= 180.0));
      }
    }
  }
  CHECK(logs == 20);
}
