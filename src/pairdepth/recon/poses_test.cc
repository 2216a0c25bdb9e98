#include "pairdepth/recon/poses.h"

#include <gtest/gtest.h>

#include "pairdepth/geometry/testing.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

Rigid3d Pose(double yaw_deg, double x, double y, double z) {
  return Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitY())),
      Eigen::Vector3d(x, y, z));
}

TEST(TumTrajectory, RoundTripsAndSkipsCommentsAndBlankLines) {
  ScopedTempDir dir;
  const std::vector<PoseSample> poses = {{0.0, Pose(0, 0, 0, 0)},
                                         {0.5, Pose(15, 0.1, -0.2, 0.3)},
                                         {1305031102.175304, Pose(-40, 1.5, 2.5, -3.5)}};
  WriteTumTrajectory(dir / "t.txt", poses);
  const std::vector<PoseSample> read = ReadTumTrajectory(dir / "t.txt");
  ASSERT_EQ(read.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(read[i].timestamp_s, poses[i].timestamp_s);
    EXPECT_NEAR_RIGID(read[i].world_from_camera, poses[i].world_from_camera, 1e-6, 1e-9);
  }
  WriteTestFile(dir / "c.txt",
                "# a comment\n\n1.0 1 2 3 0 0 0 2\n  \n# another\n2.0 0 0 0 0 1 0 0\n");
  const std::vector<PoseSample> commented = ReadTumTrajectory(dir / "c.txt");
  ASSERT_EQ(commented.size(), 2u);
  EXPECT_NEAR_RIGID(commented[0].world_from_camera, Pose(0, 1, 2, 3), 1e-9, 1e-12);  // normalised
  EXPECT_NEAR(RotationDifferenceDeg(commented[1].world_from_camera, Rigid3d()), 180.0, 1e-9);
}

TEST(TumTrajectory, RejectsEachBadLineByNumber) {
  ScopedTempDir dir;
  const std::string good = "# header\n0.1 0 0 0 0 0 0 1\n";
  auto message = [&](const std::string& bad_line) {
    WriteTestFile(dir / "bad.txt", good + bad_line + "\n");
    return InputErrorMessage([&] { ReadTumTrajectory(dir / "bad.txt"); });
  };
  const std::string where = (dir / "bad.txt").string() + " line 3: ";
  EXPECT_EQ(message("0.2 0 0 0 0 0 1"),
            where + "expected 8 fields \"timestamp tx ty tz qx qy qz qw\", found 7");
  EXPECT_EQ(message("0.2 0 0 x 0 0 0 1"), where + "tz: 'x' is not a number");
  EXPECT_TRUE(Contains(message("0.2 0 0 0 0 0 0 inf"), where + "qw: "))
      << message("0.2 0 0 0 0 0 0 inf");
  EXPECT_TRUE(Contains(message("nan 0 0 0 0 0 0 1"), where + "timestamp: "));
  EXPECT_EQ(message("0.2 0 0 0 0 0 0 0"), where + "the quaternion is zero");
  EXPECT_EQ(message("0.1 0 0 0 0 0 0 1"), where + "timestamp 0.1 duplicates line 2");
  EXPECT_EQ(message("0.05 0 0 0 0 0 0 1"),
            where + "timestamp 0.05 is not after 0.1 on line 2 (timestamps must increase)");
  WriteTestFile(dir / "empty.txt", "# nothing\n");
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { ReadTumTrajectory(dir / "empty.txt"); }), "no poses"));
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { ReadTumTrajectory(dir / "missing.txt"); }), "missing.txt"));
}

std::string LogBlock(int i, const Eigen::Matrix4d& m) {
  std::ostringstream out;
  out.precision(17);
  out << i << " " << i << " " << i + 1 << "\n";
  for (int r = 0; r < 4; ++r)
    out << m(r, 0) << " " << m(r, 1) << " " << m(r, 2) << " " << m(r, 3) << "\n";
  return out.str();
}

TEST(Open3dLog, ReadsMatricesInOrder) {
  ScopedTempDir dir;
  const Rigid3d a = Pose(10, 0.1, 0.2, 0.3), b = Pose(-25, -1, 0.5, 2);
  WriteTestFile(dir / "t.log", LogBlock(0, a.ToMatrix()) + "\n" + LogBlock(1, b.ToMatrix()));
  const std::vector<Rigid3d> poses = ReadOpen3dLog(dir / "t.log");
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_NEAR_RIGID(poses[0], a, 1e-9, 1e-12);
  EXPECT_NEAR_RIGID(poses[1], b, 1e-9, 1e-12);
}

TEST(Open3dLog, RejectsEachBadInputByLine) {
  ScopedTempDir dir;
  const std::string first = LogBlock(0, Eigen::Matrix4d::Identity());  // lines 1-5
  const std::string path = (dir / "bad.log").string();
  auto message = [&](const std::string& second) {
    WriteTestFile(dir / "bad.log", first + second);
    return InputErrorMessage([&] { ReadOpen3dLog(dir / "bad.log"); });
  };
  const std::string rows = "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  EXPECT_EQ(message("1 1\n" + rows),
            path + " line 6: expected the metadata line \"i j n\" (3 integers), found 2 fields");
  EXPECT_TRUE(Contains(message("1 1.5 2\n" + rows), path + " line 6"))
      << message("1 1.5 2\n" + rows);
  EXPECT_EQ(message("1 1 2\n1 0 0 0\n0 1 0\n0 0 1 0\n0 0 0 1\n"),
            path + " line 8: expected a matrix row of 4 numbers, found 3 fields");
  EXPECT_EQ(message("1 1 2\n1 0 0 0\n0 1 0 0\n0 0 1 y\n0 0 0 1\n"),
            path + " line 9: 'y' is not a number");
  EXPECT_TRUE(Contains(message("1 1 2\n1 0 0 0\n0 1 0 0\n0 0 1 nan\n0 0 0 1\n"), path + " line 9"));
  EXPECT_EQ(message("1 1 2\n1 0 0 0\n0 1 0 0\n"),
            path + " line 6: the file ends before the 4 matrix rows of this pose");
  EXPECT_TRUE(Contains(
      message("1 1 2\n1.01 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n"),
      path + " line 7: not a rigid transform (the rotation is not orthonormal within 1e-4"));
  EXPECT_TRUE(Contains(message("1 1 2\n-1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n"), "a reflection"));
  EXPECT_EQ(message("1 1 2\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0.5 1\n"),
            path + " line 10: not a rigid transform (the last row must be 0 0 0 1)");
  WriteTestFile(dir / "empty.log", "\n\n");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadOpen3dLog(dir / "empty.log"); }), "no poses"));
}

TEST(PoseAt, InterpolatesBetweenSamplesAndRefusesGaps) {
  const std::vector<PoseSample> poses = {
      {1.0, Pose(0, 0, 0, 0)}, {1.1, Pose(20, 0.2, -0.1, 0.4)}, {3.0, Pose(30, 1, 1, 1)}};
  // The midpoint: half the translation, half the turn.
  const std::optional<Rigid3d> mid = PoseAt(poses, 1.05, 0.1);
  ASSERT_TRUE(mid.has_value());
  EXPECT_NEAR_RIGID(*mid, Pose(10, 0.1, -0.05, 0.2), 1e-9, 1e-12);
  const std::optional<Rigid3d> quarter = PoseAt(poses, 1.025, 0.1);
  ASSERT_TRUE(quarter.has_value());
  EXPECT_NEAR_RIGID(*quarter, Pose(5, 0.05, -0.025, 0.1), 1e-9, 1e-12);
  // On a sample, and just outside the ends (within max_gap_s): the sample itself.
  EXPECT_NEAR_RIGID(*PoseAt(poses, 1.1, 0.1), poses[1].world_from_camera, 1e-12, 1e-12);
  EXPECT_NEAR_RIGID(*PoseAt(poses, 0.95, 0.1), poses[0].world_from_camera, 1e-12, 1e-12);
  EXPECT_NEAR_RIGID(*PoseAt(poses, 3.05, 0.1), poses[2].world_from_camera, 1e-12, 1e-12);
  // Too far outside, inside a 1.9 s gap (> 2 * 0.1 s), or no poses at all.
  EXPECT_FALSE(PoseAt(poses, 0.85, 0.1).has_value());
  EXPECT_FALSE(PoseAt(poses, 3.2, 0.1).has_value());
  EXPECT_FALSE(PoseAt(poses, 2.0, 0.1).has_value());
  EXPECT_TRUE(PoseAt(poses, 2.0, 1.0).has_value());
  EXPECT_FALSE(PoseAt({}, 1.0, 0.1).has_value());
}

}  // namespace
}  // namespace pairdepth
