#pragma once
// Camera trajectories for `pairdepth fuse --poses`: TUM RGB-D trajectories (what most SLAM
// systems write: ORB-SLAM, BundleFusion's exports, TUM's ground truth) and Open3D's .log
// (its ReconstructionSystem and the Redwood data sets), and interpolation of a trajectory
// at a frame's time.
//
// Every pose here is world_from_camera: it maps points of the camera frame (x right, y down,
// z forward, metres) into the trajectory's world frame.

#include <filesystem>
#include <optional>
#include <vector>

#include "pairdepth/geometry/rigid3d.h"

namespace pairdepth {

struct PoseSample {
  double timestamp_s = 0;
  Rigid3d world_from_camera;
};

// TUM trajectory: lines "timestamp tx ty tz qx qy qz qw" (world_from_camera; the quaternion
// is normalised), '#' comments and blank lines skipped. Throws InputError
// "<path> line N: ..." for a wrong field count, a field that is not a number, a non-finite
// value, a zero quaternion, or a timestamp that is not after the previous line's
// (CheckTimestampIncreases); "<path>: ..." when the file cannot be read or has no poses.
std::vector<PoseSample> ReadTumTrajectory(const std::filesystem::path& path);

// Writes `poses` as a TUM trajectory (a comment line, then one line per pose, 9 significant
// digits for times, 9 decimals for translations and quaternions), atomically (a temporary
// file renamed over `path`, which is replaced if it exists). CheckError when the timestamps
// do not increase.
void WriteTumTrajectory(const std::filesystem::path& path, const std::vector<PoseSample>& poses);

// Open3D trajectory .log: per frame, the metadata line "i j n" (three integers) and then the
// four rows of the 4x4 world_from_camera matrix; blank lines skipped. Returns the matrices in
// file order. Throws InputError "<path> line N: ..." naming the line for a wrong field count,
// a field that is not a number (or not an integer on the metadata line), a non-finite value,
// a file that ends inside a matrix, a matrix whose rotation is not orthonormal within 1e-4
// (the line of its first row) or whose last row is not 0 0 0 1 (that row's line); "<path>: ..."
// when it cannot be read or has no poses.
std::vector<Rigid3d> ReadOpen3dLog(const std::filesystem::path& path);

// The pose at time t_s from `poses` (timestamps increasing; CheckError otherwise):
//  - t_s equal to a sample's time: that sample's pose;
//  - t_s between two consecutive samples a and b at most 2 * max_gap_s apart: translation
//    interpolated linearly and rotation by slerp, at (t_s - a) / (b - a);
//  - t_s before the first sample or after the last by at most max_gap_s: that end sample;
//  - otherwise (no poses, t_s farther than max_gap_s outside the samples, or neighbours more
//    than 2 * max_gap_s apart, a gap in the trajectory): std::nullopt.
// max_gap_s >= 0 (CheckError otherwise).
std::optional<Rigid3d> PoseAt(const std::vector<PoseSample>& poses, double t_s, double max_gap_s);

}  // namespace pairdepth
