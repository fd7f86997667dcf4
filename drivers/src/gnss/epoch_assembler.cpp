#include "furrow/drivers/gnss/epoch_assembler.hpp"

#include <cmath>

namespace furrow::drivers::gnss {

namespace {

constexpr std::int64_t kNsPerDay = 86400LL * 1000000000LL;
constexpr double kKnotToMs = 1852.0 / 3600.0;

std::uint32_t nmeaKey(const nmea::Address& a) {
  return (1u << 16) | (static_cast<std::uint32_t>(a.talker) << 8) | static_cast<std::uint32_t>(a.type);
}
std::uint32_t ubxKey(std::uint8_t cls, std::uint8_t id) {
  return (2u << 16) | (static_cast<std::uint32_t>(cls) << 8) | id;
}

using furrow::gnss::FixQuality;

FixQuality qualityFromGga(int q) {
  switch (q) {
    case 1: case 3: return FixQuality::kSingle;  // 3 = PPS (precise) service, still single point
    case 2: return FixQuality::kDgps;
    case 4: return FixQuality::kRtkFixed;
    case 5: return FixQuality::kRtkFloat;
    case 6: return FixQuality::kDeadReckoning;
    default: return FixQuality::kNone;  // 0 invalid, 7 manual input, 8 simulator
  }
}

FixQuality qualityFromMode(char m) {
  switch (m) {
    case 'A': case 'P': return FixQuality::kSingle;
    case 'D': return FixQuality::kDgps;
    case 'R': return FixQuality::kRtkFixed;
    case 'F': return FixQuality::kRtkFloat;
    case 'E': return FixQuality::kDeadReckoning;
    default: return FixQuality::kNone;
  }
}

FixQuality qualityFromPvt(const ubx::NavPvt& p) {
  if (!p.gnssFixOk()) return FixQuality::kNone;
  switch (p.fix_type) {
    case 1: return FixQuality::kDeadReckoning;
    case 2: case 3: case 4: break;
    default: return FixQuality::kNone;
  }
  if (p.carrSoln() == 2) return FixQuality::kRtkFixed;
  if (p.carrSoln() == 1) return FixQuality::kRtkFloat;
  if (p.diffSoln()) return FixQuality::kDgps;
  return FixQuality::kSingle;
}

}  // namespace

std::int64_t daysFromCivil(int y, int m, int d) {
  y -= m <= 2;
  const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
  const std::int64_t yoe = y - era * 400;
  const std::int64_t doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const std::int64_t doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + doe - 719468;
}

bool EpochAssembler::admit(std::optional<std::int64_t> tod_ns, std::optional<std::uint32_t> itow_ms,
                           std::int64_t t_host_ns) {
  if (e_.open) {
    const bool conflict = (tod_ns && e_.tod_ns && *tod_ns != *e_.tod_ns) ||
                          (itow_ms && e_.itow_ms && *itow_ms != *e_.itow_ms);
    if (conflict) {
      // the previous message ended this cycle: learn it
      if (!e_.last_timed) {
        // a timeless message (GSA, VTG) cannot tell where a cycle ends
        ender_candidate_ = 0;
        ender_votes_ = 0;
        ender_ = 0;
      } else if (e_.last_key == ender_candidate_) {
        if (++ender_votes_ >= 2) ender_ = ender_candidate_;
      } else {
        ender_candidate_ = e_.last_key;
        ender_votes_ = 1;
      }
      emit();
    }
  }
  if (!e_.open) {
    if ((tod_ns && emitted_tod_ns_ && *tod_ns == *emitted_tod_ns_) ||
        (itow_ms && emitted_itow_ms_ && *itow_ms == *emitted_itow_ms_)) {
      ++stats_.late_messages;
      ender_ = 0;  // we closed too early: relearn
      ender_votes_ = 0;
      ender_candidate_ = 0;
      return false;
    }
    e_ = Epoch{};
    e_.open = true;
    e_.t_host_ns = t_host_ns;
  }
  if (tod_ns && !e_.tod_ns) e_.tod_ns = tod_ns;
  if (itow_ms && !e_.itow_ms) e_.itow_ms = itow_ms;
  return true;
}

void EpochAssembler::afterMessage(std::uint32_t key, bool timed) {
  ++e_.messages;
  e_.last_key = key;
  e_.last_timed = timed;
  if (ender_ != 0 && key == ender_) emit();
}

void EpochAssembler::flush() {
  if (e_.open) emit();
}

void EpochAssembler::add(const Frame& f, std::int64_t t_host_ns) {
  if (f.kind == FrameKind::kNmea) {
    const auto a = nmea::parseAddress(f.nmea);
    if (!a) return;
    const std::uint32_t key = nmeaKey(*a);
    auto handle = [&](auto parsed, auto& slot, auto tod) {
      if (!parsed) {
        ++stats_.parse_failures;
        return;
      }
      const std::optional<std::int64_t> t = tod(*parsed);
      if (!admit(t, std::nullopt, t_host_ns)) return;
      if (!slot) slot = *parsed;
      else if constexpr (!std::is_same_v<std::decay_t<decltype(*parsed)>, nmea::Gsa>) slot = *parsed;
      afterMessage(key, t.has_value());
    };
    auto timed = [](const auto& r) { return r.utc_tod_ns; };
    auto untimed = [](const auto&) { return std::optional<std::int64_t>{}; };
    switch (a->type) {
      case nmea::SentenceType::kGGA: handle(nmea::parseGga(f.nmea), e_.gga, timed); break;
      case nmea::SentenceType::kRMC: handle(nmea::parseRmc(f.nmea), e_.rmc, timed); break;
      case nmea::SentenceType::kGST: handle(nmea::parseGst(f.nmea), e_.gst, timed); break;
      case nmea::SentenceType::kGSA: handle(nmea::parseGsa(f.nmea), e_.gsa, untimed); break;
      case nmea::SentenceType::kGNS: handle(nmea::parseGns(f.nmea), e_.gns, timed); break;
      case nmea::SentenceType::kVTG: handle(nmea::parseVtg(f.nmea), e_.vtg, untimed); break;
      case nmea::SentenceType::kZDA: handle(nmea::parseZda(f.nmea), e_.zda, timed); break;
      case nmea::SentenceType::kGLL: handle(nmea::parseGll(f.nmea), e_.gll, timed); break;
      case nmea::SentenceType::kOther: break;
    }
    return;
  }
  // UBX
  if (f.ubx_class != ubx::kClassNav) return;
  const std::uint32_t key = ubxKey(f.ubx_class, f.ubx_id);
  if (f.ubx_id == ubx::kIdNavEoe) {
    if (f.ubx_payload.size() != 4) {
      ++stats_.parse_failures;
      return;
    }
    const auto itow = ubx::navItow(f.ubx_class, f.ubx_id, f.ubx_payload);
    if (e_.open && (!e_.itow_ms || e_.itow_ms == itow)) emit();
    return;
  }
  auto handle = [&](auto parsed, auto& slot) {
    if (!parsed) {
      ++stats_.parse_failures;
      return;
    }
    std::optional<std::int64_t> tod;
    if constexpr (std::is_same_v<std::decay_t<decltype(*parsed)>, ubx::NavPvt>) {
      if (parsed->validTime() && parsed->hour < 24 && parsed->min < 60 && parsed->sec <= 60 &&
          std::abs(parsed->nano_ns) <= 1000000000) {
        std::int64_t t = ((parsed->hour * 60LL + parsed->min) * 60LL + parsed->sec) * 1000000000LL +
                         parsed->nano_ns;
        tod = ((t % kNsPerDay) + kNsPerDay) % kNsPerDay;
      }
    }
    if (!admit(tod, parsed->itow_ms, t_host_ns)) return;
    slot = *parsed;
    afterMessage(key, true);
  };
  switch (f.ubx_id) {
    case ubx::kIdNavPvt: handle(ubx::parseNavPvt(f.ubx_payload), e_.pvt); break;
    case ubx::kIdNavHpposllh: handle(ubx::parseNavHpposllh(f.ubx_payload), e_.hp); break;
    case ubx::kIdNavCov: handle(ubx::parseNavCov(f.ubx_payload), e_.cov); break;
    case ubx::kIdNavStatus: handle(ubx::parseNavStatus(f.ubx_payload), e_.status); break;
    case ubx::kIdNavDop: handle(ubx::parseNavDop(f.ubx_payload), e_.dop); break;
    case ubx::kIdNavRelposned: handle(ubx::parseNavRelposned(f.ubx_payload), e_.relpos); break;
    default: break;
  }
}

void EpochAssembler::emit() {
  if (!e_.tod_ns && !e_.itow_ms && e_.messages > 0 && !e_.gga && !e_.gns && !e_.rmc && !e_.gll && !e_.pvt &&
      !e_.hp) {
    // only timeless auxiliary messages (GSA, VTG): nothing to report
    e_.open = false;
    return;
  }
  Solution s = build();
  // UTC date: this epoch's own, else the last one carried over (advanced past midnight)
  std::optional<std::int64_t> days;
  // dates outside 1980..2199 are corrupt (and would overflow int64 nanoseconds past 2262)
  auto plausible = [](int y, int m, int d) { return y >= 1980 && y < 2200 && m >= 1 && m <= 12 && d >= 1 && d <= 31; };
  if (e_.pvt && e_.pvt->validDate() && e_.pvt->validTime() && plausible(e_.pvt->year, e_.pvt->month, e_.pvt->day) &&
      e_.pvt->hour < 24 && e_.pvt->min < 60 && e_.pvt->sec <= 60 && std::abs(e_.pvt->nano_ns) <= 1000000000) {
    const auto& p = *e_.pvt;
    const std::int64_t d = daysFromCivil(p.year, p.month, p.day);
    s.fix.t_utc_ns = d * kNsPerDay + ((p.hour * 60LL + p.min) * 60LL + p.sec) * 1000000000LL + p.nano_ns;
    days = d;
  } else if (e_.rmc && e_.rmc->day && e_.rmc->month && e_.rmc->year &&
             plausible(*e_.rmc->year, *e_.rmc->month, *e_.rmc->day)) {
    days = daysFromCivil(*e_.rmc->year, *e_.rmc->month, *e_.rmc->day);
  } else if (e_.zda && e_.zda->day && e_.zda->month && e_.zda->year &&
             plausible(*e_.zda->year, *e_.zda->month, *e_.zda->day)) {
    days = daysFromCivil(*e_.zda->year, *e_.zda->month, *e_.zda->day);
  }
  if (days) {
    day_count_ = days;
    date_tod_ns_ = e_.tod_ns;
  } else if (day_count_ && e_.tod_ns && date_tod_ns_) {
    if (*e_.tod_ns + kNsPerDay / 2 < *date_tod_ns_ && *day_count_ < daysFromCivil(2200, 1, 1))
      ++*day_count_;  // crossed midnight
    date_tod_ns_ = e_.tod_ns;
  }
  if (!s.fix.t_utc_ns && day_count_ && e_.tod_ns) s.fix.t_utc_ns = *day_count_ * kNsPerDay + *e_.tod_ns;
  emitted_tod_ns_ = e_.tod_ns;
  emitted_itow_ms_ = e_.itow_ms;
  e_.open = false;
  ++stats_.epochs;
  if (sink_) sink_(s);
}

Solution EpochAssembler::build() const {
  Solution s;
  auto& fx = s.fix;
  fx.t_ns = e_.t_host_ns;
  s.messages = e_.messages;
  s.itow_ms = e_.itow_ms;
  s.relposned = e_.relpos;

  // ---- position, heights, quality, mode --------------------------------------------------
  const bool pvt_pos = e_.pvt && e_.pvt->fix_type >= 1 && e_.pvt->fix_type <= 4 && !e_.pvt->invalidLlh();
  if (e_.hp && !e_.hp->invalidLlh() && (!e_.pvt || pvt_pos)) {
    fx.lat_deg = e_.hp->latDeg();
    fx.lon_deg = e_.hp->lonDeg();
    fx.h_ellipsoid_m = e_.hp->heightM();
    fx.h_msl_m = e_.hp->hmslM();
    s.has_position = s.has_h_ellipsoid = true;
  } else if (pvt_pos) {
    fx.lat_deg = e_.pvt->lat_1e7deg * 1e-7;
    fx.lon_deg = e_.pvt->lon_1e7deg * 1e-7;
    fx.h_ellipsoid_m = e_.pvt->height_mm * 1e-3;
    fx.h_msl_m = e_.pvt->hmsl_mm * 1e-3;
    s.has_position = s.has_h_ellipsoid = true;
  } else if (e_.gga && e_.gga->lat_deg && e_.gga->lon_deg && e_.gga->quality > 0) {
    fx.lat_deg = *e_.gga->lat_deg;
    fx.lon_deg = *e_.gga->lon_deg;
    fx.h_msl_m = e_.gga->alt_msl_m;
    s.geoid_sep_m = e_.gga->geoid_sep_m;
    s.has_position = true;
  } else if (e_.gns && e_.gns->lat_deg && e_.gns->lon_deg && qualityFromMode(e_.gns->mode[0]) != FixQuality::kNone) {
    fx.lat_deg = *e_.gns->lat_deg;
    fx.lon_deg = *e_.gns->lon_deg;
    fx.h_msl_m = e_.gns->alt_msl_m;
    s.geoid_sep_m = e_.gns->geoid_sep_m;
    s.has_position = true;
  } else if (e_.rmc && e_.rmc->valid && e_.rmc->lat_deg && e_.rmc->lon_deg) {
    fx.lat_deg = *e_.rmc->lat_deg;
    fx.lon_deg = *e_.rmc->lon_deg;
    s.has_position = true;
  } else if (e_.gll && e_.gll->valid && e_.gll->lat_deg && e_.gll->lon_deg) {
    fx.lat_deg = *e_.gll->lat_deg;
    fx.lon_deg = *e_.gll->lon_deg;
    s.has_position = true;
  }
  if (!s.has_h_ellipsoid && fx.h_msl_m && s.geoid_sep_m) {
    fx.h_ellipsoid_m = *fx.h_msl_m + *s.geoid_sep_m;
    s.has_h_ellipsoid = true;
  }

  if (e_.pvt) {
    fx.quality = qualityFromPvt(*e_.pvt);
    const int ft = e_.pvt->fix_type;
    s.mode = (ft == 0 || ft == 5) ? 1 : (ft == 2 ? 2 : 3);  // the receiver's mode, even if !gnssFixOK
  } else if (e_.status) {
    // receivers configured for NAV-STATUS (+ NAV-HPPOSLLH or NMEA positions) without NAV-PVT
    const auto& st = *e_.status;
    const int ft = st.gps_fix;
    const int carr = (st.flags2 >> 6) & 0x03;
    if (!(st.flags & 0x01) || ft == 0 || ft == 5) fx.quality = FixQuality::kNone;
    else if (ft == 1) fx.quality = FixQuality::kDeadReckoning;
    else if (carr == 2) fx.quality = FixQuality::kRtkFixed;
    else if (carr == 1) fx.quality = FixQuality::kRtkFloat;
    else if (st.flags & 0x02) fx.quality = FixQuality::kDgps;
    else fx.quality = FixQuality::kSingle;
    s.mode = (ft == 0 || ft == 5) ? 1 : (ft == 2 ? 2 : 3);
  } else if (e_.gga) {
    fx.quality = qualityFromGga(e_.gga->quality);
  } else if (e_.gns) {
    fx.quality = qualityFromMode(e_.gns->mode[0]);
  } else if (e_.rmc || e_.gll) {
    const bool valid = e_.rmc ? e_.rmc->valid : e_.gll->valid;
    const char mode = e_.rmc ? e_.rmc->mode : e_.gll->mode;
    fx.quality = !valid ? FixQuality::kNone : mode ? qualityFromMode(mode) : FixQuality::kSingle;
  }
  if (!s.has_position) fx.quality = FixQuality::kNone;
  if (!e_.pvt && !e_.status) {
    if (fx.quality == FixQuality::kNone) s.mode = (e_.gga || e_.gns || e_.rmc || e_.gll || e_.gsa) ? 1 : 0;
    else if (e_.gsa && e_.gsa->fix_type >= 2) s.mode = e_.gsa->fix_type;
    else s.mode = fx.h_msl_m ? 3 : 2;
  }

  // ---- satellites, DOP ----------------------------------------------------------------------
  if (e_.pvt) fx.satellites = e_.pvt->num_sv;
  else if (e_.gga && e_.gga->satellites) fx.satellites = *e_.gga->satellites;
  else if (e_.gns && e_.gns->satellites) fx.satellites = *e_.gns->satellites;
  else if (e_.gsa) fx.satellites = e_.gsa->satellites_used;
  if (e_.dop) fx.hdop = e_.dop->hdop * 0.01;
  else if (e_.gga && e_.gga->hdop) fx.hdop = *e_.gga->hdop;
  else if (e_.gsa && e_.gsa->hdop) fx.hdop = *e_.gsa->hdop;
  else if (e_.gns && e_.gns->hdop) fx.hdop = *e_.gns->hdop;

  // ---- velocity -----------------------------------------------------------------------------
  if (e_.pvt) {
    s.speed_m_s = e_.pvt->g_speed_mm_s * 1e-3;
    s.course_deg = e_.pvt->head_mot_1e5deg * 1e-5;
  } else if (e_.rmc && e_.rmc->speed_knots) {
    s.speed_m_s = *e_.rmc->speed_knots * kKnotToMs;
    s.course_deg = e_.rmc->course_deg;
  } else if (e_.vtg && e_.vtg->speed_knots) {
    s.speed_m_s = *e_.vtg->speed_knots * kKnotToMs;
    s.course_deg = e_.vtg->course_true_deg;
  }

  // ---- covariance in ENU [m²] -----------------------------------------------------------
  using furrow::gnss::CovarianceSource;
  auto diag = [&](double e, double n, double u, CovarianceSource src) {
    fx.cov_enu_m2.setZero();
    fx.cov_enu_m2.diagonal() << e, n, u;
    fx.cov_source = src;
  };
  const bool gst_ok = e_.gst && e_.gst->sd_lat_m && e_.gst->sd_lon_m && e_.gst->sd_alt_m &&
                      (!e_.gst->utc_tod_ns || !e_.tod_ns || *e_.gst->utc_tod_ns == *e_.tod_ns);
  if (e_.cov && e_.cov->pos_cov_valid) {
    const auto& c = *e_.cov;
    fx.cov_enu_m2 << c.pos_ee, c.pos_ne, -c.pos_ed,  //
        c.pos_ne, c.pos_nn, -c.pos_nd,               //
        -c.pos_ed, -c.pos_nd, c.pos_dd;
    fx.cov_source = CovarianceSource::kReceiver;
  } else if (e_.hp && !e_.hp->invalidLlh()) {
    const double h = e_.hp->h_acc_0p1mm * 1e-4, v = e_.hp->v_acc_0p1mm * 1e-4;
    diag(h * h, h * h, v * v, CovarianceSource::kReceiver);
  } else if (e_.pvt && pvt_pos) {
    const double h = e_.pvt->h_acc_mm * 1e-3, v = e_.pvt->v_acc_mm * 1e-3;
    diag(h * h, h * h, v * v, CovarianceSource::kReceiver);
  } else if (gst_ok) {
    const double la = *e_.gst->sd_lat_m, lo = *e_.gst->sd_lon_m, al = *e_.gst->sd_alt_m;
    diag(lo * lo, la * la, al * al, CovarianceSource::kReceiver);
  } else if (fx.hdop > 0.0) {
    const double h = fx.hdop;
    diag(h * h, h * h, 4.0 * h * h, CovarianceSource::kHdop);
  }
  if (!fx.cov_enu_m2.allFinite() || fx.cov_enu_m2.diagonal().minCoeff() <= 0.0) {
    fx.cov_enu_m2.setIdentity();
    fx.cov_source = CovarianceSource::kDefault;
  }

  // ---- UTC ------------------------------------------------------------------------------------
  s.utc_tod_ns = e_.tod_ns;
  return s;
}

}  // namespace furrow::drivers::gnss
