#pragma once
/// @file
/// Association of GNSS fixes with keyframes by time stamp.
///
/// - `associateNearest`: Cremona et al. (2023), Sec. 3: a fix is attached to the keyframe
///   nearest in time when |Δt| is below a threshold, else it is discarded (and counted).
/// - `associatePropagated`: the variant that loses no fix to the threshold: the keyframe's pose
///   is carried to the fix's stamp by a caller-supplied `PoseAtTime` (IMU preintegration from
///   the keyframe), so every fix within the propagation horizon is used at its own time.
///
/// Fix and keyframe stamps share one time base (`t_ns`). Δt is always t_fix - t_keyframe.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <functional>
#include <numeric>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "furrow/common/error.hpp"
#include "furrow/common/types.hpp"
#include "furrow/gnss/fix.hpp"
#include "furrow/lie/se3.hpp"

namespace furrow::gnss {

/// What to do with fix stamps that are not in increasing order.
enum class UnsortedPolicy {
  kReject,           ///< throw TimeOrderError
  kSortWithWarning,  ///< process in time order, add a warning to the report
};

/// Why a fix was not used.
enum class DiscardReason : std::uint8_t {
  kOutsideThreshold = 0,  ///< no keyframe within the threshold (or propagation horizon)
  kDuplicateStamp,        ///< same stamp as an earlier fix (the first one is kept)
  kSuperseded,            ///< another fix was nearer in time to the same keyframe
  kNoKeyframes,           ///< there are no keyframes at all
  kNoPrediction,          ///< the pose-at-time callable could not carry the pose there
  kNonFinite,             ///< the fix position is NaN/Inf
};
inline constexpr std::size_t kNumDiscardReasons = 6;
inline const char* toString(DiscardReason r) {
  constexpr std::array<const char*, kNumDiscardReasons> names{
      "outside threshold", "duplicate stamp", "superseded", "no keyframes", "no prediction",
      "non-finite"};
  return names[static_cast<std::size_t>(r)];
}

struct AssociationConfig {
  TimeNs max_dt_ns = 50'000'000;     ///< |Δt| threshold [ns] (nearest) / horizon (propagated)
  bool one_fix_per_keyframe = true;  ///< nearest: keep only the nearest fix of each keyframe
  bool propagate_backward = false;   ///< propagated: allow carrying a pose back in time
  UnsortedPolicy unsorted = UnsortedPolicy::kReject;
};

/// One used fix.
struct FixLink {
  std::size_t fix = 0;       ///< index into the caller's fix sequence
  std::size_t keyframe = 0;  ///< index into the caller's keyframe sequence
  TimeNs dt_ns = 0;          ///< t_fix - t_keyframe [ns]
  std::optional<SE3<double>> T_W_B;  ///< propagated: body pose at the fix stamp
};

/// Summary of Δt over the used fixes [s] (signed Δt; `max_abs_s` of |Δt|).
struct DtStats {
  double min_s = 0, max_s = 0, mean_s = 0, median_s = 0, std_s = 0, max_abs_s = 0;
};

struct AssociationReport {
  std::size_t n_fixes = 0, n_used = 0, n_discarded = 0;
  std::array<std::size_t, kNumDiscardReasons> discarded_by_reason{};
  std::vector<double> dt_s;  ///< Δt of every used fix [s], in fix order (for histograms)
  DtStats dt;
  std::vector<std::string> warnings;
  std::size_t discarded(DiscardReason r) const { return discarded_by_reason[static_cast<std::size_t>(r)]; }
  /// One line for logs: "used 95/100 fixes, discarded 5 (outside threshold 5), |dt| max 0.031 s ...".
  std::string summary() const {
    std::string s = "used " + std::to_string(n_used) + "/" + std::to_string(n_fixes) +
                    " fixes, discarded " + std::to_string(n_discarded);
    bool first = true;
    for (std::size_t i = 0; i < kNumDiscardReasons; ++i) {
      if (discarded_by_reason[i] == 0) continue;
      s += (first ? " (" : ", ") + std::string(toString(DiscardReason(i))) + " " +
           std::to_string(discarded_by_reason[i]);
      first = false;
    }
    if (!first) s += ")";
    if (n_used > 0)
      s += "; dt [s] min " + std::to_string(dt.min_s) + " median " + std::to_string(dt.median_s) +
           " max " + std::to_string(dt.max_s) + " std " + std::to_string(dt.std_s);
    return s;
  }
};

struct Association {
  std::vector<FixLink> links;  ///< used fixes, in time order
  std::vector<std::pair<std::size_t, DiscardReason>> discarded;
  AssociationReport report;
};

/// Carries keyframe `k`'s body pose T_W_B to time `t_ns` (e.g. by IMU preintegration from the
/// keyframe); returns nullopt when it cannot (no IMU data, horizon exceeded...).
using PoseAtTime = std::function<std::optional<SE3<double>>(std::size_t keyframe, TimeNs t_ns)>;

namespace detail {

inline void requireStrictlyIncreasing(std::span<const TimeNs> t, const char* what) {
  for (std::size_t i = 1; i < t.size(); ++i)
    if (t[i] <= t[i - 1])
      throw TimeOrderError(std::string(what) + " stamps must increase strictly: element " +
                           std::to_string(i) + " (" + std::to_string(t[i]) + " ns) after " +
                           std::to_string(t[i - 1]) + " ns");
}

/// Fix indices in time order (stable), applying the unsorted policy.
inline std::vector<std::size_t> fixOrder(std::span<const TimeNs> t, UnsortedPolicy policy,
                                         AssociationReport& rep) {
  std::vector<std::size_t> order(t.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  for (std::size_t i = 1; i < t.size(); ++i) {
    if (t[i] < t[i - 1]) {
      if (policy == UnsortedPolicy::kReject)
        throw TimeOrderError("GNSS fix stamps go backwards at fix " + std::to_string(i) + " (" +
                             std::to_string(t[i]) + " ns after " + std::to_string(t[i - 1]) + " ns)");
      rep.warnings.push_back("GNSS fix stamps were not in time order (first at fix " +
                             std::to_string(i) + "); sorted before association");
      std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return t[a] < t[b]; });
      break;
    }
  }
  return order;
}

/// Index of the keyframe nearest to t (ties → the earlier keyframe). kf non-empty, sorted.
inline std::size_t nearestKeyframe(std::span<const TimeNs> kf, TimeNs t) {
  const auto it = std::lower_bound(kf.begin(), kf.end(), t);
  if (it == kf.begin()) return 0;
  if (it == kf.end()) return kf.size() - 1;
  const std::size_t j = static_cast<std::size_t>(it - kf.begin());
  return (kf[j] - t) < (t - kf[j - 1]) ? j : j - 1;
}

inline void finish(Association& a, std::size_t n_fixes) {
  auto& r = a.report;
  std::sort(a.links.begin(), a.links.end(), [](const FixLink& x, const FixLink& y) { return x.fix < y.fix; });
  r.n_fixes = n_fixes;
  r.n_used = a.links.size();
  r.n_discarded = a.discarded.size();
  r.discarded_by_reason = {};
  r.dt = DtStats{};
  for (const auto& d : a.discarded) ++r.discarded_by_reason[static_cast<std::size_t>(d.second)];
  r.dt_s.clear();
  for (const auto& l : a.links) r.dt_s.push_back(nsToSeconds(l.dt_ns));
  if (r.dt_s.empty()) return;
  std::vector<double> v = r.dt_s;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  r.dt.min_s = v.front();
  r.dt.max_s = v.back();
  r.dt.median_s = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  r.dt.mean_s = std::accumulate(v.begin(), v.end(), 0.0) / double(n);
  double ss = 0, ma = 0;
  for (double x : v) {
    ss += (x - r.dt.mean_s) * (x - r.dt.mean_s);
    ma = std::max(ma, std::abs(x));
  }
  r.dt.std_s = std::sqrt(ss / double(n));
  r.dt.max_abs_s = ma;
}

}  // namespace detail

/// Nearest-keyframe association (the paper's rule). `fix_t_ns[i]` are the fix stamps,
/// `kf_t_ns[k]` the keyframe stamps (strictly increasing, else TimeOrderError). A fix is used
/// when |t_fix - t_kf| ≤ `cfg.max_dt_ns` for its nearest keyframe; with `one_fix_per_keyframe`
/// only the nearest such fix of each keyframe is kept (ties → the earlier fix).
inline Association associateNearest(std::span<const TimeNs> fix_t_ns, std::span<const TimeNs> kf_t_ns,
                                    const AssociationConfig& cfg = {}) {
  if (cfg.max_dt_ns < 0) throw InvalidInput("association threshold must be non-negative");
  detail::requireStrictlyIncreasing(kf_t_ns, "keyframe");
  Association a;
  const auto order = detail::fixOrder(fix_t_ns, cfg.unsorted, a.report);
  std::vector<std::optional<std::size_t>> best_of_kf(kf_t_ns.size());  // index into a.links
  std::optional<TimeNs> prev;
  for (const std::size_t i : order) {
    const TimeNs t = fix_t_ns[i];
    if (prev && *prev == t) {
      a.discarded.emplace_back(i, DiscardReason::kDuplicateStamp);
      continue;
    }
    prev = t;
    if (kf_t_ns.empty()) {
      a.discarded.emplace_back(i, DiscardReason::kNoKeyframes);
      continue;
    }
    const std::size_t k = detail::nearestKeyframe(kf_t_ns, t);
    const TimeNs dt = t - kf_t_ns[k];
    if (std::abs(dt) > cfg.max_dt_ns) {
      a.discarded.emplace_back(i, DiscardReason::kOutsideThreshold);
      continue;
    }
    if (cfg.one_fix_per_keyframe && best_of_kf[k]) {
      FixLink& held = a.links[*best_of_kf[k]];
      if (std::abs(dt) < std::abs(held.dt_ns)) {
        a.discarded.emplace_back(held.fix, DiscardReason::kSuperseded);
        held = FixLink{i, k, dt, std::nullopt};
      } else {
        a.discarded.emplace_back(i, DiscardReason::kSuperseded);
      }
      continue;
    }
    best_of_kf[k] = a.links.size();
    a.links.push_back(FixLink{i, k, dt, std::nullopt});
  }
  detail::finish(a, fix_t_ns.size());
  return a;
}

/// Fix-vector convenience overload (fixes with a NaN/Inf position are discarded as kNonFinite).
inline Association associateNearest(const std::vector<Fix>& fixes, std::span<const TimeNs> kf_t_ns,
                                    const AssociationConfig& cfg = {}) {
  std::vector<TimeNs> t;
  std::vector<std::size_t> idx;
  std::vector<std::size_t> bad;
  for (std::size_t i = 0; i < fixes.size(); ++i) {
    const Fix& f = fixes[i];
    if (std::isfinite(f.lat_deg) && std::isfinite(f.lon_deg) && std::isfinite(f.h_ellipsoid_m)) {
      t.push_back(f.t_ns);
      idx.push_back(i);
    } else {
      bad.push_back(i);
    }
  }
  Association a = associateNearest(t, kf_t_ns, cfg);
  for (auto& l : a.links) l.fix = idx[l.fix];
  for (auto& d : a.discarded) d.first = idx[d.first];
  for (std::size_t i : bad) a.discarded.emplace_back(i, DiscardReason::kNonFinite);
  detail::finish(a, fixes.size());
  return a;
}

/// Propagated association: each fix goes to the latest keyframe at or before it (or, with
/// `propagate_backward`, the nearest keyframe), and `pose_at(k, t_fix)` gives the body pose at the
/// fix's own stamp. Discarded only beyond the horizon |Δt| > `cfg.max_dt_ns`, when the callable
/// returns nullopt, for duplicate stamps, or before the first keyframe (without backward
/// propagation: counted as outside threshold). Several fixes may share a keyframe.
inline Association associatePropagated(std::span<const TimeNs> fix_t_ns, std::span<const TimeNs> kf_t_ns,
                                       const PoseAtTime& pose_at, const AssociationConfig& cfg = {}) {
  if (!pose_at) throw InvalidInput("associatePropagated needs a pose-at-time callable");
  if (cfg.max_dt_ns < 0) throw InvalidInput("propagation horizon must be non-negative");
  detail::requireStrictlyIncreasing(kf_t_ns, "keyframe");
  Association a;
  const auto order = detail::fixOrder(fix_t_ns, cfg.unsorted, a.report);
  std::optional<TimeNs> prev;
  for (const std::size_t i : order) {
    const TimeNs t = fix_t_ns[i];
    if (prev && *prev == t) {
      a.discarded.emplace_back(i, DiscardReason::kDuplicateStamp);
      continue;
    }
    prev = t;
    if (kf_t_ns.empty()) {
      a.discarded.emplace_back(i, DiscardReason::kNoKeyframes);
      continue;
    }
    std::size_t k;
    if (cfg.propagate_backward) {
      k = detail::nearestKeyframe(kf_t_ns, t);
    } else {
      const auto it = std::upper_bound(kf_t_ns.begin(), kf_t_ns.end(), t);
      if (it == kf_t_ns.begin()) {
        a.discarded.emplace_back(i, DiscardReason::kOutsideThreshold);
        continue;
      }
      k = static_cast<std::size_t>(it - kf_t_ns.begin()) - 1;
    }
    const TimeNs dt = t - kf_t_ns[k];
    if (std::abs(dt) > cfg.max_dt_ns) {
      a.discarded.emplace_back(i, DiscardReason::kOutsideThreshold);
      continue;
    }
    std::optional<SE3<double>> T = pose_at(k, t);
    if (!T) {
      a.discarded.emplace_back(i, DiscardReason::kNoPrediction);
      continue;
    }
    a.links.push_back(FixLink{i, k, dt, std::move(T)});
  }
  detail::finish(a, fix_t_ns.size());
  return a;
}

}  // namespace furrow::gnss
