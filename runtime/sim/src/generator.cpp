#include "furrow/sim/generator.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cinttypes>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <thread>

#include "furrow/common/error.hpp"
#include "furrow/sim/field.hpp"
#include "furrow/sim/random.hpp"
#include "furrow/sim/renderer.hpp"
#include "furrow/sim/sensors.hpp"
#include "furrow/sim/trajectory.hpp"
#include "furrow/sim/writers.hpp"

namespace furrow::sim {

namespace fs = std::filesystem;

namespace {

std::vector<SE3<double>> exposurePoses(const Scenario& sc, const Trajectory& traj, double t,
                                       const SE3<double>& T_B_C) {
  const SE3<double> T_F_W(traj.R_WF().inverse(), Vec3<double>::Zero());
  std::vector<SE3<double>> poses;
  const int k = sc.camera.motion_blur ? sc.camera.blur_samples : 1;
  poses.push_back(T_F_W * traj.sample(t).T_WB() * T_B_C);
  for (int i = 0; i < k; ++i) {
    if (k == 1) break;
    const double dt = (static_cast<double>(i) / (k - 1) - 0.5) * sc.camera.exposure_time_s;
    if (std::abs(dt) < 1e-12) continue;
    poses.push_back(T_F_W * traj.sample(t + dt).T_WB() * T_B_C);
  }
  return poses;
}

void drawTrajectoryPlot(const std::string& path, const Scenario& sc, const Trajectory& traj, const Field& field,
                        const std::vector<TruthRow>& truth, const std::vector<GnssSample>& gnss) {
  // bounds in ENU
  double xmin = 1e18, xmax = -1e18, ymin = 1e18, ymax = -1e18;
  auto grow = [&](const Vec3<double>& p) {
    xmin = std::min(xmin, p.x());
    xmax = std::max(xmax, p.x());
    ymin = std::min(ymin, p.y());
    ymax = std::max(ymax, p.y());
  };
  for (const auto& r : truth) grow(r.m.p_W);
  const double sp = sc.field.row_spacing_m;
  auto fieldToW = [&](double x, double y) { return Vec3<double>(traj.R_WF() * Vec3<double>(x, y, 0)); };
  for (double x : {0.0, sc.field.row_length_m})
    for (double y : {traj.furrowY(traj.minFurrow()) - 2.0, traj.furrowY(traj.maxFurrow()) + 2.0}) grow(fieldToW(x, y));
  const double margin = 0.08 * std::max(xmax - xmin, ymax - ymin) + 2.0;
  xmin -= margin;
  xmax += margin;
  ymin -= margin;
  ymax += margin;
  const int W = 1000, H = 1000;
  const double scale = std::min((W - 80) / (xmax - xmin), (H - 120) / (ymax - ymin));
  auto px = [&](const Vec3<double>& p) {
    return cv::Point(static_cast<int>(40 + (p.x() - xmin) * scale), static_cast<int>(H - 40 - (p.y() - ymin) * scale));
  };
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(245, 245, 245));
  const int r0 = std::max(field.rowMin(), traj.minFurrow() - 6), r1 = std::min(field.rowMax(), traj.maxFurrow() + 6);
  for (int r = r0; r <= r1; ++r)
    cv::line(img, px(fieldToW(0, r * sp)), px(fieldToW(sc.field.row_length_m, r * sp)), cv::Scalar(150, 210, 150), 1,
             cv::LINE_AA);
  for (const auto& g : gnss)
    if (g.valid) cv::circle(img, px(g.reported_enu_m), 2, cv::Scalar(60, 60, 220), cv::FILLED, cv::LINE_AA);
  std::vector<cv::Point> line;
  for (const auto& r : truth) line.push_back(px(r.m.p_W));
  cv::polylines(img, line, false, cv::Scalar(40, 40, 40), 2, cv::LINE_AA);
  if (!line.empty()) cv::circle(img, line.front(), 6, cv::Scalar(0, 160, 0), cv::FILLED, cv::LINE_AA);
  // scale bar and labels
  const double bar_m = std::pow(10.0, std::floor(std::log10((xmax - xmin) / 4)));
  cv::line(img, cv::Point(40, H - 20), cv::Point(40 + static_cast<int>(bar_m * scale), H - 20), cv::Scalar(0, 0, 0), 2);
  char buf[256];
  std::snprintf(buf, sizeof buf, "%.0f m", bar_m);
  cv::putText(img, buf, cv::Point(48 + static_cast<int>(bar_m * scale), H - 14), cv::FONT_HERSHEY_SIMPLEX, 0.5,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  std::snprintf(buf, sizeof buf, "%s  (ENU, north up)  black: ground truth, red: GNSS fixes, green: rows",
                sc.name.c_str());
  cv::putText(img, buf, cv::Point(20, 30), cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  std::snprintf(buf, sizeof buf, "duration %.0f s, %zu passes, rows %.0f m, spacing %.2f m", sc.duration_s,
                traj.passFurrows().size(), sc.field.row_length_m, sp);
  cv::putText(img, buf, cv::Point(20, 55), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::imwrite(path, img);
}

}  // namespace

GenerateReport generateSequence(const Scenario& sc, const std::string& out_dir, std::ostream* progress) {
  sc.validate();
  const auto t_start = std::chrono::steady_clock::now();
  GenerateReport rep;
  const fs::path out(out_dir);
  const fs::path mav = out / "mav0";
  for (const auto& d : {mav / "cam0" / "data", mav / "cam1" / "data", mav / "imu0", mav / "state_groundtruth_estimate0"})
    fs::create_directories(d);

  const Trajectory traj(sc);
  const StereoRig rig = stereoRig(sc);
  const auto imu = generateImu(sc, traj);
  const auto gnss = generateGnss(sc, traj);
  const auto rtk = generateRtk(sc, traj);
  rep.imu_samples = imu.size();
  for (const auto& g : gnss) rep.gnss_fixes += g.valid ? 1 : 0;

  // ---- text outputs ----
  writeCameraSensorYaml((mav / "cam0" / "sensor.yaml").string(), sc, rig.T_B_C0, "furrow-sim left camera (rectified)");
  writeCameraSensorYaml((mav / "cam1" / "sensor.yaml").string(), sc, rig.T_B_C1, "furrow-sim right camera (rectified)");
  writeImuSensorYaml((mav / "imu0" / "sensor.yaml").string(), sc);
  writeImuCsv((mav / "imu0" / "data.csv").string(), imu);
  {
    std::vector<TruthRow> rows;
    rows.reserve(imu.size());
    const double dt = 1.0 / sc.imu.rate_hz;
    // the truth at every IMU sampling instant (gaps included), with the true biases
    const auto n = static_cast<std::int64_t>(std::floor(sc.duration_s * sc.imu.rate_hz)) + 1;
    std::size_t j = 0;
    for (std::int64_t k = 0; k < n; ++k) {
      const TimeNs t_rel = static_cast<TimeNs>(std::llround(static_cast<double>(k) * 1e9 / sc.imu.rate_hz));
      const double t = static_cast<double>(t_rel) * 1e-9;
      while (j + 1 < imu.size() && imu[j + 1].t_true_s <= t + 0.25 * dt) ++j;
      rows.push_back({sc.clock.start_ns + t_rel, traj.sample(t), imu.empty() ? Vec3<double>::Zero() : imu[j].bg,
                      imu.empty() ? Vec3<double>::Zero() : imu[j].ba});
    }
    writeTruthCsv((mav / "state_groundtruth_estimate0" / "data.csv").string(), rows);
  }
  std::ofstream((mav / "state_groundtruth_estimate0" / "sensor.yaml").string())
      << "%YAML:1.0\nsensor_type: visual-inertial\ncomment: furrow-sim exact ground truth (body = IMU frame, "
         "world = local ENU at the GNSS origin)\n";
  writeGnssCsv((out / "gnss.csv").string(), gnss);
  writeGnssCsv((out / "gnss_rtk.csv").string(), rtk);
  writeRosarioXyz((out / "groundtruth_xyz.txt").string(), rtk);
  {
    std::ofstream nmea((out / "gnss.nmea").string(), std::ios::binary);
    for (const auto& g : gnss) nmea << nmeaForFix(g, traj.sample((g.fix.t_utc_ns.value() - sc.clock.start_ns) * 1e-9).v_W);
  }
  writeSlamConfig((out / "furrow.yaml").string(), sc, rig);
  std::ofstream((out / "scenario.yaml").string()) << "# furrow-sim scenario as generated\n" << scenarioToYaml(sc);

  // ---- images ----
  const int n_frames = static_cast<int>(std::floor(sc.duration_s * sc.camera.rate_hz)) + 1;
  rep.frames = n_frames;
  std::vector<TruthRow> cam_truth;
  cam_truth.reserve(static_cast<std::size_t>(n_frames));
  for (int i = 0; i < n_frames; ++i) {
    const TimeNs t_rel = static_cast<TimeNs>(std::llround(i * 1e9 / sc.camera.rate_hz));
    cam_truth.push_back({sc.clock.start_ns + t_rel, traj.sample(t_rel * 1e-9), Vec3<double>::Zero(),
                         Vec3<double>::Zero()});
  }
  {
    // biases at camera times from the IMU samples
    std::size_t j = 0;
    for (auto& r : cam_truth) {
      while (j + 1 < imu.size() && imu[j + 1].t_true_s <= r.m.t_s) ++j;
      if (!imu.empty()) {
        r.bg = imu[j].bg;
        r.ba = imu[j].ba;
      }
    }
  }
  writeTruthCsv((mav / "state_groundtruth_estimate0" / "groundtruth_at_camera_rate.csv").string(), cam_truth);
  writeTum((out / "groundtruth.tum").string(), cam_truth);

  const bool need_render = sc.output.images || sc.output.bag || sc.output.previews;
  std::unique_ptr<BagWriter> bag;
  if (sc.output.bag) bag = std::make_unique<BagWriter>((out / "sequence.bag").string(), sc.output.bag_compression);
  std::size_t imu_i = 0, gnss_i = 0;
  std::uint32_t imu_seq = 0, gnss_seq = 0;
  auto flushSensorsUntil = [&](TimeNs t_ns) {
    if (!bag) return;
    while (true) {
      const TimeNs ti = imu_i < imu.size() ? imu[imu_i].t_ns : std::numeric_limits<TimeNs>::max();
      const TimeNs tg = gnss_i < gnss.size() ? gnss[gnss_i].fix.t_ns : std::numeric_limits<TimeNs>::max();
      if (imu_i >= imu.size() && gnss_i >= gnss.size()) break;
      if (std::min(ti, tg) > t_ns) break;
      if (ti <= tg) {
        bag->imu(ti, imu[imu_i++], sc, imu_seq++);
      } else {
        if (gnss[gnss_i].valid) bag->fix(gnss[gnss_i], gnss_seq++);
        ++gnss_i;
      }
    }
  };

  std::vector<cv::Mat> preview_l, preview_r;
  std::vector<int> preview_frames = {n_frames / 6, n_frames / 2, (5 * n_frames) / 6};
  std::vector<double> preview_t;
  if (need_render) {
    const Field field(sc, traj.minFurrow(), traj.maxFurrow());
    Renderer left(field), right(field);
    std::ofstream csv0((mav / "cam0" / "data.csv").string()), csv1((mav / "cam1" / "data.csv").string());
    csv0 << "#timestamp [ns],filename\n";
    csv1 << "#timestamp [ns],filename\n";
    // level 0-1: Huffman-only deflate (several times faster than LZ77 on noisy grey images)
    const std::vector<int> png_params = {cv::IMWRITE_PNG_COMPRESSION, sc.output.png_compression,
                                         cv::IMWRITE_PNG_STRATEGY,
                                         sc.output.png_compression <= 1 ? cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY
                                                                        : cv::IMWRITE_PNG_STRATEGY_DEFAULT};
    const SE3<double> T_F_W(traj.R_WF().inverse(), Vec3<double>::Zero());
    const auto t_render0 = std::chrono::steady_clock::now();
    int last_pct = -1;
    for (int i = 0; i < n_frames; ++i) {
      const TimeNs t_rel = static_cast<TimeNs>(std::llround(i * 1e9 / sc.camera.rate_hz));
      const double t = t_rel * 1e-9;
      const TimeNs stamp = sc.clock.start_ns + t_rel + sc.clock.cam_offset_ns;
      const SE3<double> T_F_B = T_F_W * traj.sample(t).T_WB();
      const Vec3<double> rig_F = T_F_B * Vec3<double>(0.5 * (rig.T_B_C0.translation() + rig.T_B_C1.translation()));
      const auto poses0 = exposurePoses(sc, traj, t, rig.T_B_C0);
      const auto poses1 = exposurePoses(sc, traj, t, rig.T_B_C1);
      cv::Mat img0, img1;
      const std::string name = std::to_string(stamp) + ".png";
      const std::uint64_t key0 = Rng::hash(sc.seed, static_cast<std::uint64_t>(2 * i)),
                          key1 = Rng::hash(sc.seed, static_cast<std::uint64_t>(2 * i + 1));
      auto job1 = [&] {
        right.render(poses1, rig_F, t, key1, img1);
        if (sc.output.images) cv::imwrite((mav / "cam1" / "data" / name).string(), img1, png_params);
      };
      if (sc.output.threads > 1) {
        std::thread th(job1);
        left.render(poses0, rig_F, t, key0, img0);
        if (sc.output.images) cv::imwrite((mav / "cam0" / "data" / name).string(), img0, png_params);
        th.join();
      } else {
        left.render(poses0, rig_F, t, key0, img0);
        if (sc.output.images) cv::imwrite((mav / "cam0" / "data" / name).string(), img0, png_params);
        job1();
      }
      if (sc.output.images) {
        csv0 << stamp << "," << name << "\n";
        csv1 << stamp << "," << name << "\n";
      }
      flushSensorsUntil(stamp);
      if (bag) {
        bag->image("/stereo/left/image_raw", stamp, img0, static_cast<std::uint32_t>(i));
        bag->image("/stereo/right/image_raw", stamp, img1, static_cast<std::uint32_t>(i));
      }
      if (std::find(preview_frames.begin(), preview_frames.end(), i) != preview_frames.end() &&
          preview_l.size() < 3) {
        preview_l.push_back(img0.clone());
        preview_r.push_back(img1.clone());
        preview_t.push_back(t);
      }
      const int pct = static_cast<int>(100.0 * (i + 1) / n_frames);
      if (progress && pct / 10 != last_pct / 10) {
        last_pct = pct;
        const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_render0).count();
        *progress << "furrow-sim: " << pct << "% (" << (i + 1) << "/" << n_frames << " stereo pairs, "
                  << (i + 1) / std::max(el, 1e-9) << " pairs/s)\n";
      }
    }
    flushSensorsUntil(std::numeric_limits<TimeNs>::max());
    rep.render_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_render0).count();
    if (sc.output.previews) {
      drawTrajectoryPlot((out / "trajectory.png").string(), sc, traj, field, cam_truth, gnss);
      const int w = sc.camera.width, h = sc.camera.height;
      cv::Mat page(static_cast<int>(preview_l.size()) * (h + 24) + 10, 2 * w + 30, CV_8UC1, cv::Scalar(255));
      for (std::size_t k = 0; k < preview_l.size(); ++k) {
        const int y = static_cast<int>(k) * (h + 24) + 24;
        preview_l[k].copyTo(page(cv::Rect(10, y, w, h)));
        preview_r[k].copyTo(page(cv::Rect(20 + w, y, w, h)));
        char buf[160];
        std::snprintf(buf, sizeof buf, "t = %.1f s   left (cam0)", preview_t[k]);
        cv::putText(page, buf, cv::Point(12, y - 6), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0), 1, cv::LINE_AA);
        cv::putText(page, "right (cam1)", cv::Point(22 + w, y - 6), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0), 1,
                    cv::LINE_AA);
      }
      cv::imwrite((out / "preview.png").string(), page);
    }
  } else if (bag) {
    flushSensorsUntil(std::numeric_limits<TimeNs>::max());
  }
  if (bag) bag->close();
  rep.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return rep;
}

}  // namespace furrow::sim
