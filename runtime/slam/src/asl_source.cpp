#include "furrow/slam/asl_source.hpp"

#include <opencv2/imgcodecs.hpp>

#include <limits>
#include <string>

#include "furrow/common/error.hpp"
#include "furrow/slam/gnss_csv.hpp"

namespace furrow::slam {
namespace fs = std::filesystem;

AslSource::AslSource(const fs::path& root, const AslSourceOptions& options)
    : ds_(loadAslDataset(root, options.asl)), stop_after_last_(options.stop_after_last_frame) {
  if (options.max_frames < 0)
    throw InvalidInput("AslSource: max_frames must be >= 0, got " + std::to_string(options.max_frames));
  if (ds_.frames.empty()) throw InvalidInput("AslSource: " + root.string() + " has no stereo pair (mav0/cam0, cam1)");
  frames_end_ = ds_.frames.size();
  if (options.max_frames > 0) frames_end_ = std::min<std::size_t>(frames_end_, static_cast<std::size_t>(options.max_frames));

  if (!options.disable_gnss) {
    if (options.gnss_file) {
      if (!fs::is_regular_file(*options.gnss_file))
        throw InvalidInput("GNSS file " + options.gnss_file->string() + ": no such file");
      gnss_file_ = *options.gnss_file;
    } else if (fs::is_regular_file(root / "gnss.csv")) {
      gnss_file_ = root / "gnss.csv";
    }
    if (gnss_file_) gnss_ = loadGnssCsv(*gnss_file_);
  }
}

SensorEvent AslSource::readPair(const StereoFrameRecord& rec) const {
  StereoImages out;
  out.t_ns = rec.t_ns;
  const fs::path* files[2] = {&rec.left, &rec.right};
  cv::Mat* images[2] = {&out.left, &out.right};
  for (int k = 0; k < 2; ++k) {
    const fs::path& file = *files[k];
    // imread prints nothing and returns an empty matrix for a missing or corrupt file.
    *images[k] = fs::is_regular_file(file) ? cv::imread(file.string(), cv::IMREAD_GRAYSCALE) : cv::Mat();
    if (images[k]->empty())
      return SourceProblem{rec.t_ns, "stereo pair " + std::to_string(rec.t_ns) + ": cannot read image " + file.string() +
                                         (fs::exists(file) ? " (corrupt or not an image)" : " (missing)")};
  }
  const AslCamera& cam = ds_.cam0;
  if (cam.width > 0 && cam.height > 0) {
    for (int k = 0; k < 2; ++k)
      if (images[k]->cols != cam.width || images[k]->rows != cam.height)
        return SourceProblem{rec.t_ns, "stereo pair " + std::to_string(rec.t_ns) + ": image " + files[k]->string() +
                                           " is " + std::to_string(images[k]->cols) + "x" +
                                           std::to_string(images[k]->rows) + ", the calibration says " +
                                           std::to_string(cam.width) + "x" + std::to_string(cam.height)};
  } else if (out.left.size() != out.right.size()) {
    return SourceProblem{rec.t_ns, "stereo pair " + std::to_string(rec.t_ns) + ": left and right images differ in size"};
  }
  return out;
}

std::optional<SensorEvent> AslSource::next() {
  if (!unpaired_reported_) {
    unpaired_reported_ = true;
    if (ds_.unpaired_frames > 0)
      return SourceProblem{0, ds_.root.string() + ": " + std::to_string(ds_.unpaired_frames) +
                                  " image(s) without a partner in the other camera were skipped"};
  }
  constexpr TimeNs kNever = std::numeric_limits<TimeNs>::max();
  const TimeNs t_imu = i_imu_ < ds_.imu.size() ? ds_.imu[i_imu_].t_ns : kNever;
  const TimeNs t_gnss = i_gnss_ < gnss_.size() ? gnss_[i_gnss_].t_ns : kNever;
  const TimeNs t_frame = i_frame_ < frames_end_ ? ds_.frames[i_frame_].t_ns : kNever;
  // Ties: IMU, then GNSS, then the stereo pair.
  if (t_imu == kNever && t_gnss == kNever && t_frame == kNever) return std::nullopt;
  if (stop_after_last_ && i_frame_ >= frames_end_) return std::nullopt;
  // While pairs remain, t_frame bounds the stamps taken, so nothing after the last pair is
  // delivered when the stream stops with it.
  if (t_imu <= t_gnss && t_imu <= t_frame) return SensorEvent(ds_.imu[i_imu_++]);
  if (t_gnss <= t_frame) return SensorEvent(gnss_[i_gnss_++]);
  return readPair(ds_.frames[i_frame_++]);
}

}  // namespace furrow::slam
