#pragma once
// The ROS1 sensor messages furrow reads and writes, as C++20 types (internal to furrow_slam and
// its bag test; not installed).
//
// The ROS1 message headers of Debian (gencpp output) name `std::allocator<void>::rebind`, which
// C++20 removed; furrow's headers need C++20. The messages are templates on their container
// allocator, so they are instantiated here with `MsgAllocator`, a std::allocator that keeps the
// member `rebind` (same layout, same serialisation, same MD5 sums and data types).
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/NavSatFix.h>

#include <memory>

namespace furrow::slam::ros1 {

/// std::allocator with the member template `rebind` that the ROS1 message headers use.
template <class T>
struct MsgAllocator : std::allocator<T> {
  using value_type = T;
  MsgAllocator() noexcept = default;
  template <class U>
  MsgAllocator(const MsgAllocator<U>&) noexcept {}
  template <class U>
  struct rebind {
    using other = MsgAllocator<U>;
  };
};

using RosImage = sensor_msgs::Image_<MsgAllocator<void>>;        ///< sensor_msgs/Image
using RosImu = sensor_msgs::Imu_<MsgAllocator<void>>;            ///< sensor_msgs/Imu
using RosFix = sensor_msgs::NavSatFix_<MsgAllocator<void>>;      ///< sensor_msgs/NavSatFix
using RosStatus = RosFix::_status_type;                          ///< sensor_msgs/NavSatStatus

}  // namespace furrow::slam::ros1
