#include "furrow/slam/asl_source.hpp"

#include <opencv2/imgcodecs.hpp>

#include <charconv>
#include <fstream>
#include <limits>
#include <string>
#include <string_view>

#include "furrow/common/error.hpp"
#include "furrow/slam/gnss_csv.hpp"

namespace furrow::slam {
namespace fs = std::filesystem;

namespace {

std::string_view trimView(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

const char* feedName(FeedKind k) {
  switch (k) {
    case FeedKind::kImu: return "imu";
    case FeedKind::kGnss: return "gnss";
    case FeedKind::kStereo: return "stereo";
  }
  return "?";
}

}  // namespace

FeedEntry parseFeedLine(const std::string& line, const std::string& where) {
  const std::string_view all = trimView(line);
  const auto comma = all.find(',');
  if (comma == std::string_view::npos || all.find(',', comma + 1) != std::string_view::npos)
    throw InvalidInput(where + ": expected 2 comma-separated columns (kind, t_ns), got '" + line + "'");
  const std::string_view kind = trimView(all.substr(0, comma)), t = trimView(all.substr(comma + 1));
  FeedEntry e;
  if (kind == "imu") e.kind = FeedKind::kImu;
  else if (kind == "gnss") e.kind = FeedKind::kGnss;
  else if (kind == "stereo") e.kind = FeedKind::kStereo;
  else throw InvalidInput(where + ": unknown kind '" + std::string(kind) + "' (imu, gnss or stereo)");
  std::int64_t v = 0;
  const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || ec != std::errc() || ptr != t.data() + t.size())
    throw InvalidInput(where + ": t_ns '" + std::string(t) + "' is not an integer number of nanoseconds");
  e.t_ns = v;
  return e;
}

std::vector<FeedEntry> loadFeedCsv(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw InvalidInput("feed file " + file.string() + ": cannot open");
  std::vector<FeedEntry> out;
  bool have[3] = {false, false, false};
  TimeNs last[3] = {0, 0, 0};
  std::string line;
  std::size_t no = 0;
  while (std::getline(in, line)) {
    ++no;
    const std::string_view t = trimView(line);
    if (t.empty() || t.front() == '#') continue;
    const std::string where = file.string() + ":" + std::to_string(no);
    FeedEntry e = parseFeedLine(line, where);
    e.line = no;
    const int k = static_cast<int>(e.kind);
    // imu and stereo stamps are unique in the data (their readers require increasing stamps)
    if (have[k] && (e.t_ns < last[k] || (e.t_ns == last[k] && e.kind != FeedKind::kGnss)))
      throw InvalidInput(where + ": " + feedName(e.kind) + " t_ns " + std::to_string(e.t_ns) +
                         " is not after the previous " + feedName(e.kind) + " line's " + std::to_string(last[k]));
    have[k] = true;
    last[k] = e.t_ns;
    out.push_back(e);
  }
  if (in.bad()) throw InvalidInput("feed file " + file.string() + ": read error");
  return out;
}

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

  if (!options.ignore_feed) {
    if (options.feed_file) {
      if (!fs::is_regular_file(*options.feed_file))
        throw InvalidInput("feed file " + options.feed_file->string() + ": no such file");
      feed_file_ = *options.feed_file;
    } else if (fs::is_regular_file(root / "feed.csv")) {
      feed_file_ = root / "feed.csv";
    }
    if (feed_file_) resolveFeed(*feed_file_, options.disable_gnss, options.max_frames);
  }
}

void AslSource::resolveFeed(const fs::path& file, bool gnss_disabled, std::int64_t max_frames) {
  const std::vector<FeedEntry> feed = loadFeedCsv(file);
  std::size_t cur[3] = {0, 0, 0};
  const std::size_t size[3] = {ds_.imu.size(), gnss_.size(), ds_.frames.size()};
  const char* data_name[3] = {"mav0/imu0/data.csv", "the GNSS file", "mav0/cam0+cam1"};
  auto stamp = [&](int k, std::size_t i) -> TimeNs {
    return k == 0 ? ds_.imu[i].t_ns : k == 1 ? gnss_[i].t_ns : ds_.frames[i].t_ns;
  };
  std::size_t frames = 0, skipped = 0;
  bool truncated = false;
  for (const FeedEntry& e : feed) {
    const int k = static_cast<int>(e.kind);
    if (e.kind == FeedKind::kGnss && gnss_disabled) continue;
    std::size_t& c = cur[k];
    while (c < size[k] && stamp(k, c) < e.t_ns) ++c, ++skipped;  // in the data, not in the feed
    if (c >= size[k] || stamp(k, c) != e.t_ns)
      throw InvalidInput(file.string() + ":" + std::to_string(e.line) + ": " + feedName(e.kind) + " at t_ns " +
                         std::to_string(e.t_ns) + " is not in " +
                         (e.kind == FeedKind::kGnss && gnss_file_ ? gnss_file_->string() : std::string(data_name[k])) +
                         (e.kind == FeedKind::kStereo ? " (a stereo pair with that stamp)" : ""));
    order_.emplace_back(e.kind, c++);
    if (e.kind == FeedKind::kStereo && max_frames > 0 && static_cast<std::int64_t>(++frames) >= max_frames) {
      truncated = true;
      break;
    }
  }
  if (!truncated)
    for (int k = 0; k < 3; ++k)
      if (!(k == 1 && gnss_disabled)) skipped += size[k] - cur[k];
  not_in_feed_ = skipped;
  frames_end_ = 0;
  for (const auto& o : order_) frames_end_ += o.first == FeedKind::kStereo;
  if (frames_end_ == 0) throw InvalidInput(file.string() + ": names no stereo pair");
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
  if (feed_file_) {
    if (!not_in_feed_reported_) {
      not_in_feed_reported_ = true;
      if (not_in_feed_ > 0)
        return SourceProblem{0, feed_file_->string() + ": " + std::to_string(not_in_feed_) +
                                    " event(s) of the folder are not in the feed (not delivered)"};
    }
    if (i_order_ >= order_.size()) return std::nullopt;
    const auto [kind, i] = order_[i_order_++];
    switch (kind) {
      case FeedKind::kImu: return SensorEvent(ds_.imu[i]);
      case FeedKind::kGnss: return SensorEvent(gnss_[i]);
      case FeedKind::kStereo: return readPair(ds_.frames[i]);
    }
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
