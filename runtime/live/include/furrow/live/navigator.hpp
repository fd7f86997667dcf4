#pragma once
/// @file
/// The pose `furrow-run` publishes, between and without SLAM frames: an `imu::InsFilter`
/// (GNSS-inertial error-state Kalman filter, furrow/imu/ins_filter.hpp) that
/// - is reset to every SLAM frame tracked against the map (`kVisual`), and carries that pose
///   forward with the IMU samples that arrived since the frame's exposure, so the pose is
///   available at the IMU rate and without the frame's processing latency; meanwhile it learns
///   how the fixes sit against the SLAM's map (their mean offset in the world frame, from the
///   receiver's slow bias and the geo-reference's error: a low-pass of fix − pose over
///   `gnss_offset_tau_s`);
/// - when the camera fails or is blind (no tracked frame for `visual_timeout_s`), keeps
///   navigating on the IMU corrected by the GNSS fixes (`kGnssInertial`), in the world frame of
///   the last visual map, through that map's geo-reference, less the learnt offset (so the output
///   does not jump to where the receiver says it is); a SLAM map reset does not move the
///   output: the new map is adopted once it is geo-referenced itself (or at once when there is
///   no GNSS to carry on with);
/// - without GNSS as well, dead-reckons on the IMU alone (`kInertial`) for at most
///   `max_inertial_s`, then gives no pose (`kNone`) until a frame restarts it (a fix does not:
///   a pose that drifted that long is not worth correcting); a gap in the IMU samples (more than
///   5 periods) also stops it until the next frame.
///
/// Fixes and frames refer to the past (the receiver's latency, the frame's exposure): the
/// navigator keeps the last `history_s` of IMU samples with the filter's state after each, puts
/// a frame or fix at its own time between two samples and integrates the samples after it again.
/// Memory is fixed at construction (a ring of samples); nothing allocates per sample.
///
/// Time stamps are `int64_t` ns on the SLAM's clock (CLOCK_MONOTONIC live).
#include <cstdint>
#include <optional>
#include <vector>

#include "furrow/gnss/enu.hpp"
#include "furrow/gnss/fix.hpp"
#include "furrow/imu/imu_sample.hpp"
#include "furrow/imu/ins_filter.hpp"
#include "furrow/slam/system.hpp"

namespace furrow::live {

/// Where the published pose comes from.
enum class NavMode : std::uint8_t {
  kNone,          ///< no pose: no frame yet, or dead reckoning beyond max_inertial_s
  kVisual,        ///< the last tracked SLAM frame, carried forward with the IMU
  kGnssInertial,  ///< IMU propagation corrected by GNSS fixes (camera failed or blind)
  kInertial,      ///< IMU propagation only, for at most max_inertial_s
};
const char* toString(NavMode m);

struct NavigatorOptions {
  imu::ImuNoise<double> noise;                            ///< the IMU's densities (rig)
  Vec3<double> gravity = imu::defaultGravity<double>();   ///< in the SLAM's world frame [m/s²]
  Vec3<double> t_B_A = Vec3<double>::Zero();              ///< GNSS antenna in the body frame [m]
  double visual_timeout_s = 0.5;  ///< a tracked frame older than this is no longer visual [s]
  double gnss_timeout_s = 2.0;    ///< GNSS-inertial needs a fix applied within this [s]
  double max_inertial_s = 5.0;    ///< IMU-only propagation gives a pose for this long [s]
  double history_s = 2.0;         ///< IMU samples kept to put late frames and fixes in place [s]
  double imu_rate_hz = 200.0;     ///< nominal IMU rate [Hz] (sizes the history ring)
  /// Standard deviations given to a SLAM frame's state when the filter is reset to it (the
  /// SLAM's marginals are not computed per frame): roll/pitch, yaw [rad], position [m],
  /// velocity [m/s], gyro bias [rad/s], accel bias [m/s²].
  double sigma_tilt_rad = 0.002, sigma_yaw_rad = 0.005, sigma_pos_m = 0.02, sigma_vel_m_s = 0.02,
         sigma_bg_rad_s = 2e-4, sigma_ba_m_s2 = 0.02;
  /// Time constant of the learnt offset between the fixes and the map [s].
  double gnss_offset_tau_s = 10.0;
  double gate_chi2 = 16.27;       ///< fix gate on the normalised innovation (χ², 3 dof)
};

/// The published pose.
struct NavOutput {
  TimeNs t_ns = 0;        ///< [ns] the latest IMU sample's time
  NavStated state;        ///< body (IMU) state in the world frame of map `map_id`
  int map_id = 0;         ///< the SLAM map whose world frame `state` is in
  NavMode mode = NavMode::kNone;
  /// That map's geo-reference, when it has one (T_E_W, the ENU origin).
  std::optional<slam::System::GeoReference> geo;
  double since_correction_s = 0;  ///< time since the last frame or applied fix [s]
  Vec3<double> omega_B = Vec3<double>::Zero();  ///< body rate, the last gyro sample less the bias [rad/s]
};

class Navigator {
 public:
  /// Throws furrow::InvalidInput for invalid noise or non-positive times.
  explicit Navigator(const NavigatorOptions& options);

  /// A new IMU sample (time order; an older or equal stamp, or a non-finite sample, is dropped
  /// and counted).
  void addImu(const imu::ImuSampled& s);
  /// A processed SLAM frame and the SLAM's current geo-reference (`System::geoReference()`).
  /// Frames tracked against the map (`kOk`) reset the filter (see the file comment); others only
  /// count.
  void addFrame(const slam::FramePose& f, const std::optional<slam::System::GeoReference>& geo);
  /// A GNSS fix (its t_ns on the SLAM's clock). Used only when the navigator is not visual and
  /// has a geo-reference; stale fixes (older than the history) are ignored.
  void addGnss(const gnss::Fix& fix);

  /// The pose at the latest IMU sample; nullopt in `kNone`.
  std::optional<NavOutput> current() const;
  /// The mode at the latest IMU sample.
  NavMode mode() const;
  /// The newest IMU sample's time [ns] (0 before any).
  TimeNs imuTimeNs() const { return size_ ? slot(size_ - 1).sample.t_ns : 0; }
  /// The learnt offset of the fixes against the map, in the world frame [m] (zero before any).
  const Vec3<double>& gnssOffset() const { return offset_W_; }

  struct Stats {
    std::uint64_t imu = 0, imu_dropped = 0;           ///< samples integrated / dropped
    std::uint64_t imu_gaps = 0;  ///< gaps of more than 5 sample periods (≥ 50 ms): the filter restarted at the next frame
    std::uint64_t frames_reset = 0, frames_ignored = 0;  ///< frames the filter was reset to / not
    std::uint64_t fixes_applied = 0, fixes_gated = 0, fixes_invalid = 0;
    std::uint64_t fixes_learned = 0;  ///< while visual: taken into the fix-to-map offset
    std::uint64_t fixes_ignored = 0;  ///< without a geo-reference or pose, stale, or beyond the offset's gate
    std::uint64_t maps_adopted = 0;   ///< SLAM map changes followed
  };
  const Stats& stats() const { return stats_; }

 private:
  struct Slot {
    imu::ImuSampled sample;
    imu::InsFilter<double>::State state;
    imu::InsFilter<double>::Cov P;
    bool valid = false;  // the filter was initialised at this sample
  };
  using Filter = imu::InsFilter<double>;
  Slot& slot(std::size_t i) { return ring_[(head_ + i) % ring_.size()]; }
  const Slot& slot(std::size_t i) const { return ring_[(head_ + i) % ring_.size()]; }
  /// A frame (reset to x, P) or a fix (z, cov in W) at its own time t_ns.
  struct Event {
    TimeNs t_ns = 0;
    bool is_frame = false;
    NavStated x;
    Filter::Cov P = Filter::Cov::Zero();
    Vec3<double> z = Vec3<double>::Zero();
    Mat3<double> cov = Mat3<double>::Identity();
    // after it was applied: the filter there, and the measurement at t (interpolated)
    NavStated x_after;
    Filter::Cov P_after = Filter::Cov::Zero();
    imu::ImuSampled meas;
    bool valid = false;
  };
  /// Puts an event at its time between two kept samples: the filter from the sample before it
  /// (or from an event already placed earlier in the same interval, which is not in any slot),
  /// propagated to t, the event applied (and that other event again, when it is later), then the
  /// kept samples after t integrated again. nullopt: not placed (older than the history, nothing
  /// known before a fix, a fix superseded by a later frame of the same interval); otherwise the
  /// fix's update result (a frame: kApplied when the filter was reset to it).
  std::optional<Filter::UpdateResult> place(Event e);
  bool applyEvent(const Event& e);
  /// The measurement at t, interpolated between kept sample k and the next one (held after the
  /// newest).
  imu::ImuSampled measurementAt(std::size_t k, TimeNs t_ns) const;
  void learnOffset(const gnss::Fix& fix, const Vec3<double>& z_W, const Mat3<double>& cov_W);
  void storeLatest();
  Filter::Cov frameCovariance(const NavStated& x) const;
  /// The state at t from the kept samples around it (position and velocity interpolated,
  /// rotation by slerp); nullopt outside them or before the filter started.
  std::optional<NavStated> stateAt(TimeNs t_ns) const;
  NavMode modeAt(TimeNs t_ns) const;

  NavigatorOptions o_;
  TimeNs max_step_ns_ = 0;  // the longest IMU interval integrated as one step [ns]
  Filter filter_;
  std::vector<Slot> ring_;
  std::size_t head_ = 0, size_ = 0;
  imu::ImuSampled meas_;  // the measurement at the filter's time
  bool have_meas_ = false;
  int map_id_ = -1;
  std::optional<slam::System::GeoReference> geo_;
  std::optional<gnss::LocalEnu> enu_;
  TimeNs last_visual_ns_ = 0, last_fix_ns_ = 0, last_correction_ns_ = 0;
  bool have_visual_ = false, have_fix_ = false;
  Vec3<double> offset_W_ = Vec3<double>::Zero();
  TimeNs offset_t_ns_ = 0, refused_since_ns_ = -1;
  gnss::FixQuality offset_quality_ = gnss::FixQuality::kNone;
  bool have_offset_ = false;
  TimeNs last_fix_seen_ns_ = 0;  // any fix received (learnt or applied)
  bool have_fix_seen_ = false;
  Event gap_;  // the last event placed (between two samples: in no slot)
  Stats stats_;
};

}  // namespace furrow::live
