// libFuzzer target: each UBX NAV payload parser on arbitrary payload bytes.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "furrow/drivers/gnss/ubx.hpp"

namespace ub = furrow::drivers::gnss::ubx;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  // first byte selects the message id, the rest is the payload
  const std::span<const std::uint8_t> p(data + 1, size - 1);
  switch (data[0] % 7) {
    case 0: if (ub::parseNavPvt(p) && p.size() != 92) std::abort(); break;
    case 1: if (auto m = ub::parseNavHpposllh(p)) (void)m->latDeg(); break;
    case 2: (void)ub::parseNavCov(p); break;
    case 3: (void)ub::parseNavStatus(p); break;
    case 4: (void)ub::parseNavDop(p); break;
    case 5: if (auto m = ub::parseNavRelposned(p)) (void)m->nM(); break;
    default: (void)ub::navItow(ub::kClassNav, data[0], p); break;
  }
  return 0;
}
