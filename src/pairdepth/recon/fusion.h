#pragma once
// TSDF fusion of depth frames into a coloured triangle mesh (section 6 of the paper: the
// frames of a person turning on an office chair in front of a fixed LQ camera, fused with
// KinectFusion, fail on raw LQ depth and work on denoised depth). Open3D's ScalableTSDFVolume
// integrates each frame; its marching-cubes mesh is the result.
//
// Frames are the depth camera's images: depth CV_32FC1 metres (0 = missing), colour in the
// depth camera's view. A camera with lens distortion is handled exactly: each frame is first
// resampled into the ideal pinhole camera with the same intrinsics (depth and mask by the
// nearest distorted pixel, colour bilinearly), since depth is the z coordinate and does not
// change under that resampling. Points are in the first fused frame's camera coordinates
// (x right, y down, z forward, metres).

#include <opencv2/core.hpp>
#include <vector>

#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/mesh.h"
#include "pairdepth/geometry/rigid3d.h"

namespace pairdepth {

struct FusionFrame {
  double timestamp_s = 0;
  cv::Mat depth_m;    // CV_32FC1 metres, 0 = missing, the camera's size
  cv::Mat color_bgr;  // CV_8UC3 or empty (then the mesh is grey)
  cv::Mat mask;       // CV_8UC1 nonzero = keep, or empty = keep all
};

enum class PoseMode {
  kGiven,  // world_from_camera given per frame (a SLAM trajectory, a calibrated rig)
  kTrack,  // the camera moves through a static scene: tracked frame to model
  kStatic  // the camera is fixed and the masked subject moves (turns on a chair): tracked
           // like kTrack on the subject alone (its motion is the inverse camera motion)
};

struct FusionOptions {
  PoseMode poses = PoseMode::kTrack;
  // TSDF voxel edge, metres. 0 = 1.4 pixel footprints at the median kept depth of the first
  // fused frame (1.4 * median_depth / ((fx + fy) / 2)): 4.0 mm at 1.5 m for fx = 525 (640x480),
  // clamped to [1 mm, 5 cm].
  double voxel_m = 0;
  // TSDF truncation distance, metres. 0 = 5 voxels (2 cm at 1.5 m, 640x480).
  double truncation_m = 0;
  // Depth range kept, metres: pixels outside [min_depth_m, max_depth_m] are dropped.
  // max_depth_m 0 = no upper limit.
  double min_depth_m = 0.1, max_depth_m = 0;
  // Kept pixels within edge_margin_px of an edge are not fused (0 = all fused): those behind
  // a depth step (a pixel within the margin nearer by more than edge_jump times the depth:
  // flying pixels, the background next to a silhouette; the near side stays) and, with a
  // mask, those near its edge. See ClearEdges in fusion.cc and docs/recon.md "Edges".
  int edge_margin_px = 2;
  double edge_jump = 0.05;

  // Tracking (kTrack, kStatic), frame to model. The model is the points of the frames fused
  // so far (each with the normal of its depth neighbourhood), thinned at 3 scales. Each frame
  // starts from the previous pose times the previous relative motion (constant velocity) and
  // is refined by point-to-plane ICP (Open3D) at 3 levels: the frame's points thinned to 16,
  // 8 and 4 voxels, the model's to half that, the correspondence distance halving per level.
  // When that does not converge, two more starts are tried and the best fit (fitness, then
  // RMSE) is kept: Open3D's RGB-D odometry against the previous frame (colour + depth hybrid
  // term, half resolution; when both frames have colour), and rotations of the predicted
  // pose about the previous frame's median point (a turn about the subject): about the
  // previous camera's y axis (the vertical of a level camera) by +-7.5, 15, 22.5, 30, 37.5
  // and 45 degrees and its x axis by +-10 and 20 degrees, each fitted at the coarsest level,
  // the best refined at the two finer ones.
  //
  // ICP correspondence distance at the coarsest level, metres; 0 = 16 voxels (6.4 cm at
  // 1.5 m, 640x480), so 4 voxels at the finest level.
  double icp_max_distance_m = 0;
  int icp_iterations = 30;  // per level (Open3D's ICP stops earlier when it has converged)
  // Try RGB-D odometry as a start when the predicted start does not converge.
  bool use_odometry = true;
  // Search the turns above when the other starts do not converge.
  bool recovery_search = true;
  // A frame is converged when, at the finest level, at least min_fitness of its points have
  // a model point within the correspondence distance and their RMS distance is at most
  // max_inlier_rmse_voxels voxels (on clean depth: fitness 0.8-0.97, RMSE 1.1-1.4 voxels).
  double min_fitness = 0.5;
  double max_inlier_rmse_voxels = 2.0;
  // Integrate frames whose tracking did not converge (at the best pose found), so that a
  // failed fusion shows in the mesh as in the paper's figure; false skips them.
  bool integrate_lost_frames = true;
  // A progress bar over the frames (util/progress.h).
  bool progress = false;
  // Threads of Open3D's OpenMP loops; 0 = pairdepth's pool size (--threads). 1 by default:
  // its TSDF integration opens a parallel region per 16^3-voxel block, and on a machine busy
  // with other work waiting for each costs far more than the threads gain (bench_fusion, 7
  // frames of the static case at load 3.5-4 on 2 cores: 0.45-0.48 s with 1 thread, 7-19 s
  // with 2).
  int open3d_threads = 1;

  // Throws InputError naming the bad field.
  void Check() const;
};

struct FrameTracking {
  bool converged = false;
  double fitness = 0, inlier_rmse_m = 0;
  int iterations = 0;  // the ICP iteration limits summed over the levels run for the kept
                       // start (Open3D's ICP does not report how many it used)
};

struct FusionResult {
  TriangleMesh mesh;                       // in the first fused frame's camera coordinates
  std::vector<Rigid3d> world_from_camera;  // per fused frame; [0] is identity
  std::vector<FrameTracking> tracking;     // per fused frame (empty for kGiven); [0] is the
                                           // reference (converged, fitness 1)
  bool tracking_converged = true;          // every frame tracked
  double voxel_m = 0, truncation_m = 0;    // as used
  double seconds = 0;
};

// Fuses `frames` (all of `camera`'s size). `world_from_camera` is used with kGiven (one per
// frame; CheckError otherwise) and expressed relative to its first pose. Throws InputError
// when the first frame has no depth within the range and masks (tracking needs it), when
// kStatic is asked without a mask for every frame, and when the mesh is empty (saying
// why: nothing within the depth range, or the masks empty). CheckError for frames of
// another size or type.
FusionResult FuseFrames(const PinholeCamera& camera, const std::vector<FusionFrame>& frames,
                        const std::vector<Rigid3d>& world_from_camera,
                        const FusionOptions& options);

// Which frames of n to fuse, as sorted indices: `count` > 0 evenly spaced (the first and the
// last included, index round(i * (n - 1) / (count - 1)); all n when count >= n), else every
// `every`-th from 0 (every > 0), else all. CheckError for negative arguments or both set.
std::vector<size_t> ChooseFrames(size_t n, int count, int every);

}  // namespace pairdepth
