// pairdepth fuse --in REC [--poses FILE | --track | --static] --out mesh.ply: TSDF fusion of a
// recording's depth (raw, filtered or denoised) into a coloured mesh, as the paper's section
// 6 fuses frames of a person turning on a chair in front of a fixed LQ camera.

#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pairdepth/dataset/lq_view.h"
#include "pairdepth/dataset/masks.h"
#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/geometry/mesh.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/recon/fusion.h"
#include "pairdepth/recon/poses.h"
#include "pairdepth/recon/render.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

// <out stem>_poses.txt beside the mesh.
fs::path PosesPathFor(const fs::path& out) {
  return out.parent_path() / (out.stem().string() + "_poses.txt");
}

// <out stem>.png: the mesh seen from the first fused camera.
fs::path RenderingPathFor(const fs::path& out) {
  return out.parent_path() / (out.stem().string() + ".png");
}

class FuseCommand : public Command {
 public:
  std::string Name() const override { return "fuse"; }
  std::string Description() const override {
    return "Fuse a recording's depth frames (raw, filtered or denoised) into a coloured mesh "
           "(TSDF): with given poses, tracked (moving camera) or --static (fixed camera, a "
           "masked subject turning)";
  }
  void Register(CLI::App* app) override {
    app->add_option("--in", in_, "Input recording (a folder, or an .mkv / .bag file)")->required();
    app->add_option("--out", out_,
                    "Output mesh, binary PLY with colours (refused if it exists); the poses "
                    "used go beside it as <stem>_poses.txt (TUM)")
        ->required();
    app->add_flag("--force", force_, "Replace the output mesh and poses if they exist");
    OptionsBinder& b = NewBinder(app);
    b.Add("poses", &poses_,
          "Camera poses: a TUM trajectory (.txt, world_from_camera, matched to the frames by "
          "timestamp) or an Open3D .log (one matrix per recording frame, or per fused frame)");
    b.Add("track", &track_, "Track the camera frame to model (the default)");
    b.Add("static", &static_,
          "The camera is fixed and the subject moves (turns on a chair): tracks the subject "
          "inside --mask-dir's masks");
    b.Add("mask-dir", &mask_dir_,
          "One mask image per frame, named like the input's depth files (nonzero = keep)");
    b.Add("min-depth", &options_.min_depth_m, "Nearest depth kept, m");
    b.Add("max-depth", &options_.max_depth_m, "Farthest depth kept, m (0 = no limit)");
    b.Add("edge-margin", &options_.edge_margin_px,
          "Leave out pixels this close to an edge: the mask's edge, a hole, or a depth step "
          "(0 = fuse every pixel)");
    b.Add("edge-jump", &options_.edge_jump,
          "A depth step is a neighbour nearer by more than this share of the depth");
    b.Add("frames", &frames_,
          "Fuse this many evenly spaced frames (first and last included; 0 = all)");
    b.Add("every", &every_, "Fuse every K-th frame (0 = all)");
    b.Add("voxel-mm", &voxel_mm_,
          "TSDF voxel, mm (0 = 1.4 pixel footprints at the first frame's median depth)");
    b.Add("truncation-mm", &truncation_mm_, "TSDF truncation, mm (0 = 5 voxels)");
    b.Add("pose-max-gap", &pose_max_gap_s_,
          "TUM poses: a frame may be this far (s) outside the trajectory, and interpolated "
          "between poses at most twice this apart");
    b.Add("skip-lost", &skip_lost_,
          "Do not integrate frames whose tracking did not converge (default: integrate them "
          "at the best pose found, so a failure shows in the mesh)");
    b.Add("open3d-threads", &options_.open3d_threads,
          "Threads of Open3D's TSDF and ICP loops (0 = --threads; 1 is fastest on a busy machine)");
    AddRecordingReaderOptions(b, &reader_options_);
  }

  int Run() override {
    reader_options_.Check();
    if (static_cast<int>(!poses_.empty()) + static_cast<int>(track_) + static_cast<int>(static_) >
        1) {
      THROW_INPUT_ERROR << "--poses, --track and --static: pass one of them";
    }
    if (frames_ < 0) THROW_INPUT_ERROR << "--frames: " << frames_ << " must be >= 0";
    if (every_ < 0) THROW_INPUT_ERROR << "--every: " << every_ << " must be >= 0";
    if (frames_ > 0 && every_ > 0) THROW_INPUT_ERROR << "--frames and --every: pass one of them";
    if (!(pose_max_gap_s_ >= 0)) THROW_INPUT_ERROR << "--pose-max-gap: must be >= 0";
    if (ToLower(fs::path(out_).extension().string()) != ".ply") {
      THROW_INPUT_ERROR << "--out " << out_ << ": expected a .ply file";
    }
    options_.poses = !poses_.empty() ? PoseMode::kGiven
                     : static_       ? PoseMode::kStatic
                                     : PoseMode::kTrack;
    if (options_.poses == PoseMode::kStatic && mask_dir_.empty()) {
      THROW_INPUT_ERROR << "--static: needs --mask-dir DIR with a mask of the moving subject per "
                        << "frame (the fixed background would hold the tracking still)";
    }
    options_.voxel_m = voxel_mm_ * 1e-3;
    options_.truncation_m = truncation_mm_ * 1e-3;
    options_.integrate_lost_frames = !skip_lost_;
    options_.progress = true;
    options_.Check();
    const fs::path out = out_;
    const fs::path poses_out = PosesPathFor(out);
    CheckOutputPathFree(out, force_);  // before reading anything: fail fast
    CheckOutputPathFree(poses_out, force_);
    const fs::path rendering_out = RenderingPathFor(out);
    CheckOutputPathFree(rendering_out, force_);
    if (!mask_dir_.empty()) {
      std::error_code ec;
      if (!fs::is_directory(mask_dir_, ec))
        THROW_INPUT_ERROR << mask_dir_ << ": mask folder not found";
    }

    const Recording recording = OpenRecording(in_, reader_options_);
    const std::vector<size_t> chosen = ChooseFrames(recording.NumFrames(), frames_, every_);
    if (chosen.empty()) THROW_INPUT_ERROR << in_ << ": the recording has no frames";
    const PinholeCamera& camera = recording.metadata().depth_camera;
    const cv::Size size(camera.width, camera.height);

    // Masks and poses first: a missing one fails before any frame is decoded.
    std::vector<fs::path> mask_files;
    if (!mask_dir_.empty()) {
      for (const size_t i : chosen) {
        const fs::path depth_file = recording.DepthFileName(i);
        const fs::path file = FindMaskFile(mask_dir_, depth_file);
        if (file.empty()) {
          THROW_INPUT_ERROR << mask_dir_ << ": no mask for frame " << recording.frames()[i].index
                            << " (expected " << depth_file.filename().string() << ")";
        }
        mask_files.push_back(file);
      }
    }
    const std::vector<Rigid3d> given = GivenPoses(recording, chosen);

    std::vector<FusionFrame> frames;
    const LqColorRegistration color_registration(recording.metadata());
    for (size_t k = 0; k < chosen.size(); ++k) {
      const RgbdFrame rgbd = recording.ReadFrame(chosen[k]);
      FusionFrame frame;
      frame.timestamp_s = rgbd.timestamp_s;
      frame.depth_m = rgbd.depth_m;
      if (!rgbd.color.empty())
        frame.color_bgr = color_registration.InDepthView(rgbd.color, rgbd.depth_m);
      if (!mask_files.empty()) frame.mask = ReadMaskImage(mask_files[k], size);
      frames.push_back(std::move(frame));
    }

    const FusionResult result = FuseFrames(camera, frames, given, options_);

    std::vector<PoseSample> poses;
    for (size_t k = 0; k < chosen.size(); ++k) {
      poses.push_back({frames[k].timestamp_s, result.world_from_camera[k]});
    }
    WriteTumTrajectory(poses_out, poses);
    try {
      // The mesh as the first fused camera sees it (the mesh's frame is that camera's).
      WriteImage(rendering_out, RenderMesh(result.mesh, camera, Rigid3d::Identity()), true);
      WritePlyMesh(
          out, result.mesh,
          {"pairdepth fuse of " + in_ + " (" + std::to_string(chosen.size()) + " frames)"});
    } catch (...) {
      std::error_code ec;
      fs::remove(poses_out, ec);  // a failed run leaves no output
      fs::remove(rendering_out, ec);
      throw;
    }

    std::string tracking;
    if (!result.tracking.empty()) {
      size_t converged = 0;
      tracking = "; tracking (fitness/RMSE mm):";
      char buffer[96];
      for (size_t k = 0; k < result.tracking.size(); ++k) {
        const FrameTracking& t = result.tracking[k];
        if (t.converged) ++converged;
        if (k == 0) {
          std::snprintf(buffer, sizeof(buffer), " %lld ref", recording.frames()[chosen[k]].index);
        } else {
          std::snprintf(buffer, sizeof(buffer), " %lld %.2f/%.1f %s",
                        recording.frames()[chosen[k]].index, t.fitness, 1000 * t.inlier_rmse_m,
                        t.converged ? "ok" : "LOST");
        }
        tracking += buffer;
      }
      tracking += " (" + std::to_string(converged) + "/" + std::to_string(result.tracking.size()) +
                  " converged)";
      if (!result.tracking_converged) {
        spdlog::warn("tracking did not converge on {} of {} frames; the mesh may be garbled",
                     result.tracking.size() - converged, result.tracking.size());
      }
    }
    static const char* kModeNames[] = {"given poses", "tracked", "static camera"};
    Print(
        "fused %zu of %zu frames (%s), voxel %.1f mm, truncation %.1f mm, %zu triangles in %.1f "
        "s%s\n"
        "wrote %s\nwrote %s\nwrote %s\n",
        chosen.size(), recording.NumFrames(), kModeNames[static_cast<int>(options_.poses)],
        1000 * result.voxel_m, 1000 * result.truncation_m, result.mesh.triangles.size(),
        result.seconds, tracking.c_str(), out.c_str(), poses_out.c_str(), rendering_out.c_str());
    return 0;
  }

 private:
  // --poses for the chosen frames (empty without --poses).
  std::vector<Rigid3d> GivenPoses(const Recording& recording,
                                  const std::vector<size_t>& chosen) const {
    std::vector<Rigid3d> given;
    if (poses_.empty()) return given;
    const fs::path path = poses_;
    const std::string extension = ToLower(path.extension().string());
    if (extension == ".log") {
      const std::vector<Rigid3d> log = ReadOpen3dLog(path);
      if (log.size() == recording.NumFrames()) {
        for (const size_t i : chosen) given.push_back(log[i]);
      } else if (log.size() == chosen.size()) {
        given = log;
      } else {
        THROW_INPUT_ERROR << poses_ << ": " << log.size() << " poses, but the recording has "
                          << recording.NumFrames() << " frames and " << chosen.size()
                          << " are fused (a .log needs one pose per recording frame or per fused "
                          << "frame)";
      }
      return given;
    }
    if (extension != ".txt") {
      THROW_INPUT_ERROR << poses_ << ": expected a TUM trajectory (.txt) or an Open3D .log";
    }
    const std::vector<PoseSample> trajectory = ReadTumTrajectory(path);
    for (const size_t i : chosen) {
      const FrameEntry& entry = recording.frames()[i];
      const std::optional<Rigid3d> pose = PoseAt(trajectory, entry.timestamp_s, pose_max_gap_s_);
      if (!pose) {
        THROW_INPUT_ERROR << poses_ << ": no pose for frame " << entry.index << " at "
                          << FormatDouble(entry.timestamp_s) << " s (the trajectory covers "
                          << FormatDouble(trajectory.front().timestamp_s) << "-"
                          << FormatDouble(trajectory.back().timestamp_s) << " s; --pose-max-gap "
                          << FormatDouble(pose_max_gap_s_) << " s)";
      }
      given.push_back(*pose);
    }
    return given;
  }

  std::string in_, out_;
  bool force_ = false;
  std::string poses_;
  bool track_ = false, static_ = false, skip_lost_ = false;
  std::string mask_dir_;
  int frames_ = 0, every_ = 0;
  double voxel_mm_ = 0, truncation_mm_ = 0;
  double pose_max_gap_s_ = 0.05;
  FusionOptions options_;
  RecordingReaderOptions reader_options_;
};

}  // namespace

std::unique_ptr<Command> MakeFuseCommand() { return std::make_unique<FuseCommand>(); }

}  // namespace pairdepth
