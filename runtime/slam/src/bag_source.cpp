// ROS1 bag reader (see bag_source.hpp for the mapping of topics, time stamps and errors).
//
// The ROS1 messages come from ros1_messages.hpp, which makes them usable in C++20, so this file
// is compiled as C++20 like the rest of furrow_slam.
#include "furrow/slam/bag_source.hpp"

#include <rosbag/bag.h>
#include <rosbag/view.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "furrow/common/error.hpp"
#include "ros1_messages.hpp"

namespace furrow::slam {

namespace {

using ros1::RosFix;
using ros1::RosImage;
using ros1::RosImu;
using ros1::RosStatus;

enum class Kind { kLeft = 0, kRight = 1, kImu, kGnss };

TimeNs toNs(const ros::Time& t) { return static_cast<TimeNs>(t.toNSec()); }

std::string seconds(TimeNs t_ns) {
  std::ostringstream s;
  s.precision(9);
  s << std::fixed << nsToSeconds(t_ns) << " s";
  return s.str();
}

std::string millis(TimeNs dt_ns) {
  std::ostringstream s;
  s << double(dt_ns) * 1e-6 << " ms";
  return s.str();
}

template <class RosString>
std::string plain(const RosString& s) {
  return std::string(s.begin(), s.end());
}

/// Sensor time of a message: its header stamp, or the record time when the stamp is zero.
template <class Msg>
TimeNs sensorTime(const Msg& m, TimeNs t_record_ns) {
  return m.header.stamp.isZero() ? t_record_ns : toNs(m.header.stamp);
}

/// The message type name and MD5 sum the reader expects on a topic of this kind.
const char* expectedType(Kind k) {
  switch (k) {
    case Kind::kLeft:
    case Kind::kRight: return ros::message_traits::DataType<RosImage>::value();
    case Kind::kImu: return ros::message_traits::DataType<RosImu>::value();
    case Kind::kGnss: return ros::message_traits::DataType<RosFix>::value();
  }
  return "";
}

const char* expectedMd5(Kind k) {
  switch (k) {
    case Kind::kLeft:
    case Kind::kRight: return ros::message_traits::MD5Sum<RosImage>::value();
    case Kind::kImu: return ros::message_traits::MD5Sum<RosImu>::value();
    case Kind::kGnss: return ros::message_traits::MD5Sum<RosFix>::value();
  }
  return "";
}

/// 8-bit grey copy of an image message, or an error message in `error`.
cv::Mat toGrey(const RosImage& m, std::string& error) {
  const std::string enc = plain(m.encoding);
  int channels = 0;
  int code = -1;
  if (enc == "mono8") {
    channels = 1;
  } else if (enc == "bgr8") {
    channels = 3;
    code = cv::COLOR_BGR2GRAY;
  } else if (enc == "rgb8") {
    channels = 3;
    code = cv::COLOR_RGB2GRAY;
  } else if (enc == "bgra8") {
    channels = 4;
    code = cv::COLOR_BGRA2GRAY;
  } else if (enc == "rgba8") {
    channels = 4;
    code = cv::COLOR_RGBA2GRAY;
  } else {
    error = "unknown image encoding '" + enc + "' (mono8, bgr8, rgb8, bgra8, rgba8 are read)";
    return {};
  }
  constexpr std::uint32_t kMaxSide = 1u << 15;
  if (m.width == 0 || m.height == 0 || m.width > kMaxSide || m.height > kMaxSide) {
    error = "image size " + std::to_string(m.width) + "x" + std::to_string(m.height) + " is empty or too large";
    return {};
  }
  const std::uint64_t row_bytes = std::uint64_t(m.width) * std::uint64_t(channels);
  if (m.step < row_bytes) {
    error = "step " + std::to_string(m.step) + " is less than width x channels = " + std::to_string(row_bytes);
    return {};
  }
  const std::uint64_t expected = std::uint64_t(m.step) * m.height;
  if (m.data.size() != expected) {
    error = "data has " + std::to_string(m.data.size()) + " bytes, step x height = " + std::to_string(expected);
    return {};
  }
  // The message outlives the wrapper; the result is a copy either way.
  const cv::Mat wrapped(int(m.height), int(m.width), CV_8UC(channels), const_cast<std::uint8_t*>(m.data.data()),
                        std::size_t(m.step));
  cv::Mat grey;
  if (code < 0)
    grey = wrapped.clone();
  else
    cv::cvtColor(wrapped, grey, code);
  return grey;
}

/// gnss::Fix from a NavSatFix, or an error message in `error`.
std::optional<gnss::Fix> toFix(const RosFix& m, TimeNs t_ns, double unknown_sigma_m, std::string& error) {
  gnss::Fix f;
  f.t_ns = t_ns;
  switch (m.status.status) {
    case RosStatus::STATUS_NO_FIX: f.quality = gnss::FixQuality::kNone; break;
    case RosStatus::STATUS_FIX: f.quality = gnss::FixQuality::kSingle; break;
    case RosStatus::STATUS_SBAS_FIX: f.quality = gnss::FixQuality::kDgps; break;
    case RosStatus::STATUS_GBAS_FIX: f.quality = gnss::FixQuality::kRtkFloat; break;
    default: error = "unknown status " + std::to_string(int(m.status.status)); return std::nullopt;
  }
  if (!std::isfinite(m.latitude) || !std::isfinite(m.longitude) || !std::isfinite(m.altitude) ||
      std::abs(m.latitude) > 90.0 || std::abs(m.longitude) > 180.0) {
    std::ostringstream s;
    s << "position is not a valid latitude/longitude/altitude (" << m.latitude << ", " << m.longitude << ", "
      << m.altitude << "; status " << int(m.status.status) << ")";
    error = s.str();
    return std::nullopt;
  }
  f.lat_deg = m.latitude;
  f.lon_deg = m.longitude;
  f.h_ellipsoid_m = m.altitude;
  Mat3<double> cov;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) cov(r, c) = m.position_covariance[std::size_t(3 * r + c)];
  switch (m.position_covariance_type) {
    case RosFix::COVARIANCE_TYPE_UNKNOWN:
      f.cov_enu_m2 = unknown_sigma_m * unknown_sigma_m * Mat3<double>::Identity();
      f.cov_source = gnss::CovarianceSource::kDefault;
      return f;
    case RosFix::COVARIANCE_TYPE_APPROXIMATED: f.cov_source = gnss::CovarianceSource::kHdop; break;
    case RosFix::COVARIANCE_TYPE_DIAGONAL_KNOWN:
      cov = Mat3<double>(cov.diagonal().asDiagonal());
      f.cov_source = gnss::CovarianceSource::kReceiver;
      break;
    case RosFix::COVARIANCE_TYPE_KNOWN: f.cov_source = gnss::CovarianceSource::kReceiver; break;
    default:
      error = "unknown position_covariance_type " + std::to_string(int(m.position_covariance_type));
      return std::nullopt;
  }
  const double scale = cov.cwiseAbs().maxCoeff();
  const bool spd = cov.allFinite() && (cov - cov.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * scale &&
                   cov.llt().info() == Eigen::Success && cov.diagonal().minCoeff() > 0.0;
  if (!spd) {
    std::ostringstream s;
    s << "position_covariance is not symmetric positive definite: [";
    for (std::size_t i = 0; i < 9; ++i) s << (i ? ", " : "") << m.position_covariance[i];
    s << "]";
    error = s.str();
    return std::nullopt;
  }
  f.cov_enu_m2 = cov;
  if (f.cov_source == gnss::CovarianceSource::kHdop) f.hdop = std::sqrt(cov(0, 0));
  return f;
}

}  // namespace

struct BagSource::Impl {
  struct PendingImage {
    TimeNs t_ns = 0;
    cv::Mat grey;         // empty when the image could not be decoded
    std::string error;    // why it could not
  };
  struct Ready {
    SensorEvent event;
    std::string origin;   // topic, for messages about it
  };

  std::filesystem::path path;
  BagSourceOptions opt;
  rosbag::Bag bag;
  std::unique_ptr<rosbag::View> view;
  rosbag::View::iterator it, end;
  bool exhausted = false;
  std::vector<BagTopic> topics;
  std::map<std::string, Kind> kinds;
  std::int64_t frames = 0;

  std::deque<PendingImage> pending[2];  // left, right images waiting for their partner
  std::multimap<TimeNs, Ready> ready;   // events by sensor time (insertion order among equals)
  TimeNs newest_ns = std::numeric_limits<TimeNs>::min();  // newest record time or stamp seen
  std::optional<TimeNs> last_emitted_ns;

  const std::string& topicOf(Kind k) const { return k == Kind::kLeft ? opt.left_topic : opt.right_topic; }
  std::string where() const { return "ROS1 bag '" + path.string() + "'"; }

  void push(TimeNs t_ns, SensorEvent e, const std::string& origin) {
    ready.emplace(t_ns, Ready{std::move(e), origin});
  }
  void problem(TimeNs t_ns, const std::string& origin, const std::string& message) {
    push(t_ns, SourceProblem{t_ns, where() + ", " + origin + " at " + seconds(t_ns) + ": " + message}, origin);
  }

  void image(Kind side, TimeNs t_ns, PendingImage img) {
    const int s = static_cast<int>(side), o = 1 - s;
    auto& other = pending[o];
    auto best = other.end();
    for (auto p = other.begin(); p != other.end(); ++p) {
      const TimeNs d = std::abs(p->t_ns - t_ns);
      if (d <= opt.max_pair_dt_ns && (best == other.end() || d < std::abs(best->t_ns - t_ns))) best = p;
    }
    if (best == other.end()) {
      img.t_ns = t_ns;
      pending[s].push_back(std::move(img));
      return;
    }
    PendingImage partner = std::move(*best);
    other.erase(best);
    img.t_ns = t_ns;
    PendingImage& left = side == Kind::kLeft ? img : partner;
    PendingImage& right = side == Kind::kLeft ? partner : img;
    const std::string origin = "stereo pair (" + opt.left_topic + ", " + opt.right_topic + ")";
    if (!left.error.empty() || !right.error.empty()) {
      std::string msg;
      if (!left.error.empty()) msg += "left image: " + left.error;
      if (!right.error.empty()) msg += std::string(msg.empty() ? "" : "; ") + "right image: " + right.error;
      problem(left.t_ns, origin, msg);
    } else if (left.grey.size() != right.grey.size()) {
      problem(left.t_ns, origin,
              "left image is " + std::to_string(left.grey.cols) + "x" + std::to_string(left.grey.rows) +
                  ", right image " + std::to_string(right.grey.cols) + "x" + std::to_string(right.grey.rows));
    } else {
      push(left.t_ns, StereoImages{left.t_ns, std::move(left.grey), std::move(right.grey)}, origin);
    }
  }

  /// Images whose partner can no longer arrive (stamp + tolerance before `complete_ns`).
  void expireImages(TimeNs complete_ns, bool all) {
    for (int s = 0; s < 2; ++s) {
      auto& q = pending[s];
      for (auto p = q.begin(); p != q.end();) {
        if (!all && p->t_ns + opt.max_pair_dt_ns >= complete_ns) {
          ++p;
          continue;
        }
        std::string msg = "no " + std::string(s == 0 ? "right" : "left") + " image within " +
                          millis(opt.max_pair_dt_ns);
        if (!p->error.empty()) msg = p->error + "; " + msg;
        problem(p->t_ns, topicOf(static_cast<Kind>(s)), msg);
        p = q.erase(p);
      }
    }
  }

  /// Reads the next message of the view into the buffers.
  void readOne() {
    const rosbag::MessageInstance& m = *it;
    const std::string topic = m.getTopic();
    const TimeNs t_record = toNs(m.getTime());
    newest_ns = std::max(newest_ns, t_record);
    const Kind kind = kinds.at(topic);  // the view holds the configured topics only
    try {
      switch (kind) {
        case Kind::kLeft:
        case Kind::kRight: {
          const auto msg = m.instantiate<RosImage>();
          if (!msg) return problem(t_record, topic, "not a sensor_msgs/Image");
          const TimeNs t = sensorTime(*msg, t_record);
          newest_ns = std::max(newest_ns, t);
          PendingImage img;
          img.grey = toGrey(*msg, img.error);
          image(kind, t, std::move(img));
          break;
        }
        case Kind::kImu: {
          const auto msg = m.instantiate<RosImu>();
          if (!msg) return problem(t_record, topic, "not a sensor_msgs/Imu");
          const TimeNs t = sensorTime(*msg, t_record);
          newest_ns = std::max(newest_ns, t);
          imu::ImuSampled s;
          s.t_ns = t;
          s.gyro = Vec3<double>(msg->angular_velocity.x, msg->angular_velocity.y, msg->angular_velocity.z);
          s.accel = Vec3<double>(msg->linear_acceleration.x, msg->linear_acceleration.y, msg->linear_acceleration.z);
          if (!s.allFinite()) return problem(t, topic, "angular_velocity or linear_acceleration is not finite");
          push(t, s, topic);
          break;
        }
        case Kind::kGnss: {
          const auto msg = m.instantiate<RosFix>();
          if (!msg) return problem(t_record, topic, "not a sensor_msgs/NavSatFix");
          const TimeNs t = sensorTime(*msg, t_record);
          newest_ns = std::max(newest_ns, t);
          std::string error;
          const auto fix = toFix(*msg, t, opt.unknown_covariance_sigma_m, error);
          if (!fix) return problem(t, topic, error);
          push(t, *fix, topic);
          break;
        }
      }
    } catch (const rosbag::BagException& e) {  // a damaged chunk: its messages are lost, the rest is read
      problem(t_record, topic, std::string("message cannot be read from the bag: ") + e.what());
    } catch (const std::exception& e) {  // deserialisation: stream overrun, absurd lengths
      problem(t_record, topic, std::string("message cannot be deserialised: ") + e.what());
    }
  }

  /// Time up to which every event has arrived (see the file comment of the header).
  TimeNs completeNs() const {
    if (exhausted) return std::numeric_limits<TimeNs>::max();
    if (newest_ns == std::numeric_limits<TimeNs>::min()) return newest_ns;
    return newest_ns - opt.reorder_window_ns;
  }
  TimeNs releaseNs() const {
    const TimeNs c = completeNs();
    if (c == std::numeric_limits<TimeNs>::max() || c == std::numeric_limits<TimeNs>::min()) return c;
    return c - 2 * opt.max_pair_dt_ns;
  }
};

BagSource::BagSource(const std::filesystem::path& bag, const BagSourceOptions& options) : impl_(new Impl) {
  Impl& s = *impl_;
  s.path = bag;
  s.opt = options;
  const auto& o = s.opt;
  if (o.left_topic.empty() || o.right_topic.empty() || o.left_topic == o.right_topic)
    throw InvalidInput("BagSource: left_topic and right_topic must be two different, non-empty topics (got '" +
                       o.left_topic + "', '" + o.right_topic + "')");
  if (o.max_pair_dt_ns < 0 || o.reorder_window_ns < 0 || o.max_pair_dt_ns > 10'000'000'000 ||
      o.reorder_window_ns > 100'000'000'000)
    throw InvalidInput("BagSource: max_pair_dt_ns must be in [0, 10 s] and reorder_window_ns in [0, 100 s] (got " +
                       std::to_string(o.max_pair_dt_ns) + ", " + std::to_string(o.reorder_window_ns) + ")");
  if (!std::isfinite(o.unknown_covariance_sigma_m) || o.unknown_covariance_sigma_m <= 0.0)
    throw InvalidInput("BagSource: unknown_covariance_sigma_m must be finite and > 0 [m]");

  std::error_code ec;
  if (!std::filesystem::is_regular_file(bag, ec))
    throw InvalidInput(s.where() + " does not exist or is not a regular file");
  try {
    s.bag.open(bag.string(), rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    throw InvalidInput(s.where() + " cannot be opened (not a readable ROS1 bag: corrupt, truncated or unindexed): " +
                       e.what());
  }

  const std::pair<const std::string*, Kind> wanted[] = {
      {&o.left_topic, Kind::kLeft}, {&o.right_topic, Kind::kRight},
      {&o.imu_topic, Kind::kImu},   {&o.gnss_topic, Kind::kGnss}};
  std::vector<std::string> query;
  try {
    rosbag::View all(s.bag);
    std::map<std::string, BagTopic> by_name;
    std::map<std::string, std::string> md5;
    for (const rosbag::ConnectionInfo* c : all.getConnections()) {
      BagTopic& t = by_name[c->topic];
      t.name = c->topic;
      t.datatype = c->datatype;
      md5[c->topic] = c->md5sum;
    }
    for (auto& [name, t] : by_name) {
      t.messages = static_cast<std::int64_t>(rosbag::View(s.bag, rosbag::TopicQuery(name)).size());
      s.topics.push_back(t);
    }
    for (const auto& [topic, kind] : wanted) {
      if (topic->empty()) continue;
      const auto t = by_name.find(*topic);
      if (t == by_name.end()) continue;
      if (t->second.datatype != expectedType(kind))
        throw InvalidInput(s.where() + ": topic " + *topic + " has type " + t->second.datatype + ", expected " +
                           expectedType(kind));
      if (md5[*topic] != "*" && md5[*topic] != expectedMd5(kind))
        throw InvalidInput(s.where() + ": topic " + *topic + " has another definition of " + t->second.datatype +
                           " (MD5 " + md5[*topic] + ", expected " + expectedMd5(kind) + ")");
      s.kinds[*topic] = kind;
      query.push_back(*topic);
    }
    const auto count = [&](const std::string& name) {
      const auto t = by_name.find(name);
      return t == by_name.end() ? std::int64_t(0) : t->second.messages;
    };
    s.frames = std::min(count(o.left_topic), count(o.right_topic));
  } catch (const rosbag::BagException& e) {
    throw InvalidInput(s.where() + ": cannot read the index: " + e.what());
  }
  if (query.empty()) {
    std::string list;
    for (const auto& t : s.topics) list += (list.empty() ? "" : ", ") + t.name + " (" + t.datatype + ")";
    throw InvalidInput(s.where() + " has none of the topics " + o.left_topic + ", " + o.right_topic +
                       (o.imu_topic.empty() ? "" : ", " + o.imu_topic) +
                       (o.gnss_topic.empty() ? "" : ", " + o.gnss_topic) +
                       "; it has: " + (list.empty() ? "none" : list));
  }
  if (s.kinds.count(o.left_topic) != s.kinds.count(o.right_topic))
    throw InvalidInput(s.where() + " has only one of the image topics " + o.left_topic + " and " + o.right_topic);
  try {
    s.view = std::make_unique<rosbag::View>(s.bag, rosbag::TopicQuery(query));
    s.it = s.view->begin();
    s.end = s.view->end();
  } catch (const rosbag::BagException& e) {
    throw InvalidInput(s.where() + ": cannot start reading: " + e.what());
  }
}

BagSource::~BagSource() = default;

std::optional<SensorEvent> BagSource::next() {
  Impl& s = *impl_;
  while (true) {
    if (!s.ready.empty() && s.ready.begin()->first <= s.releaseNs()) {
      auto node = s.ready.extract(s.ready.begin());
      Impl::Ready& r = node.mapped();
      const TimeNs t = node.key();
      if (s.last_emitted_ns && t < *s.last_emitted_ns) {
        // Keep the stream non-decreasing: the problem carries the last delivered time.
        const bool was_problem = std::holds_alternative<SourceProblem>(r.event);
        std::string msg = s.where() + ", " + r.origin + " at " + seconds(t) + ": stamp goes back in time behind " +
                          seconds(*s.last_emitted_ns) + " (beyond the reorder window of " +
                          millis(s.opt.reorder_window_ns) + "); skipped";
        if (was_problem) msg += " (" + std::get<SourceProblem>(r.event).message + ")";
        return SourceProblem{*s.last_emitted_ns, msg};
      }
      s.last_emitted_ns = t;
      return std::move(r.event);
    }
    if (s.exhausted) {
      if (s.ready.empty()) return std::nullopt;
      continue;
    }
    if (s.it == s.end) {
      s.exhausted = true;
      s.expireImages(0, true);
      continue;
    }
    s.readOne();
    ++s.it;
    s.expireImages(s.completeNs(), false);
  }
}

std::int64_t BagSource::expectedFrames() const { return impl_->frames; }

const std::vector<BagTopic>& BagSource::topics() const { return impl_->topics; }

const std::filesystem::path& BagSource::path() const { return impl_->path; }

}  // namespace furrow::slam
