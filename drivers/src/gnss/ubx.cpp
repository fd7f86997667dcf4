#include "furrow/drivers/gnss/ubx.hpp"

#include <cstring>

namespace furrow::drivers::gnss::ubx {

namespace {

/// Little-endian reader assembling integers byte by byte.
class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> p) : p_(p) {}
  std::uint8_t u1(std::size_t o) const { return p_[o]; }
  std::int8_t i1(std::size_t o) const { return static_cast<std::int8_t>(p_[o]); }
  std::uint16_t u2(std::size_t o) const {
    return static_cast<std::uint16_t>(p_[o] | (static_cast<unsigned>(p_[o + 1]) << 8));
  }
  std::uint32_t u4(std::size_t o) const {
    return static_cast<std::uint32_t>(p_[o]) | (static_cast<std::uint32_t>(p_[o + 1]) << 8) |
           (static_cast<std::uint32_t>(p_[o + 2]) << 16) | (static_cast<std::uint32_t>(p_[o + 3]) << 24);
  }
  std::int32_t i4(std::size_t o) const { return static_cast<std::int32_t>(u4(o)); }
  float r4(std::size_t o) const {
    const std::uint32_t bits = u4(o);
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
  }

 private:
  std::span<const std::uint8_t> p_;
};

}  // namespace

std::optional<NavPvt> parseNavPvt(std::span<const std::uint8_t> p) {
  if (p.size() != 92) return std::nullopt;
  const Reader r(p);
  NavPvt m;
  m.itow_ms = r.u4(0);
  m.year = r.u2(4);
  m.month = r.u1(6);
  m.day = r.u1(7);
  m.hour = r.u1(8);
  m.min = r.u1(9);
  m.sec = r.u1(10);
  m.valid = r.u1(11);
  m.t_acc_ns = r.u4(12);
  m.nano_ns = r.i4(16);
  m.fix_type = r.u1(20);
  m.flags = r.u1(21);
  m.flags2 = r.u1(22);
  m.num_sv = r.u1(23);
  m.lon_1e7deg = r.i4(24);
  m.lat_1e7deg = r.i4(28);
  m.height_mm = r.i4(32);
  m.hmsl_mm = r.i4(36);
  m.h_acc_mm = r.u4(40);
  m.v_acc_mm = r.u4(44);
  m.vel_n_mm_s = r.i4(48);
  m.vel_e_mm_s = r.i4(52);
  m.vel_d_mm_s = r.i4(56);
  m.g_speed_mm_s = r.i4(60);
  m.head_mot_1e5deg = r.i4(64);
  m.s_acc_mm_s = r.u4(68);
  m.head_acc_1e5deg = r.u4(72);
  m.pdop_1e2 = r.u2(76);
  m.flags3 = r.u1(78);
  return m;
}

std::optional<NavHpposllh> parseNavHpposllh(std::span<const std::uint8_t> p) {
  if (p.size() != 36) return std::nullopt;
  const Reader r(p);
  NavHpposllh m;
  m.version = r.u1(0);
  m.flags = r.u1(3);
  m.itow_ms = r.u4(4);
  m.lon_1e7deg = r.i4(8);
  m.lat_1e7deg = r.i4(12);
  m.height_mm = r.i4(16);
  m.hmsl_mm = r.i4(20);
  m.lon_hp_1e9deg = r.i1(24);
  m.lat_hp_1e9deg = r.i1(25);
  m.height_hp_0p1mm = r.i1(26);
  m.hmsl_hp_0p1mm = r.i1(27);
  m.h_acc_0p1mm = r.u4(28);
  m.v_acc_0p1mm = r.u4(32);
  return m;
}

std::optional<NavCov> parseNavCov(std::span<const std::uint8_t> p) {
  if (p.size() != 64) return std::nullopt;
  const Reader r(p);
  NavCov m;
  m.itow_ms = r.u4(0);
  m.version = r.u1(4);
  m.pos_cov_valid = r.u1(5) != 0;
  m.vel_cov_valid = r.u1(6) != 0;
  m.pos_nn = r.r4(16);
  m.pos_ne = r.r4(20);
  m.pos_nd = r.r4(24);
  m.pos_ee = r.r4(28);
  m.pos_ed = r.r4(32);
  m.pos_dd = r.r4(36);
  m.vel_nn = r.r4(40);
  m.vel_ne = r.r4(44);
  m.vel_nd = r.r4(48);
  m.vel_ee = r.r4(52);
  m.vel_ed = r.r4(56);
  m.vel_dd = r.r4(60);
  return m;
}

std::optional<NavStatus> parseNavStatus(std::span<const std::uint8_t> p) {
  if (p.size() != 16) return std::nullopt;
  const Reader r(p);
  NavStatus m;
  m.itow_ms = r.u4(0);
  m.gps_fix = r.u1(4);
  m.flags = r.u1(5);
  m.fix_stat = r.u1(6);
  m.flags2 = r.u1(7);
  m.ttff_ms = r.u4(8);
  m.msss_ms = r.u4(12);
  return m;
}

std::optional<NavDop> parseNavDop(std::span<const std::uint8_t> p) {
  if (p.size() != 18) return std::nullopt;
  const Reader r(p);
  NavDop m;
  m.itow_ms = r.u4(0);
  m.gdop = r.u2(4);
  m.pdop = r.u2(6);
  m.tdop = r.u2(8);
  m.vdop = r.u2(10);
  m.hdop = r.u2(12);
  m.ndop = r.u2(14);
  m.edop = r.u2(16);
  return m;
}

std::optional<NavRelposned> parseNavRelposned(std::span<const std::uint8_t> p) {
  if (p.size() != 40 && p.size() != 64) return std::nullopt;
  const Reader r(p);
  NavRelposned m;
  m.version = r.u1(0);
  if ((m.version == 0) != (p.size() == 40)) return std::nullopt;
  m.ref_station_id = r.u2(2);
  m.itow_ms = r.u4(4);
  m.rel_pos_n_cm = r.i4(8);
  m.rel_pos_e_cm = r.i4(12);
  m.rel_pos_d_cm = r.i4(16);
  if (m.version == 0) {
    m.rel_pos_hp_n_0p1mm = r.i1(20);
    m.rel_pos_hp_e_0p1mm = r.i1(21);
    m.rel_pos_hp_d_0p1mm = r.i1(22);
    m.acc_n_0p1mm = r.u4(24);
    m.acc_e_0p1mm = r.u4(28);
    m.acc_d_0p1mm = r.u4(32);
    m.flags = r.u4(36);
  } else {
    m.rel_pos_length_cm = r.i4(20);
    m.rel_pos_heading_1e5deg = r.i4(24);
    m.rel_pos_hp_n_0p1mm = r.i1(32);
    m.rel_pos_hp_e_0p1mm = r.i1(33);
    m.rel_pos_hp_d_0p1mm = r.i1(34);
    m.rel_pos_hp_length_0p1mm = r.i1(35);
    m.acc_n_0p1mm = r.u4(36);
    m.acc_e_0p1mm = r.u4(40);
    m.acc_d_0p1mm = r.u4(44);
    m.acc_length_0p1mm = r.u4(48);
    m.acc_heading_1e5deg = r.u4(52);
    m.flags = r.u4(60);
  }
  return m;
}

std::optional<std::uint32_t> navItow(std::uint8_t cls, std::uint8_t id, std::span<const std::uint8_t> p) {
  if (cls != kClassNav) return std::nullopt;
  const std::size_t off = (id == kIdNavHpposllh || id == kIdNavRelposned) ? 4 : 0;
  if (p.size() < off + 4) return std::nullopt;
  return Reader(p).u4(off);
}

}  // namespace furrow::drivers::gnss::ubx
