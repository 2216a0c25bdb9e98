#include "pairdepth/recon/fusion.h"

#include <omp.h>
#include <open3d/camera/PinholeCameraIntrinsic.h>
#include <open3d/geometry/Image.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/RGBDImage.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/pipelines/integration/ScalableTSDFVolume.h>
#include <open3d/pipelines/odometry/Odometry.h>
#include <open3d/pipelines/registration/Registration.h>
#include <open3d/pipelines/registration/TransformationEstimation.h>
#include <open3d/utility/Logging.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/timer.h"
#define PHASE(name)                                             \
  std::fprintf(stderr, "%s %.3f\n", name, phase.WallSeconds()); \
  phase = StageTimer();

namespace pairdepth {

namespace o3d = open3d;
namespace reg = open3d::pipelines::registration;

void FusionOptions::Check() const {
  auto finite_nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!finite_nonneg(voxel_m)) THROW_INPUT_ERROR << "voxel: " << voxel_m << " must be >= 0";
  if (voxel_m > 0 && (voxel_m < 1e-4 || voxel_m > 0.5)) {
    THROW_INPUT_ERROR << "voxel: " << voxel_m * 1000 << " mm is outside [0.1, 500] mm";
  }
  if (!finite_nonneg(truncation_m)) {
    THROW_INPUT_ERROR << "truncation: " << truncation_m << " must be >= 0";
  }
  if (truncation_m > 0 && voxel_m > 0 && truncation_m < voxel_m) {
    THROW_INPUT_ERROR << "truncation: " << truncation_m * 1000 << " mm is below the voxel ("
                      << voxel_m * 1000 << " mm)";
  }
  if (!finite_nonneg(min_depth_m)) {
    THROW_INPUT_ERROR << "min depth: " << min_depth_m << " m must be >= 0";
  }
  if (!finite_nonneg(max_depth_m)) {
    THROW_INPUT_ERROR << "max depth: " << max_depth_m << " m must be >= 0 (0 = no limit)";
  }
  if (max_depth_m > 0 && max_depth_m <= min_depth_m) {
    THROW_INPUT_ERROR << "max depth: " << max_depth_m << " m is not above the min depth ("
                      << min_depth_m << " m)";
  }
  if (!finite_nonneg(icp_max_distance_m)) {
    THROW_INPUT_ERROR << "icp max distance: " << icp_max_distance_m << " must be >= 0";
  }
  if (icp_iterations < 1) THROW_INPUT_ERROR << "icp iterations: " << icp_iterations << " < 1";
  if (!(min_fitness >= 0 && min_fitness <= 1)) {
    THROW_INPUT_ERROR << "min fitness: " << min_fitness << " is outside [0, 1]";
  }
  if (edge_margin_px < 0 || edge_margin_px > 50) {
    THROW_INPUT_ERROR << "edge margin: " << edge_margin_px << " px is outside [0, 50]";
  }
  if (!(edge_jump > 0 && edge_jump < 1)) {
    THROW_INPUT_ERROR << "edge jump: " << edge_jump << " is outside (0, 1)";
  }
  if (open3d_threads < 0) THROW_INPUT_ERROR << "open3d threads: " << open3d_threads << " < 0";
  if (!(max_inlier_rmse_voxels > 0) || !std::isfinite(max_inlier_rmse_voxels)) {
    THROW_INPUT_ERROR << "max inlier rmse: " << max_inlier_rmse_voxels << " voxels must be > 0";
  }
}

std::vector<size_t> ChooseFrames(size_t n, int count, int every) {
  THROW_CHECK_GE(count, 0);
  THROW_CHECK_GE(every, 0);
  THROW_CHECK(count == 0 || every == 0);
  std::vector<size_t> chosen;
  if (n == 0) return chosen;
  if (count > 0 && static_cast<size_t>(count) < n) {
    if (count == 1) return {0};
    for (size_t i = 0; i < static_cast<size_t>(count); ++i) {
      chosen.push_back(i * (n - 1) / static_cast<size_t>(count - 1));
    }
    return chosen;
  }
  const size_t step = every > 0 ? static_cast<size_t>(every) : 1;
  for (size_t i = 0; i < n; i += step) chosen.push_back(i);
  return chosen;
}

namespace {

// A frame ready for Open3D: in the ideal pinhole camera, masked and range-limited.
struct PreparedFrame {
  cv::Mat depth_m;  // CV_32FC1, 0 = not kept
  cv::Mat rgb;      // CV_8UC3 RGB
  cv::Mat gray;     // CV_32FC1 intensity in [0, 1] (odometry), empty without colour
  size_t kept = 0;  // pixels with depth kept
  size_t in_range_before_mask = 0;
};

// Resampling maps from the ideal pinhole camera into the distorted image (empty when the
// camera has no distortion).
struct UndistortMaps {
  cv::Mat map_x, map_y;  // CV_32FC1
};

UndistortMaps MakeUndistortMaps(const PinholeCamera& camera) {
  UndistortMaps maps;
  if (!camera.HasDistortion()) return maps;
  maps.map_x.create(camera.height, camera.width, CV_32FC1);
  maps.map_y.create(camera.height, camera.width, CV_32FC1);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d ray = camera.UnprojectUndistorted(Eigen::Vector2d(u, v), 1.0);
      Eigen::Vector2d pixel;
      if (!camera.Project(ray, &pixel) || !camera.IsInImage(pixel)) pixel = {-10.0, -10.0};
      maps.map_x.at<float>(v, u) = static_cast<float>(pixel.x());
      maps.map_y.at<float>(v, u) = static_cast<float>(pixel.y());
    }
  }
  return maps;
}

cv::Mat Resample(const cv::Mat& image, const UndistortMaps& maps, int interpolation) {
  if (maps.map_x.empty() || image.empty()) return image;
  cv::Mat out;
  cv::remap(image, out, maps.map_x, maps.map_y, interpolation, cv::BORDER_CONSTANT, cv::Scalar());
  return out;
}

// Clears the kept depth (`kept`, 0 = not kept) near an edge, within `margin` pixels:
//  - behind a depth step: a pixel of the frame's depth (`measured`, before the mask and the
//    range) with a pixel within the margin nearer by more than `jump` times its depth. The
//    near side of the step stays: a sensor's flying pixels lie between the two surfaces and
//    behind the near one, and a thin structure in front (a chair's leg) keeps its width;
//  - near the mask's edge (when there is a mask): a kept pixel with a pixel outside the mask
//    within the margin. A subject's silhouette is where a sensor's depth grazes the surface
//    and a network's output blurs into what its receptive field sees beyond the mask
//    (its training targets stop short of the silhouette).
// In a turning subject or a moving camera the same surface is seen away from the edge in
// other frames. Returns the pixels cleared.
size_t ClearEdges(int margin, double jump, const cv::Mat& measured, const cv::Mat& mask,
                  cv::Mat& kept) {
  if (margin <= 0) return 0;
  const cv::Mat disc =
      cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * margin + 1, 2 * margin + 1));
  // The nearest measured depth within the margin (holes count as infinitely far).
  cv::Mat nearest = measured.clone();
  nearest.setTo(std::numeric_limits<float>::max(), ~(measured > 0.0f));
  cv::erode(nearest, nearest, disc, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::Mat near_mask_edge;
  if (!mask.empty()) {
    // The image border is not an edge: a surface cut by the frame is still measured.
    cv::dilate(mask == 0, near_mask_edge, disc, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT,
               cv::Scalar(0));
  }
  const float keep_share = static_cast<float>(1.0 - jump);
  size_t cleared = 0;
  for (int v = 0; v < kept.rows; ++v) {
    float* row = kept.ptr<float>(v);
    const float* near = nearest.ptr<float>(v);
    const uint8_t* edge = near_mask_edge.empty() ? nullptr : near_mask_edge.ptr<uint8_t>(v);
    for (int u = 0; u < kept.cols; ++u) {
      if (!(row[u] > 0)) continue;
      if (near[u] < row[u] * keep_share || (edge != nullptr && edge[u] != 0)) {
        row[u] = 0;
        ++cleared;
      }
    }
  }
  return cleared;
}

PreparedFrame Prepare(const PinholeCamera& camera, const FusionFrame& frame,
                      const UndistortMaps& maps, const FusionOptions& options) {
  const cv::Size size(camera.width, camera.height);
  THROW_CHECK_MSG(frame.depth_m.type() == CV_32FC1 && frame.depth_m.size() == size,
                  "depth must be CV_32FC1 of the camera's size");
  THROW_CHECK_MSG(frame.color_bgr.empty() ||
                      (frame.color_bgr.type() == CV_8UC3 && frame.color_bgr.size() == size),
                  "colour must be empty or CV_8UC3 of the camera's size");
  THROW_CHECK_MSG(frame.mask.empty() || (frame.mask.type() == CV_8UC1 && frame.mask.size() == size),
                  "mask must be empty or CV_8UC1 of the camera's size");
  PreparedFrame prepared;
  // Depth is z, unchanged by moving a point's pixel to the pinhole position: nearest
  // sampling keeps edges (no depth invented between a foreground and its background).
  const cv::Mat measured = Resample(frame.depth_m, maps, cv::INTER_NEAREST);
  prepared.depth_m = measured.clone();
  const cv::Mat mask = Resample(frame.mask, maps, cv::INTER_NEAREST);
  const float min_m = static_cast<float>(options.min_depth_m);
  const float max_m = options.max_depth_m > 0 ? static_cast<float>(options.max_depth_m)
                                              : std::numeric_limits<float>::max();
  for (int v = 0; v < prepared.depth_m.rows; ++v) {
    float* depth = prepared.depth_m.ptr<float>(v);
    const uint8_t* keep = mask.empty() ? nullptr : mask.ptr<uint8_t>(v);
    for (int u = 0; u < prepared.depth_m.cols; ++u) {
      const float d = depth[u];
      if (!(d > 0 && d >= min_m && d <= max_m && std::isfinite(d))) {
        depth[u] = 0;
        continue;
      }
      ++prepared.in_range_before_mask;
      if (keep != nullptr && keep[u] == 0) {
        depth[u] = 0;
        continue;
      }
      ++prepared.kept;
    }
  }
  prepared.kept -=
      ClearEdges(options.edge_margin_px, options.edge_jump, measured, mask, prepared.depth_m);
  if (frame.color_bgr.empty()) {
    prepared.rgb = cv::Mat(size, CV_8UC3, cv::Scalar(128, 128, 128));
  } else {
    cv::cvtColor(Resample(frame.color_bgr, maps, cv::INTER_LINEAR), prepared.rgb,
                 cv::COLOR_BGR2RGB);
    cv::Mat gray8;
    cv::cvtColor(prepared.rgb, gray8, cv::COLOR_RGB2GRAY);
    gray8.convertTo(prepared.gray, CV_32FC1, 1.0 / 255.0);
  }
  return prepared;
}

o3d::geometry::Image ToOpen3d(const cv::Mat& image) {
  THROW_CHECK(image.isContinuous());
  o3d::geometry::Image out;
  const int channels = image.channels();
  const int bytes = static_cast<int>(image.elemSize1());
  out.Prepare(image.cols, image.rows, channels, bytes);
  std::memcpy(out.data_.data(), image.data, image.total() * image.elemSize());
  return out;
}

double MedianKeptDepth(const cv::Mat& depth_m) {
  std::vector<float> values;
  values.reserve(depth_m.total() / 4);
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = 0; u < depth_m.cols; ++u) {
      if (row[u] > 0) values.push_back(row[u]);
    }
  }
  if (values.empty()) return 0;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// Every second kept pixel in each direction as a point in the (pinhole) camera frame, with
// the normal of its neighbourhood (central differences two pixels apart, facing the camera)
// where the four neighbours have depth within 5 % of its own.
std::shared_ptr<o3d::geometry::PointCloud> FrameCloud(const PinholeCamera& camera,
                                                      const cv::Mat& depth_m) {
  auto cloud = std::make_shared<o3d::geometry::PointCloud>();
  cloud->points_.reserve(depth_m.total() / 4);
  cloud->normals_.reserve(depth_m.total() / 4);
  auto point = [&](int u, int v, float z) {
    return Eigen::Vector3d((u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z);
  };
  constexpr int kStep = 2;
  for (int v = kStep; v + kStep < depth_m.rows; v += kStep) {
    const float* row = depth_m.ptr<float>(v);
    const float* up = depth_m.ptr<float>(v - kStep);
    const float* down = depth_m.ptr<float>(v + kStep);
    for (int u = kStep; u + kStep < depth_m.cols; u += kStep) {
      const float z = row[u];
      if (z <= 0) continue;
      const float zl = row[u - kStep], zr = row[u + kStep], zu = up[u], zd = down[u];
      const float tolerance = 0.05f * z;
      if (zl <= 0 || zr <= 0 || zu <= 0 || zd <= 0 || std::abs(zl - z) > tolerance ||
          std::abs(zr - z) > tolerance || std::abs(zu - z) > tolerance ||
          std::abs(zd - z) > tolerance) {
        continue;
      }
      const Eigen::Vector3d p = point(u, v, z);
      const Eigen::Vector3d dx = point(u + kStep, v, zr) - point(u - kStep, v, zl);
      const Eigen::Vector3d dy = point(u, v + kStep, zd) - point(u, v - kStep, zu);
      Eigen::Vector3d n = dx.cross(dy);
      const double norm = n.norm();
      if (!(norm > 0)) continue;
      n /= norm;
      if (n.dot(p) > 0) n = -n;
      cloud->points_.push_back(p);
      cloud->normals_.push_back(n);
    }
  }
  return cloud;
}

// The median point of a cloud (coordinate-wise).
Eigen::Vector3d MedianPoint(const o3d::geometry::PointCloud& cloud) {
  Eigen::Vector3d median = Eigen::Vector3d::Zero();
  if (cloud.points_.empty()) return median;
  std::vector<double> values(cloud.points_.size());
  for (int k = 0; k < 3; ++k) {
    for (size_t i = 0; i < values.size(); ++i) values[i] = cloud.points_[i][k];
    std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
    median[k] = values[values.size() / 2];
  }
  return median;
}

// ICP levels, coarsest first: the frame's points thinned to kSourceVoxels voxels, the
// model's to half that (so that an aligned frame point has a model point within the
// correspondence distance), the correspondence distance halving per level.
constexpr int kLevels = 3;
constexpr double kSourceVoxels[kLevels] = {16, 8, 4};

struct Pyramid {
  std::shared_ptr<o3d::geometry::PointCloud> level[kLevels];
};

Pyramid SourcePyramid(const o3d::geometry::PointCloud& cloud, double voxel_m) {
  Pyramid pyramid;
  for (int l = 0; l < kLevels; ++l)
    pyramid.level[l] = cloud.VoxelDownSample(kSourceVoxels[l] * voxel_m);
  return pyramid;
}

// Adds a frame's cloud (camera frame) at world_from_camera to the model.
void AddToModel(const o3d::geometry::PointCloud& cloud, const Eigen::Matrix4d& world_from_camera,
                double voxel_m, Pyramid* model) {
  o3d::geometry::PointCloud world = cloud;
  world.Transform(world_from_camera);
  for (int l = 0; l < kLevels; ++l) {
    const double size = 0.5 * kSourceVoxels[l] * voxel_m;
    if (model->level[l] == nullptr) {
      model->level[l] = world.VoxelDownSample(size);
    } else {
      o3d::geometry::PointCloud joined = *model->level[l];
      joined += *world.VoxelDownSample(size);
      model->level[l] = joined.VoxelDownSample(size);
    }
    model->level[l]->NormalizeNormals();
  }
}

struct IcpOutcome {
  Eigen::Matrix4d world_from_camera = Eigen::Matrix4d::Identity();
  double fitness = 0, rmse = 0;
  int iterations = 0;
};

IcpOutcome Icp(const Pyramid& frame, const Pyramid& model, const Eigen::Matrix4d& init,
               double coarse_distance_m, int iterations, int level) {
  IcpOutcome outcome;
  outcome.world_from_camera = init;
  if (frame.level[level]->points_.empty() || model.level[level]->points_.empty()) return outcome;
  const double distance = coarse_distance_m / static_cast<double>(1 << level);
  const reg::RegistrationResult result =
      reg::RegistrationICP(*frame.level[level], *model.level[level], distance, init,
                           reg::TransformationEstimationPointToPlane(),
                           reg::ICPConvergenceCriteria(1e-6, 1e-6, iterations));
  outcome.world_from_camera = result.transformation_;
  outcome.fitness = result.fitness_;
  outcome.rmse = result.inlier_rmse_;
  outcome.iterations = iterations;
  return outcome;
}

// Point-to-plane ICP of the frame against the model, from `init`, over levels
// [first_level, kLevels).
IcpOutcome RunIcp(const Pyramid& frame, const Pyramid& model, const Eigen::Matrix4d& init,
                  double coarse_distance_m, int iterations, int first_level) {
  IcpOutcome outcome;
  outcome.world_from_camera = init;
  int total = 0;
  for (int l = first_level; l < kLevels; ++l) {
    outcome = Icp(frame, model, outcome.world_from_camera, coarse_distance_m, iterations, l);
    total += iterations;
  }
  outcome.iterations = total;
  return outcome;
}

bool Better(const IcpOutcome& a, const IcpOutcome& b) {
  if (std::abs(a.fitness - b.fitness) > 1e-3) return a.fitness > b.fitness;
  return a.rmse < b.rmse;
}

// Rotation of a pose about the line through `pivot` along `axis` (world frame), by `deg`.
Eigen::Matrix4d TurnAbout(const Eigen::Matrix4d& world_from_camera, const Eigen::Vector3d& pivot,
                          const Eigen::Vector3d& axis, double deg) {
  Eigen::Matrix4d turn = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d rotation = Eigen::AngleAxisd(deg * M_PI / 180.0, axis).toRotationMatrix();
  turn.topLeftCorner<3, 3>() = rotation;
  turn.topRightCorner<3, 1>() = pivot - rotation * pivot;
  return turn * world_from_camera;
}

// Half-resolution copies for odometry (the mean of each 2x2 block's valid depths would mix
// surfaces at edges: the top-left pixel is kept).
cv::Mat HalfNearest(const cv::Mat& image) {
  cv::Mat half;
  cv::resize(image, half, cv::Size(image.cols / 2, image.rows / 2), 0, 0, cv::INTER_NEAREST);
  return half;
}

std::string RangeText(const FusionOptions& options) {
  std::ostringstream out;
  out << options.min_depth_m << "-";
  if (options.max_depth_m > 0) {
    out << options.max_depth_m;
  } else {
    out << "inf";
  }
  out << " m";
  return out.str();
}

}  // namespace

FusionResult FuseFrames(const PinholeCamera& camera, const std::vector<FusionFrame>& frames,
                        const std::vector<Rigid3d>& world_from_camera,
                        const FusionOptions& options) {
  const StageTimer timer;
  options.Check();
  camera.Check();
  THROW_CHECK(!frames.empty());
  if (options.poses == PoseMode::kGiven) THROW_CHECK_EQ(world_from_camera.size(), frames.size());
  const bool masked = std::all_of(frames.begin(), frames.end(),
                                  [](const FusionFrame& frame) { return !frame.mask.empty(); });
  if (options.poses == PoseMode::kStatic && !masked) {
    THROW_INPUT_ERROR << "static camera: a mask of the moving subject is needed for every frame "
                      << "(the fixed background would hold the tracking still)";
  }
  o3d::utility::SetVerbosityLevel(o3d::utility::VerbosityLevel::Error);
  // Open3D's loops are OpenMP's. Open3D sizes them by the physical cores unless
  // OMP_NUM_THREADS is set, and then by omp_get_max_threads(): both are set here.
  const int open3d_threads =
      options.open3d_threads > 0 ? options.open3d_threads : std::max(1, GetNumThreads());
  setenv("OMP_NUM_THREADS", std::to_string(open3d_threads).c_str(), /*overwrite=*/1);
  omp_set_num_threads(open3d_threads);

  const UndistortMaps maps = MakeUndistortMaps(camera);
  const o3d::camera::PinholeCameraIntrinsic intrinsic(camera.width, camera.height, camera.fx,
                                                      camera.fy, camera.cx, camera.cy);
  const bool tracking = options.poses != PoseMode::kGiven;

  FusionResult result;
  PreparedFrame first = Prepare(camera, frames[0], maps, options);
  if (first.kept == 0 && tracking) {
    THROW_INPUT_ERROR << "the first fused frame (t = " << frames[0].timestamp_s
                      << " s) has no depth "
                      << (first.in_range_before_mask > 0 ? "inside its mask" : "within ")
                      << (first.in_range_before_mask > 0 ? "" : RangeText(options))
                      << "; tracking starts from it";
  }
  result.voxel_m = options.voxel_m;
  if (result.voxel_m == 0) {
    double median = MedianKeptDepth(first.depth_m);
    for (size_t i = 1; median == 0 && i < frames.size(); ++i) {
      median = MedianKeptDepth(Prepare(camera, frames[i], maps, options).depth_m);
    }
    if (median == 0) median = 1.5;  // nothing kept anywhere: the empty-mesh error follows
    result.voxel_m = std::clamp(1.4 * median / (0.5 * (camera.fx + camera.fy)), 0.001, 0.05);
  }
  result.truncation_m = options.truncation_m > 0 ? options.truncation_m : 5.0 * result.voxel_m;
  const double voxel = result.voxel_m;
  const double coarse_distance =
      options.icp_max_distance_m > 0 ? options.icp_max_distance_m : 16.0 * voxel;
  const double max_rmse = options.max_inlier_rmse_voxels * voxel;

  o3d::pipelines::integration::ScalableTSDFVolume volume(
      voxel, result.truncation_m, o3d::pipelines::integration::TSDFVolumeColorType::RGB8);

  std::unique_ptr<ProgressBar> progress;
  if (options.progress) progress = std::make_unique<ProgressBar>("fuse", frames.size(), "frames");

  const Eigen::Matrix4d given_first_inverse =
      tracking ? Eigen::Matrix4d::Identity() : world_from_camera[0].Inverse().ToMatrix();
  Eigen::Matrix4d previous_pose = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d velocity = Eigen::Matrix4d::Identity();  // previous_from_current of the last step
  PreparedFrame previous;
  std::shared_ptr<o3d::geometry::PointCloud> previous_cloud;
  Pyramid model;
  const o3d::camera::PinholeCameraIntrinsic half_intrinsic(
      camera.width / 2, camera.height / 2, 0.5 * camera.fx, 0.5 * camera.fy,
      0.5 * (camera.cx - 0.5), 0.5 * (camera.cy - 0.5));
  size_t frames_with_depth = 0, frames_in_range = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    PreparedFrame frame = i == 0 ? std::move(first) : Prepare(camera, frames[i], maps, options);
    if (frame.kept > 0) ++frames_with_depth;
    if (frame.in_range_before_mask > 0) ++frames_in_range;
    Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
    bool integrate = frame.kept > 0;
    std::shared_ptr<o3d::geometry::PointCloud> cloud;
    if (tracking) cloud = FrameCloud(camera, frame.depth_m);
    if (!tracking) {
      pose = given_first_inverse * world_from_camera[i].ToMatrix();
    } else if (i > 0) {
      FrameTracking track;
      const Eigen::Matrix4d predicted = previous_pose * velocity;
      pose = predicted;
      if (!cloud->points_.empty() && model.level[0] != nullptr) {
        const Pyramid source = SourcePyramid(*cloud, voxel);
        auto converged = [&](const IcpOutcome& outcome) {
          return outcome.fitness >= options.min_fitness && outcome.rmse <= max_rmse;
        };
        IcpOutcome best =
            RunIcp(source, model, predicted, coarse_distance, options.icp_iterations, 0);
        if (!converged(best) && options.use_odometry && !frame.gray.empty() &&
            !previous.gray.empty()) {
          // Odometry against the previous frame at half resolution, as a second start.
          o3d::geometry::RGBDImage current_rgbd(ToOpen3d(HalfNearest(frame.gray)),
                                                ToOpen3d(HalfNearest(frame.depth_m)));
          o3d::geometry::RGBDImage previous_rgbd(ToOpen3d(HalfNearest(previous.gray)),
                                                 ToOpen3d(HalfNearest(previous.depth_m)));
          o3d::pipelines::odometry::OdometryOption odometry_option(
              {20, 10, 5}, coarse_distance, options.min_depth_m,
              options.max_depth_m > 0 ? options.max_depth_m : 100.0);
          const auto [success, previous_from_current, information] =
              o3d::pipelines::odometry::ComputeRGBDOdometry(
                  current_rgbd, previous_rgbd, half_intrinsic, velocity,
                  o3d::pipelines::odometry::RGBDOdometryJacobianFromHybridTerm(), odometry_option);
          (void)information;
          if (success) {
            const IcpOutcome outcome = RunIcp(source, model, previous_pose * previous_from_current,
                                              coarse_distance, options.icp_iterations, 0);
            if (Better(outcome, best)) best = outcome;
          }
        }
        if (!converged(best) && options.recovery_search && previous_cloud != nullptr &&
            !previous_cloud->points_.empty()) {
          // Turns about where the previous frame looked: its median point.
          const Eigen::Vector3d pivot =
              previous_pose.topLeftCorner<3, 3>() * MedianPoint(*previous_cloud) +
              previous_pose.topRightCorner<3, 1>();
          const Eigen::Vector3d y_axis = previous_pose.block<3, 1>(0, 1);
          const Eigen::Vector3d x_axis = previous_pose.block<3, 1>(0, 0);
          std::vector<std::pair<Eigen::Vector3d, double>> turns;
          for (double deg : {7.5, 15.0, 22.5, 30.0, 37.5, 45.0}) {
            turns.emplace_back(y_axis, deg);
            turns.emplace_back(y_axis, -deg);
          }
          for (double deg : {10.0, 20.0}) {
            turns.emplace_back(x_axis, deg);
            turns.emplace_back(x_axis, -deg);
          }
          // The coarse level for each turn, then the finer two for the best.
          IcpOutcome coarse_best;
          bool have_coarse = false;
          for (const auto& [axis, deg] : turns) {
            const IcpOutcome outcome = Icp(source, model, TurnAbout(predicted, pivot, axis, deg),
                                           coarse_distance, options.icp_iterations, 0);
            if (!have_coarse || Better(outcome, coarse_best)) coarse_best = outcome;
            have_coarse = true;
          }
          IcpOutcome refined = RunIcp(source, model, coarse_best.world_from_camera, coarse_distance,
                                      options.icp_iterations, 1);
          refined.iterations += options.icp_iterations;
          if (Better(refined, best)) best = refined;
        }
        pose = best.world_from_camera;
        track.fitness = best.fitness;
        track.inlier_rmse_m = best.rmse;
        track.iterations = best.iterations;
        track.converged = converged(best);
      }
      if (!track.converged) {
        result.tracking_converged = false;
        if (!options.integrate_lost_frames) integrate = false;
      }
      result.tracking.push_back(track);
    } else {
      FrameTracking reference;
      reference.converged = true;
      reference.fitness = 1;
      result.tracking.push_back(reference);
    }
    if (integrate) {
      const o3d::geometry::RGBDImage rgbd(ToOpen3d(frame.rgb), ToOpen3d(frame.depth_m));
      volume.Integrate(rgbd, intrinsic, pose.inverse());
      if (tracking && !cloud->points_.empty()) AddToModel(*cloud, pose, voxel, &model);
    }
    result.world_from_camera.push_back(Rigid3d::FromMatrix(pose));
    if (tracking) {
      velocity = previous_pose.inverse() * pose;
      if (i == 0) velocity = Eigen::Matrix4d::Identity();
      previous_cloud = cloud;
      previous = std::move(frame);
    }
    previous_pose = pose;
    if (progress) progress->Advance();
  }
  if (progress) progress->Finish();

  const std::shared_ptr<o3d::geometry::TriangleMesh> mesh = volume.ExtractTriangleMesh();
  if (mesh->triangles_.empty()) {
    if (frames_in_range == 0) {
      THROW_INPUT_ERROR << "the fused mesh is empty: no frame has depth within "
                        << RangeText(options);
    }
    if (frames_with_depth == 0) {
      THROW_INPUT_ERROR << "the fused mesh is empty: the masks are empty (no kept pixel has depth "
                        << "within " << RangeText(options) << ")";
    }
    THROW_INPUT_ERROR << "the fused mesh is empty: too few depth pixels for a surface";
  }
  result.mesh.vertices = mesh->vertices_;
  result.mesh.triangles = mesh->triangles_;
  const bool has_color = std::any_of(frames.begin(), frames.end(), [](const FusionFrame& frame) {
    return !frame.color_bgr.empty();
  });
  if (has_color && mesh->HasVertexColors()) {
    result.mesh.colors = mesh->vertex_colors_;
  } else {
    result.mesh.colors.assign(result.mesh.vertices.size(), Eigen::Vector3d(0.5, 0.5, 0.5));
  }
  result.seconds = timer.WallSeconds();
  return result;
}

}  // namespace pairdepth
