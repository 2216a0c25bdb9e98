#include "pairdepth/recon/poses.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "pairdepth/io/recording.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {

namespace fs = std::filesystem;

namespace {

bool SkippedLine(std::string_view line) {
  const std::string_view trimmed = Trim(line);
  return trimmed.empty() || trimmed[0] == '#';
}

std::string LineName(const fs::path& path, size_t line) {
  return path.string() + " line " + std::to_string(line);
}

}  // namespace

std::vector<PoseSample> ReadTumTrajectory(const fs::path& path) {
  const std::string text = ReadTextFile(path);
  const std::vector<std::string_view> lines = SplitLines(text);
  std::vector<PoseSample> poses;
  size_t previous_line = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (SkippedLine(lines[i])) continue;
    const size_t line = i + 1;
    const std::string where = LineName(path, line);
    const std::vector<std::string_view> fields = SplitWhitespace(Trim(lines[i]));
    if (fields.size() != 8) {
      THROW_INPUT_ERROR << where << ": expected 8 fields \"timestamp tx ty tz qx qy qz qw\", found "
                        << fields.size();
    }
    double values[8];
    static const char* kNames[8] = {"timestamp", "tx", "ty", "tz", "qx", "qy", "qz", "qw"};
    for (int k = 0; k < 8; ++k) {
      values[k] = ParseFiniteDouble(fields[k], where + ": " + kNames[k]);
    }
    const Eigen::Quaterniond q(values[7], values[4], values[5], values[6]);
    if (q.norm() < 1e-12) THROW_INPUT_ERROR << where << ": the quaternion is zero";
    if (!poses.empty()) {
      CheckTimestampIncreases(values[0], poses.back().timestamp_s, previous_line, where);
    }
    PoseSample sample;
    sample.timestamp_s = values[0];
    sample.world_from_camera = Rigid3d(q, Eigen::Vector3d(values[1], values[2], values[3]));
    poses.push_back(sample);
    previous_line = line;
  }
  if (poses.empty()) THROW_INPUT_ERROR << path.string() << ": no poses (an empty TUM trajectory)";
  return poses;
}

void WriteTumTrajectory(const fs::path& path, const std::vector<PoseSample>& poses) {
  std::string text = "# timestamp tx ty tz qx qy qz qw (world_from_camera, metres)\n";
  char buffer[256];
  for (size_t i = 0; i < poses.size(); ++i) {
    if (i > 0) THROW_CHECK_GT(poses[i].timestamp_s, poses[i - 1].timestamp_s);
    const std::array<double, 4> q = poses[i].world_from_camera.RotationXyzw();
    const Eigen::Vector3d& t = poses[i].world_from_camera.translation;
    std::snprintf(buffer, sizeof(buffer), "%s %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n",
                  FormatDouble(poses[i].timestamp_s).c_str(), t.x(), t.y(), t.z(), q[0], q[1], q[2],
                  q[3]);
    text += buffer;
  }
  WriteFileAtomic(path, text, /*overwrite=*/true);
}

std::vector<Rigid3d> ReadOpen3dLog(const fs::path& path) {
  const std::string text = ReadTextFile(path);
  const std::vector<std::string_view> lines = SplitLines(text);
  // The non-blank lines with their 1-based numbers.
  std::vector<std::pair<size_t, std::string_view>> content;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (!Trim(lines[i]).empty()) content.emplace_back(i + 1, lines[i]);
  }
  std::vector<Rigid3d> poses;
  for (size_t k = 0; k < content.size(); k += 5) {
    const std::string meta_where = LineName(path, content[k].first);
    const std::vector<std::string_view> meta = SplitWhitespace(Trim(content[k].second));
    if (meta.size() != 3) {
      THROW_INPUT_ERROR << meta_where
                        << ": expected the metadata line \"i j n\" (3 integers), found "
                        << meta.size() << " fields";
    }
    for (const std::string_view field : meta) ParseInteger(field, meta_where);
    if (k + 4 >= content.size()) {
      THROW_INPUT_ERROR << meta_where << ": the file ends before the 4 matrix rows of this pose";
    }
    Eigen::Matrix4d matrix;
    for (int row = 0; row < 4; ++row) {
      const std::string where = LineName(path, content[k + 1 + row].first);
      const std::vector<std::string_view> fields =
          SplitWhitespace(Trim(content[k + 1 + row].second));
      if (fields.size() != 4) {
        THROW_INPUT_ERROR << where << ": expected a matrix row of 4 numbers, found "
                          << fields.size() << " fields";
      }
      for (int col = 0; col < 4; ++col) matrix(row, col) = ParseFiniteDouble(fields[col], where);
    }
    const Eigen::Matrix3d rotation = matrix.topLeftCorner<3, 3>();
    const double orthonormal_error =
        (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (orthonormal_error > 1e-4 || rotation.determinant() < 0) {
      THROW_INPUT_ERROR << LineName(path, content[k + 1].first)
                        << ": not a rigid transform (the rotation is not orthonormal within 1e-4: "
                        << "|R^T R - I| = " << orthonormal_error
                        << (rotation.determinant() < 0 ? ", a reflection" : "") << ")";
    }
    if (matrix.row(3) != Eigen::RowVector4d(0, 0, 0, 1)) {
      THROW_INPUT_ERROR << LineName(path, content[k + 4].first)
                        << ": not a rigid transform (the last row must be 0 0 0 1)";
    }
    poses.push_back(Rigid3d::FromMatrix(matrix));
  }
  if (poses.empty()) THROW_INPUT_ERROR << path.string() << ": no poses (an empty .log trajectory)";
  return poses;
}

std::optional<Rigid3d> PoseAt(const std::vector<PoseSample>& poses, double t_s, double max_gap_s) {
  THROW_CHECK_GE(max_gap_s, 0.0);
  if (poses.empty() || !std::isfinite(t_s)) return std::nullopt;
  for (size_t i = 1; i < poses.size(); ++i) {
    THROW_CHECK_GT(poses[i].timestamp_s, poses[i - 1].timestamp_s);
  }
  if (t_s <= poses.front().timestamp_s) {
    if (poses.front().timestamp_s - t_s > max_gap_s) return std::nullopt;
    return poses.front().world_from_camera;
  }
  if (t_s >= poses.back().timestamp_s) {
    if (t_s - poses.back().timestamp_s > max_gap_s) return std::nullopt;
    return poses.back().world_from_camera;
  }
  // First sample after t_s; its predecessor is at or before t_s.
  const auto after =
      std::upper_bound(poses.begin(), poses.end(), t_s,
                       [](double t, const PoseSample& sample) { return t < sample.timestamp_s; });
  const PoseSample& b = *after;
  const PoseSample& a = *(after - 1);
  if (a.timestamp_s == t_s) return a.world_from_camera;
  if (b.timestamp_s - a.timestamp_s > 2.0 * max_gap_s) return std::nullopt;
  const double s = (t_s - a.timestamp_s) / (b.timestamp_s - a.timestamp_s);
  const Eigen::Quaterniond rotation =
      a.world_from_camera.rotation.slerp(s, b.world_from_camera.rotation);
  const Eigen::Vector3d translation =
      (1.0 - s) * a.world_from_camera.translation + s * b.world_from_camera.translation;
  return Rigid3d(rotation, translation);
}

}  // namespace pairdepth
