// ROS1 bag output through Debian's rosbag_storage and sensor_msgs (the Rosario dataset format).
#include <rosbag/bag.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/NavSatFix.h>

#include <cstring>

#include "furrow/common/error.hpp"
#include "furrow/sim/writers.hpp"

namespace furrow::sim {

namespace {
ros::Time rosTime(TimeNs t_ns) {
  ros::Time t;
  t.fromNSec(static_cast<std::uint64_t>(t_ns));
  return t;
}
}  // namespace

struct BagWriter::Impl {
  rosbag::Bag bag;
};

BagWriter::BagWriter(const std::string& path, const std::string& compression) : impl_(new Impl) {
  try {
    impl_->bag.open(path, rosbag::bagmode::Write);
    if (compression == "lz4")
      impl_->bag.setCompression(rosbag::compression::LZ4);
    else if (compression == "bz2")
      impl_->bag.setCompression(rosbag::compression::BZ2);
    else
      impl_->bag.setCompression(rosbag::compression::Uncompressed);
  } catch (const std::exception& e) {
    throw Error("cannot write bag '" + path + "': " + e.what());
  }
}

BagWriter::~BagWriter() {
  try {
    close();
  } catch (...) {
  }
}

void BagWriter::close() {
  if (impl_ && impl_->bag.isOpen()) impl_->bag.close();
}

void BagWriter::image(const std::string& topic, TimeNs t_ns, const cv::Mat& mono8, std::uint32_t seq) {
  sensor_msgs::Image m;
  m.header.seq = seq;
  m.header.stamp = rosTime(t_ns);
  m.header.frame_id = topic.find("left") != std::string::npos ? "stereo_left" : "stereo_right";
  m.height = static_cast<std::uint32_t>(mono8.rows);
  m.width = static_cast<std::uint32_t>(mono8.cols);
  m.encoding = "mono8";
  m.is_bigendian = 0;
  m.step = static_cast<std::uint32_t>(mono8.cols);
  m.data.resize(static_cast<std::size_t>(mono8.rows) * mono8.cols);
  for (int r = 0; r < mono8.rows; ++r)
    std::memcpy(m.data.data() + static_cast<std::size_t>(r) * mono8.cols, mono8.ptr(r),
                static_cast<std::size_t>(mono8.cols));
  impl_->bag.write(topic, m.header.stamp, m);
}

void BagWriter::imu(TimeNs t_ns, const ImuSample& s, const Scenario& sc, std::uint32_t seq) {
  sensor_msgs::Imu m;
  m.header.seq = seq;
  m.header.stamp = rosTime(t_ns);
  m.header.frame_id = "imu";
  m.orientation.w = 1.0;
  m.orientation_covariance[0] = -1.0;  // no orientation estimate
  m.angular_velocity.x = s.gyro_radps.x();
  m.angular_velocity.y = s.gyro_radps.y();
  m.angular_velocity.z = s.gyro_radps.z();
  m.linear_acceleration.x = s.accel_mps2.x();
  m.linear_acceleration.y = s.accel_mps2.y();
  m.linear_acceleration.z = s.accel_mps2.z();
  const double vg = sc.imu.gyro_noise * sc.imu.gyro_noise * sc.imu.rate_hz;
  const double va = sc.imu.accel_noise * sc.imu.accel_noise * sc.imu.rate_hz;
  for (int i = 0; i < 3; ++i) {
    m.angular_velocity_covariance[i * 4] = vg;
    m.linear_acceleration_covariance[i * 4] = va;
  }
  impl_->bag.write("/imu", m.header.stamp, m);
}

void BagWriter::fix(const GnssSample& g, std::uint32_t seq) {
  sensor_msgs::NavSatFix m;
  m.header.seq = seq;
  m.header.stamp = rosTime(g.fix.t_ns);
  m.header.frame_id = "gps";
  using Q = gnss::FixQuality;
  switch (g.fix.quality) {
    case Q::kNone: m.status.status = sensor_msgs::NavSatStatus::STATUS_NO_FIX; break;
    case Q::kDgps: m.status.status = sensor_msgs::NavSatStatus::STATUS_SBAS_FIX; break;
    case Q::kRtkFixed:
    case Q::kRtkFloat: m.status.status = sensor_msgs::NavSatStatus::STATUS_GBAS_FIX; break;
    default: m.status.status = sensor_msgs::NavSatStatus::STATUS_FIX; break;
  }
  m.status.service = sensor_msgs::NavSatStatus::SERVICE_GPS;
  m.latitude = g.fix.lat_deg;
  m.longitude = g.fix.lon_deg;
  m.altitude = g.fix.h_ellipsoid_m;
  // the Rosario dataset's covariance: diag(HDOP², HDOP², (2·HDOP)²) in ENU
  const double h2 = g.fix.hdop * g.fix.hdop;
  m.position_covariance = {h2, 0, 0, 0, h2, 0, 0, 0, 4 * h2};
  m.position_covariance_type = sensor_msgs::NavSatFix::COVARIANCE_TYPE_APPROXIMATED;
  impl_->bag.write("/gps/fix", m.header.stamp, m);
}

}  // namespace furrow::sim
