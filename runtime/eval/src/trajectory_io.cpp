// Trajectory file readers and the TUM writer.
#include <Eigen/Geometry>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "furrow/common/error.hpp"
#include "furrow/eval/trajectory.hpp"

namespace furrow::eval {

Format parseFormat(const std::string& name) {
  if (name == "auto") return Format::kAuto;
  if (name == "tum") return Format::kTum;
  if (name == "kitti") return Format::kKitti;
  if (name == "euroc") return Format::kEuroc;
  if (name == "xyz") return Format::kXyz;
  throw InvalidInput("unknown trajectory format '" + name + "' (tum, kitti, euroc, xyz, auto)");
}

const char* toString(Format f) {
  switch (f) {
    case Format::kAuto: return "auto";
    case Format::kTum: return "tum";
    case Format::kKitti: return "kitti";
    case Format::kEuroc: return "euroc";
    case Format::kXyz: return "xyz";
  }
  return "?";
}

double Trajectory::pathLength() const {
  double s = 0.0;
  for (std::size_t i = 1; i < poses.size(); ++i) s += (position(i) - position(i - 1)).norm();
  return s;
}

Trajectory Trajectory::subset(const std::vector<std::size_t>& idx) const {
  Trajectory out;
  out.has_orientation = has_orientation;
  out.has_stamps = has_stamps;
  out.source = source;
  out.t_s.reserve(idx.size());
  out.poses.reserve(idx.size());
  for (std::size_t i : idx) {
    out.t_s.push_back(t_s.at(i));
    out.poses.push_back(poses.at(i));
  }
  return out;
}

namespace {

struct Line {
  std::size_t number;
  std::vector<std::string> tokens;
  bool has_comma;
};

[[noreturn]] void fail(const std::string& path, std::size_t line, const std::string& why) {
  throw InvalidInput(path + ":" + std::to_string(line) + ": " + why);
}

/// Data lines of a file: comments ('#') and blank lines dropped; split on whitespace/commas.
std::vector<Line> dataLines(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InvalidInput(path + ": cannot open file");
  std::vector<Line> out;
  std::string s;
  std::size_t n = 0;
  while (std::getline(in, s)) {
    ++n;
    if (!s.empty() && s.back() == '\r') s.pop_back();
    const auto first = s.find_first_not_of(" \t");
    if (first == std::string::npos || s[first] == '#') continue;
    Line l{n, {}, s.find(',') != std::string::npos};
    std::string tok;
    for (char c : s) {
      if (c == ' ' || c == '\t' || c == ',') {
        if (!tok.empty()) l.tokens.push_back(std::move(tok)), tok.clear();
      } else {
        tok.push_back(c);
      }
    }
    if (!tok.empty()) l.tokens.push_back(std::move(tok));
    out.push_back(std::move(l));
  }
  return out;
}

double number(const std::string& path, const Line& l, std::size_t i) {
  const std::string& tok = l.tokens[i];
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(tok.c_str(), &end);
  if (end == tok.c_str() || *end != '\0' || errno == ERANGE)
    fail(path, l.number, "column " + std::to_string(i + 1) + ": '" + tok + "' is not a number");
  if (!std::isfinite(v)) fail(path, l.number, "column " + std::to_string(i + 1) + ": non-finite value '" + tok + "'");
  return v;
}

void requireColumns(const std::string& path, const Line& l, std::size_t min, std::size_t max,
                    const char* what) {
  const std::size_t n = l.tokens.size();
  if (n < min || n > max)
    fail(path, l.number,
         std::string("expected ") + (min == max ? std::to_string(min) : std::to_string(min) + "+") +
             " columns (" + what + "), got " + std::to_string(n));
}

Eigen::Matrix3d quaternionMatrix(const std::string& path, const Line& l, double w, double x, double y,
                                 double z) {
  Eigen::Quaterniond q(w, x, y, z);
  const double n = q.norm();
  if (!(n > 1e-9)) fail(path, l.number, "zero quaternion");
  q.coeffs() /= n;
  return q.toRotationMatrix();
}

void addStamp(Trajectory& tr, const std::string& path, std::size_t line, double t) {
  if (!tr.t_s.empty() && !(t > tr.t_s.back())) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "time stamp %.9f is not after the previous %.9f", t, tr.t_s.back());
    throw TimeOrderError(path + ":" + std::to_string(line) + ": " + buf);
  }
  tr.t_s.push_back(t);
}

Format guess(const std::string& path, const std::vector<Line>& lines) {
  const Line& l = lines.front();
  if (l.has_comma) return Format::kEuroc;
  switch (l.tokens.size()) {
    case 8: return Format::kTum;
    case 12: return Format::kKitti;
    case 4: return Format::kXyz;
    default:
      fail(path, l.number, "cannot tell the format from " + std::to_string(l.tokens.size()) +
                               " columns (8 tum, 12 kitti, 4 xyz, CSV euroc); give --*-format");
  }
}

}  // namespace

Trajectory readTrajectory(const std::string& path, Format format, const std::optional<std::string>& times_file) {
  const std::vector<Line> lines = dataLines(path);
  if (lines.empty()) throw InvalidInput(path + ": no poses in file");
  if (format == Format::kAuto) format = guess(path, lines);
  if (times_file && format != Format::kKitti)
    throw InvalidInput(path + ": a times file only applies to the kitti format");
  Trajectory tr;
  tr.source = path;
  tr.poses.reserve(lines.size());
  tr.t_s.reserve(lines.size());
  for (const Line& l : lines) {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    switch (format) {
      case Format::kTum: {
        requireColumns(path, l, 8, 8, "t x y z qx qy qz qw");
        double v[8];
        for (std::size_t i = 0; i < 8; ++i) v[i] = number(path, l, i);
        addStamp(tr, path, l.number, v[0]);
        T.block<3, 3>(0, 0) = quaternionMatrix(path, l, v[7], v[4], v[5], v[6]);
        T.block<3, 1>(0, 3) << v[1], v[2], v[3];
        break;
      }
      case Format::kKitti: {
        requireColumns(path, l, 12, 12, "3x4 row-major [R t]");
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 4; ++c) T(r, c) = number(path, l, std::size_t(4 * r + c));
        tr.t_s.push_back(double(tr.poses.size()));
        break;
      }
      case Format::kEuroc: {
        requireColumns(path, l, 8, 1000, "t_ns, px, py, pz, qw, qx, qy, qz, ...");
        double v[8];
        for (std::size_t i = 0; i < 8; ++i) v[i] = number(path, l, i);
        addStamp(tr, path, l.number, v[0] * 1e-9);
        T.block<3, 1>(0, 3) << v[1], v[2], v[3];
        T.block<3, 3>(0, 0) = quaternionMatrix(path, l, v[4], v[5], v[6], v[7]);
        break;
      }
      case Format::kXyz: {
        requireColumns(path, l, 4, 4, "t x y z");
        double v[4];
        for (std::size_t i = 0; i < 4; ++i) v[i] = number(path, l, i);
        addStamp(tr, path, l.number, v[0]);
        T.block<3, 1>(0, 3) << v[1], v[2], v[3];
        break;
      }
      case Format::kAuto: break;
    }
    tr.poses.push_back(T);
  }
  tr.has_orientation = format != Format::kXyz;
  tr.has_stamps = format != Format::kKitti;
  if (times_file) {
    const std::vector<Line> tl = dataLines(*times_file);
    if (tl.size() != tr.size())
      throw InvalidInput(*times_file + ": " + std::to_string(tl.size()) + " stamps for " +
                         std::to_string(tr.size()) + " poses in " + path);
    tr.t_s.clear();
    for (const Line& l : tl) {
      requireColumns(*times_file, l, 1, 1, "t");
      addStamp(tr, *times_file, l.number, number(*times_file, l, 0));
    }
    tr.has_stamps = true;
  }
  return tr;
}

void writeTum(const std::string& path, const Trajectory& traj) {
  std::ofstream out(path);
  if (!out) throw InvalidInput(path + ": cannot write file");
  char buf[256];
  for (std::size_t i = 0; i < traj.size(); ++i) {
    const Eigen::Matrix4d& T = traj.poses[i];
    Eigen::Quaterniond q(Eigen::Matrix3d(T.block<3, 3>(0, 0)));
    q.normalize();
    std::snprintf(buf, sizeof buf, "%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", traj.t_s[i], T(0, 3), T(1, 3),
                  T(2, 3), q.x(), q.y(), q.z(), q.w());
    out << buf;
  }
  if (!out) throw InvalidInput(path + ": write failed");
}

}  // namespace furrow::eval
