#include "pairdepth/sim/simulator.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <random>
#include <type_traits>

#include "pairdepth/io/image_io.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/io/visualize.h"
#include "pairdepth/sim/distributions.h"
#include "pairdepth/sim/noise.h"
#include "pairdepth/sim/noise_json.h"
#include "pairdepth/sim/scene.h"
#include "pairdepth/sim/surface.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/strings.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

// Random draws: every take's numbers come from std::mt19937_64 streams seeded by
// DeriveSeed, through sim/distributions.h (the same numbers with any standard library).
// Where one expression used to make several draws (the arguments of a constructor), the
// draws are now separate statements in the order GCC evaluated them (right to left), so
// the takes did not change and no longer depend on the compiler's order of evaluation.

constexpr double kTruthDepthUnitM = 0.0002;  // 0.2 mm steps up to 13.1 m
constexpr const char* kTruthFormat = "pairdepth-simulation-truth";

// Seeds of the independent random streams of a sequence.
enum Stream : uint64_t {
  kStreamScene = 1,
  kStreamRig,
  kStreamClock,
  kStreamLqFrame,
  kStreamHqFrame,
  kStreamLqNoiseField,
  kStreamSensors,
};

// The LQ device's stream, drawn from the run's seed (sequence k's seed is
// DeriveSeed(seed, k) for small k; this constant is far from any take index).
constexpr uint64_t kLqDeviceStream = 0x6c712d646576ull;  // "lq-dev"

// The depth range of the preview's colourised depth images (metres).
constexpr double kPreviewDepthMinM = 0.3, kPreviewDepthMaxM = 5.0;

bool IsTiny(const std::string& preset) { return preset == "tiny"; }
bool IsChairTurn(const std::string& scene) { return scene == "chair-turn"; }

// ---------------------------------------------------------------------------------------
// Planning: everything a take needs but the scene, drawn from its seed (cheap, done for all
// takes first so that the progress bar knows the number of frames).

// A rig as people build them: the HQ sensor a few cm to 15 cm beside or above the LQ one,
// turned by a few degrees.
Rigid3d RandomLqFromHq(std::mt19937_64* rng) {
  const double baseline = UniformReal(rng, 0.03, 0.15);
  const double angle = UniformReal(rng, 0.0, 2.0 * M_PI);
  const Eigen::Vector3d direction(std::cos(angle), std::sin(angle), UniformReal(rng, -0.2, 0.2));
  const double axis_z = UniformReal(rng, -1, 1);  // z, y, x: see "Random draws" above
  const double axis_y = UniformReal(rng, -1, 1);
  const double axis_x = UniformReal(rng, -1, 1);
  Eigen::Vector3d axis(axis_x, axis_y, axis_z);
  if (axis.norm() < 1e-3) axis = Eigen::Vector3d::UnitY();
  const double rotation_deg = UniformReal(rng, 1.0, 5.0);
  return Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(rotation_deg * M_PI / 180.0, axis.normalized())),
      baseline * direction.normalized());
}

// A uniformly random unit vector: three standard normal numbers (drawn z, y, x),
// normalised. Each direction has a normal generator of its own (the second number of its
// last pair is dropped with it).
Eigen::Vector3d RandomDirection(std::mt19937_64* rng) {
  NormalDistribution normal(0.0, 1.0);
  const double z = normal.Draw(rng);
  const double y = normal.Draw(rng);
  const double x = normal.Draw(rng);
  return Eigen::Vector3d(x, y, z).normalized();
}

// lq_from_hq moved by a rotation of up to max_deg about a random axis and a translation of
// up to max_m in a random direction (--rig-nudge-deg, --rig-nudge-mm).
Rigid3d NudgeRig(const Rigid3d& lq_from_hq, double max_deg, double max_m, std::mt19937_64* rng) {
  const Eigen::Vector3d axis = RandomDirection(rng);
  const double angle = UniformReal(rng, 0.0, max_deg) * M_PI / 180.0;
  // The length before the direction (the order GCC evaluated `direction * length` in).
  const double length = UniformReal(rng, 0.0, max_m);
  const Eigen::Vector3d shift = RandomDirection(rng) * length;
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis)), shift) * lq_from_hq;
}

// The take's rig (--rig, --rig-nudge-*). `rig_rng` is the take's rig stream, which goes on
// to draw the clock offset.
Rigid3d PlanLqFromHq(const SimulateOptions& options, uint64_t take_seed, std::mt19937_64* rig_rng) {
  Rigid3d lq_from_hq = RandomLqFromHq(rig_rng);
  if (options.rig == "shared") {
    // Drawn from the seed alone, then nudged from the take's own stream (the take's draw
    // above stays, so a take's clocks and scene do not change).
    std::mt19937_64 shared_rng(DeriveSeed(options.seed, kStreamRig, 1));
    lq_from_hq = RandomLqFromHq(&shared_rng);
  }
  if (options.rig_nudge_deg > 0.0 || options.rig_nudge_m > 0.0) {
    std::mt19937_64 nudge_rng(DeriveSeed(take_seed, kStreamRig, 2));
    lq_from_hq = NudgeRig(lq_from_hq, options.rig_nudge_deg, options.rig_nudge_m, &nudge_rng);
  }
  return lq_from_hq;
}

// The clock offset Δ (--time-offset, --max-offset).
double PlanTimeOffset(const SimulateOptions& options, std::mt19937_64* rig_rng) {
  return options.time_offset == "random"
             ? UniformReal(rig_rng, -options.max_offset_s, options.max_offset_s)
             : ParseFiniteDouble(options.time_offset, "--time-offset");
}

// The two sensors' clocks: rates perturbed and kept unequal, start and stop times a little
// apart, the HQ epoch random and the LQ epoch Δ after it, jitter and drops; or, for
// --still, one capture of each at the same random instant.
void PlanClocks(const SimulateOptions& options, uint64_t take_seed, double seconds,
                double time_offset_s, SensorClockOptions* lq_clock, SensorClockOptions* hq_clock) {
  std::mt19937_64 clock_rng(DeriveSeed(take_seed, kStreamClock));
  const double hq_epoch = UniformReal(&clock_rng, 100.0, 10000.0);
  const double lq_fps = options.lq_fps * (1.0 + UniformReal(&clock_rng, -0.005, 0.005));
  double hq_fps = options.hq_fps * (1.0 + UniformReal(&clock_rng, -0.005, 0.005));
  // Keep the rates unequal (by at least 0.1%) so frame pairs drift against each other.
  if (std::abs(hq_fps - lq_fps) < 0.001 * lq_fps) hq_fps = lq_fps * 1.002;
  lq_clock->fps = lq_fps;
  hq_clock->fps = hq_fps;
  // Each sensor starts and stops up to 0.4 s (a tenth of a short take) apart.
  const double margin = std::min(0.4, 0.1 * seconds);
  lq_clock->start_s = UniformReal(&clock_rng, 0.0, margin);
  hq_clock->start_s = UniformReal(&clock_rng, 0.0, margin);
  lq_clock->stop_s = seconds - UniformReal(&clock_rng, 0.0, margin);
  hq_clock->stop_s = seconds - UniformReal(&clock_rng, 0.0, margin);
  hq_clock->epoch_s = hq_epoch;
  lq_clock->epoch_s = hq_epoch + time_offset_s;
  lq_clock->jitter_s = 1e-3 * UniformReal(&clock_rng, options.jitter_min_ms, options.jitter_max_ms);
  hq_clock->jitter_s = 1e-3 * UniformReal(&clock_rng, options.jitter_min_ms, options.jitter_max_ms);
  lq_clock->drop_probability = options.drop_probability;
  hq_clock->drop_probability = options.drop_probability;

  if (options.still) {
    // One capture of each sensor at the same instant, in the take's motion.
    std::mt19937_64 still_rng(DeriveSeed(take_seed, kStreamClock, 5));
    const double t = UniformReal(&still_rng, 0.25, 0.9) * seconds;
    for (SensorClockOptions* c : {lq_clock, hq_clock}) {
      c->start_s = t;
      c->stop_s = t + 0.5 / c->fps;
      c->jitter_s = 0.0;
      c->drop_probability = 0.0;
    }
  }
}

// The kept frames of each sensor (one stream for both, LQ first).
void SimulateClocks(const SimulateOptions& options, uint64_t take_seed, double seconds,
                    const SensorClockOptions& lq_clock, const SensorClockOptions& hq_clock,
                    std::vector<ClockFrame>* lq_frames, std::vector<ClockFrame>* hq_frames) {
  std::mt19937_64 frames_rng(DeriveSeed(take_seed, kStreamClock, 99));
  *lq_frames = SimulateClock(lq_clock, &frames_rng);
  *hq_frames = SimulateClock(hq_clock, &frames_rng);
  if (!options.still && (lq_frames->size() < 2 || hq_frames->size() < 2)) {
    THROW_INPUT_ERROR << "--seconds: " << seconds
                      << " s is too short: each sensor needs at least 2 frames";
  }
}

// The LQ noise model with its pixel-sized parameters (given for a 640-wide image) scaled
// to the preset's resolution, so the tiny preset has the same look as the real one, scaled
// down.
LqDepthNoiseOptions ScaleLqNoiseToCamera(const LqDepthNoiseOptions& noise,
                                         const PinholeCamera& lq_camera) {
  LqDepthNoiseOptions scaled = noise;
  const double pixel_scale = lq_camera.width / 640.0;
  scaled.lowfreq_cell_px = std::max(2.0, scaled.lowfreq_cell_px * pixel_scale);
  if (scaled.shadow_band_px > 0) {
    scaled.shadow_band_px =
        std::max(1, static_cast<int>(std::lround(scaled.shadow_band_px * pixel_scale)));
  }
  return scaled;
}

ColorSensorOptions RandomColorSensor(std::mt19937_64* rng, double exposure_lo, double exposure_hi) {
  ColorSensorOptions options;
  options.exposure = UniformReal(rng, exposure_lo, exposure_hi);
  const double red_gain = UniformReal(rng, 0.85, 1.15);  // red, then blue: see "Random draws"
  const double blue_gain = UniformReal(rng, 0.85, 1.15);
  options.white_balance = cv::Vec3d(blue_gain, 1.0, red_gain);
  options.read_noise_dn = UniformReal(rng, 1.0, 2.5);
  options.shot_noise_dn = UniformReal(rng, 1.5, 3.0);
  options.vignetting = UniformReal(rng, 0.05, 0.25);
  return options;
}

// Everything one sequence needs, drawn from its seed.
struct SequencePlan {
  std::string name;
  uint64_t seed = 0;
  uint64_t lq_device_seed = 0;  // the LQ device's fixed pattern (the same for every take)
  double time_offset_s = 0.0;
  Rigid3d lq_from_hq;
  SensorClockOptions lq_clock, hq_clock;
  LqDepthNoiseOptions lq_noise;
  HqDepthNoiseOptions hq_noise;
  ColorSensorOptions lq_color, hq_color;
  std::vector<ClockFrame> lq_frames, hq_frames;  // the kept frames of each sensor
};

// Take k's plan: its rig, clock offset, clocks and kept frames, noise models and colour
// sensors.
SequencePlan PlanSequence(const SimulateOptions& options, int k, double seconds,
                          const RigCameras& cameras) {
  SequencePlan plan;
  plan.name = SimulatedSequenceName(k);
  plan.seed = DeriveSeed(options.seed, static_cast<uint64_t>(k));
  plan.lq_device_seed = DeriveSeed(options.seed, kLqDeviceStream);
  std::mt19937_64 rig_rng(DeriveSeed(plan.seed, kStreamRig));
  plan.lq_from_hq = PlanLqFromHq(options, plan.seed, &rig_rng);
  plan.time_offset_s = PlanTimeOffset(options, &rig_rng);
  PlanClocks(options, plan.seed, seconds, plan.time_offset_s, &plan.lq_clock, &plan.hq_clock);
  plan.lq_noise = ScaleLqNoiseToCamera(options.lq_noise, cameras.lq);
  SimulateClocks(options, plan.seed, seconds, plan.lq_clock, plan.hq_clock, &plan.lq_frames,
                 &plan.hq_frames);
  std::mt19937_64 sensor_rng(DeriveSeed(plan.seed, kStreamSensors));
  plan.lq_color = RandomColorSensor(&sensor_rng, 0.9, 1.3);
  plan.hq_color = RandomColorSensor(&sensor_rng, 0.8, 1.2);
  return plan;
}

// ---------------------------------------------------------------------------------------
// Recording one take: the scene, the writers, the LQ and HQ frames (rendered, made noisy
// and written in parallel), truth.json and the preview.

// Where the sensors are in the scene's world.
struct RigPoses {
  Rigid3d world_from_lq;        // the scene's suggested camera
  Rigid3d world_from_hq;        // HQ depth camera
  Rigid3d world_from_hq_color;  // HQ colour camera
};

RigPoses PlaceRig(const Scene& scene, const Rigid3d& lq_from_hq, const RigCameras& cameras) {
  RigPoses poses;
  poses.world_from_lq = scene.SuggestedWorldFromCamera();
  poses.world_from_hq = poses.world_from_lq * lq_from_hq;
  poses.world_from_hq_color = poses.world_from_hq * cameras.hq_color_from_depth.Inverse();
  return poses;
}

RecordingMetadata LqRecordingMetadata(const RigCameras& cameras) {
  RecordingMetadata meta;
  meta.sensor = "simulated TrueDepth-like LQ (pairdepth simulate)";
  meta.depth_camera = cameras.lq;
  meta.color_camera = cameras.lq;
  meta.depth_unit_m = 0.001;
  return meta;
}

RecordingMetadata HqRecordingMetadata(const RigCameras& cameras) {
  RecordingMetadata meta;
  meta.sensor = "simulated Kinect v2-like HQ (pairdepth simulate)";
  meta.depth_camera = cameras.hq_depth;
  meta.color_camera = cameras.hq_color;
  meta.color_from_depth = cameras.hq_color_from_depth;
  meta.depth_unit_m = 0.001;
  return meta;
}

// Declares a sensor's kept frames (timestamps and frame counters) to its writer.
void DeclareClockFrames(const std::vector<ClockFrame>& frames, RecordingWriter* writer) {
  std::vector<double> times;
  std::vector<long long> indices;
  for (const ClockFrame& f : frames) {
    times.push_back(f.timestamp_s);
    indices.push_back(f.index);
  }
  writer->DeclareFrames(times, indices);
}

// The sensor models of a take. One LQ device records every take of a run: its
// fixed-pattern error comes from the run's seed, not the take's.
struct SensorModels {
  explicit SensorModels(const SequencePlan& plan, const RigCameras& cameras)
      : lq_depth(plan.lq_noise, cameras.lq, plan.lq_device_seed),
        hq_depth(plan.hq_noise),
        lq_color(plan.lq_color),
        hq_color(plan.hq_color) {}
  LqDepthNoise lq_depth;
  HqDepthNoise hq_depth;
  ColorSensor lq_color, hq_color;
};

// The preview's rows: an LQ frame at 10%, 50% and 90% of the take and the HQ frame
// nearest to it in capture time; the frame loops fill in the tiles.
struct PreviewFrames {
  std::mutex mutex;
  std::vector<size_t> lq_slots;  // which LQ frames to show
  std::vector<size_t> hq_slots;  // the HQ frame nearest in capture time to each
  std::vector<std::vector<Tile>> rows;
};

void ChoosePreviewFrames(const std::vector<ClockFrame>& lq_frames,
                         const std::vector<ClockFrame>& hq_frames, PreviewFrames* preview) {
  for (double share : {0.1, 0.5, 0.9}) {
    const size_t lq = static_cast<size_t>(share * (lq_frames.size() - 1));
    size_t best = 0;
    for (size_t j = 0; j < hq_frames.size(); ++j) {
      if (std::abs(hq_frames[j].capture_time_s - lq_frames[lq].capture_time_s) <
          std::abs(hq_frames[best].capture_time_s - lq_frames[lq].capture_time_s)) {
        best = j;
      }
    }
    preview->lq_slots.push_back(lq);
    preview->hq_slots.push_back(best);
  }
  preview->rows.assign(preview->lq_slots.size(), std::vector<Tile>(5));
}

// Renders every LQ frame, adds the LQ sensor's depth and colour noise (one stream per
// frame, from its frame counter) and writes it with its clean depth and figure mask
// (truth/). Frames are independent given their seeds: they run in parallel (rendering
// inside runs serially then, as nested parallel loops do).
void RecordLqFrames(const Scene& scene, const SequencePlan& plan, const PinholeCamera& camera,
                    const Rigid3d& world_from_lq, const SensorModels& sensors,
                    const fs::path& folder, RecordingWriter* writer, PreviewFrames* preview,
                    ProgressBar* progress) {
  const std::vector<ClockFrame>& frames = plan.lq_frames;
  ParallelFor(0, frames.size(), [&](size_t i) {
    // Per-thread buffers: a 1080p render allocates ~50 MB, and page-faulting that in for
    // every frame cost more kernel time than the encoding.
    thread_local RenderBuffers clean;
    scene.Render(frames[i].capture_time_s, camera, world_from_lq, &clean);
    std::mt19937_64 rng(
        DeriveSeed(plan.seed, kStreamLqFrame, static_cast<uint64_t>(frames[i].index)));
    const cv::Mat depth = sensors.lq_depth.Apply(clean, &rng);
    const cv::Mat color = sensors.lq_color.Apply(clean.color, &rng);
    writer->WriteFrame(i, color, depth);
    WriteDepthMetersPng16(folder / "truth" / "depth" / (FrameFileStem(i) + ".png"), clean.depth_m,
                          kTruthDepthUnitM, false);
    const cv::Mat mask = clean.object_id == kObjectFigure;
    WriteImage(folder / "truth" / "mask" / (FrameFileStem(i) + ".png"), mask, false);
    for (size_t r = 0; r < preview->lq_slots.size(); ++r) {
      if (preview->lq_slots[r] != i) continue;
      std::lock_guard<std::mutex> lock(preview->mutex);
      char caption[64];
      std::snprintf(caption, sizeof(caption), "LQ colour, t=%.2f s", frames[i].capture_time_s);
      preview->rows[r][0] = {color, caption};
      preview->rows[r][1] = {ColorizeDepth(depth, kPreviewDepthMinM, kPreviewDepthMaxM),
                             "LQ depth"};
      preview->rows[r][2] = {ColorizeDepth(clean.depth_m, kPreviewDepthMinM, kPreviewDepthMaxM),
                             "clean depth (truth)"};
    }
    progress->Advance();
  });
}

// Renders every HQ frame (depth and colour camera), adds the HQ sensor's noise (one stream
// per frame) and writes it; in parallel as RecordLqFrames.
void RecordHqFrames(const Scene& scene, const SequencePlan& plan, const RigCameras& cameras,
                    const RigPoses& poses, const SensorModels& sensors, RecordingWriter* writer,
                    PreviewFrames* preview, ProgressBar* progress) {
  const std::vector<ClockFrame>& frames = plan.hq_frames;
  ParallelFor(0, frames.size(), [&](size_t j) {
    // Only what each sensor model reads: the ToF model the depth and incidence (no
    // textures then), the colour camera the colour.
    thread_local RenderBuffers clean_depth, clean_color;
    scene.Render(frames[j].capture_time_s, cameras.hq_depth, poses.world_from_hq, &clean_depth,
                 kRenderDepth | kRenderCosIncidence);
    scene.Render(frames[j].capture_time_s, cameras.hq_color, poses.world_from_hq_color,
                 &clean_color, kRenderColor);
    std::mt19937_64 rng(
        DeriveSeed(plan.seed, kStreamHqFrame, static_cast<uint64_t>(frames[j].index)));
    const cv::Mat depth = sensors.hq_depth.Apply(clean_depth, &rng);
    thread_local cv::Mat color;  // (Apply allocates anew while the preview holds it)
    sensors.hq_color.Apply(clean_color.color, &rng, &color);
    writer->WriteFrame(j, color, depth);
    for (size_t r = 0; r < preview->hq_slots.size(); ++r) {
      if (preview->hq_slots[r] != j) continue;
      std::lock_guard<std::mutex> lock(preview->mutex);
      preview->rows[r][3] = {color, "HQ colour"};
      preview->rows[r][4] = {ColorizeDepth(depth, kPreviewDepthMinM, kPreviewDepthMaxM),
                             "HQ depth"};
    }
    progress->Advance();
  });
}

Json ClockFramesToJson(const std::vector<ClockFrame>& frames) {
  Json out = Json::array();
  for (const ClockFrame& f : frames) {
    out.push_back(
        {{"index", f.index}, {"timestamp_s", f.timestamp_s}, {"capture_time_s", f.capture_time_s}});
  }
  return out;
}

std::vector<ClockFrame> ClockFramesFromJson(const JsonField& field) {
  std::vector<ClockFrame> frames;
  for (size_t i = 0; i < field.ArraySize(); ++i) {
    ClockFrame f;
    f.index = field[i]["index"].Integer();
    f.timestamp_s = field[i]["timestamp_s"].FiniteDouble();
    f.capture_time_s = field[i]["capture_time_s"].FiniteDouble();
    frames.push_back(f);
  }
  return frames;
}

// truth.json: what the take is (its options, seeds, rig, clock offset, where the LQ camera
// is in the world, the figure's height) and each sensor's clock, noise and kept frames.
Json SequenceTruthJson(const SimulateOptions& options, const SequencePlan& plan,
                       const RigCameras& cameras, const Rigid3d& world_from_lq,
                       double figure_height_m) {
  return {
      {"format", kTruthFormat},
      {"version", 1},
      {"sequence", plan.name},
      {"scene", options.scene},
      {"rig", options.rig},
      {"still", options.still},
      {"seed", plan.seed},
      {"lq_device_seed", plan.lq_device_seed},
      {"time_offset_s", plan.time_offset_s},
      {"lq_from_hq", Rigid3dToJson(plan.lq_from_hq)},
      {"world_from_lq", Rigid3dToJson(world_from_lq)},
      {"figure_height_m", figure_height_m},
      {"truth_depth_unit_m", kTruthDepthUnitM},
      {"lq",
       {{"fps", plan.lq_clock.fps},
        {"epoch_s", plan.lq_clock.epoch_s},
        {"jitter_s", plan.lq_clock.jitter_s},
        {"drop_probability", plan.lq_clock.drop_probability},
        // As --lq-noise takes it (pixel sizes of a 640-wide image), and the preset's scale
        // of those sizes.
        {"noise", LqNoiseToJson(options.lq_noise)},
        {"noise_pixel_scale", cameras.lq.width / 640.0},
        {"color_sensor", ColorSensorToJson(plan.lq_color)},
        {"frames", ClockFramesToJson(plan.lq_frames)}}},
      {"hq",
       {{"fps", plan.hq_clock.fps},
        {"epoch_s", plan.hq_clock.epoch_s},
        {"jitter_s", plan.hq_clock.jitter_s},
        {"drop_probability", plan.hq_clock.drop_probability},
        {"noise", HqNoiseToJson(plan.hq_noise)},
        {"color_sensor", ColorSensorToJson(plan.hq_color)},
        {"frames", ClockFramesToJson(plan.hq_frames)}}},
  };
}

// The chair-turn take's truth: the LQ camera's pose relative to the turning subject for
// each LQ frame (subject frame = the LQ camera frame at frame 0): a point seen in frame i,
// mapped by pose i, is where that point of the subject was at frame 0.
std::vector<Rigid3d> SubjectPoses(const Scene& scene, const std::vector<ClockFrame>& frames,
                                  const Rigid3d& world_from_lq) {
  std::vector<Rigid3d> poses;
  const Rigid3d lq_from_world = world_from_lq.Inverse();
  for (const ClockFrame& f : frames) {
    const Rigid3d back_to_frame0 =
        scene.FigureMotionBetween(f.capture_time_s, frames.front().capture_time_s);
    poses.push_back(lq_from_world * back_to_frame0 * world_from_lq);
  }
  return poses;
}

// truth/subject_poses.txt: TUM trajectory lines "timestamp tx ty tz qx qy qz qw", the
// timestamp the LQ recording's.
void WriteSubjectPoses(const fs::path& path, const std::vector<ClockFrame>& frames,
                       const std::vector<Rigid3d>& poses) {
  std::string text =
      "# pairdepth simulate --scene chair-turn: the LQ camera's pose relative to the turning\n"
      "# subject per LQ frame (world = the subject's frame, the LQ camera frame at frame 0)\n"
      "# timestamp tx ty tz qx qy qz qw\n";
  for (size_t i = 0; i < frames.size(); ++i) {
    const std::array<double, 4> q = poses[i].RotationXyzw();
    const Eigen::Vector3d& t = poses[i].translation;
    char line[256];
    std::snprintf(line, sizeof(line), "%.6f %.9f %.9f %.9f %.12f %.12f %.12f %.12f\n",
                  frames[i].timestamp_s, t.x(), t.y(), t.z(), q[0], q[1], q[2], q[3]);
    text += line;
  }
  WriteFileAtomic(path, text, false);
}

// truth.json's "chair_turn" block: the arc, the turn's window (world time) and its axis in
// LQ camera coordinates (the subject turns by +yaw about axis_direction_lq).
Json ChairTurnTruthJson(const Scene& scene, const SceneOptions& scene_options,
                        const Rigid3d& world_from_lq) {
  const Rigid3d lq_from_world = world_from_lq.Inverse();
  const Eigen::Vector3d point = lq_from_world * scene.ChairTurnAxisPoint();
  const Eigen::Vector3d direction = lq_from_world.rotation * Eigen::Vector3d::UnitY();
  return {{"arc_deg", scene_options.chair_turn_arc_deg},
          {"yaw_profile", "smoothstep"},
          {"turn_start_s", scene_options.turn_start_s},
          {"turn_end_s", scene_options.turn_end_s},
          {"axis_point_lq", {point.x(), point.y(), point.z()}},
          {"axis_direction_lq", {direction.x(), direction.y(), direction.z()}},
          {"surface", "truth/surface.ply"},
          {"subject_poses", "truth/subject_poses.txt"}};
}

// preview.png: the preview's rows, five tiles each.
void WritePreview(const PreviewFrames& preview, const PinholeCamera& lq_camera,
                  const fs::path& file) {
  std::vector<Tile> tiles;
  for (const auto& row : preview.rows) tiles.insert(tiles.end(), row.begin(), row.end());
  const int tile_height = std::max(120, std::min(360, lq_camera.height));
  WriteImage(file, MakeContactSheet(tiles, 5, tile_height), false);
}

// Records take `plan` into `folder`: lq/ and hq/ recordings, truth/ (clean depth and figure
// mask of each LQ frame), truth.json and, with --preview, preview.png.
void SimulateSequence(const SimulateOptions& options, const SequencePlan& plan,
                      const RigCameras& cameras, SceneOptions scene_options, const fs::path& folder,
                      ProgressBar* progress, SimulatedSequence* result) {
  const bool chair_turn = scene_options.chair_turn_arc_deg > 0.0;
  if (chair_turn) {
    // The turn spans the LQ recording: its first frame at -arc/2, its last at +arc/2.
    scene_options.turn_start_s = plan.lq_frames.front().capture_time_s;
    scene_options.turn_end_s = plan.lq_frames.back().capture_time_s;
  }
  const Scene scene = Scene::Random(DeriveSeed(plan.seed, kStreamScene), scene_options);
  const RigPoses poses = PlaceRig(scene, plan.lq_from_hq, cameras);

  RecordingWriterOptions writer_options;
  writer_options.color_extension = ".jpg";
  RecordingWriter lq_writer(folder / "lq", LqRecordingMetadata(cameras), writer_options);
  RecordingWriter hq_writer(folder / "hq", HqRecordingMetadata(cameras), writer_options);
  DeclareClockFrames(plan.lq_frames, &lq_writer);
  DeclareClockFrames(plan.hq_frames, &hq_writer);
  fs::create_directories(folder / "truth" / "depth");
  fs::create_directories(folder / "truth" / "mask");

  const SensorModels sensors(plan, cameras);
  PreviewFrames preview;
  if (options.preview) ChoosePreviewFrames(plan.lq_frames, plan.hq_frames, &preview);

  // The cameras' ray tables first, on all cores (the frame loops render serially).
  for (const PinholeCamera* camera : {&cameras.lq, &cameras.hq_depth, &cameras.hq_color}) {
    Scene::PrepareCamera(*camera);
  }
  RecordLqFrames(scene, plan, cameras.lq, poses.world_from_lq, sensors, folder, &lq_writer,
                 &preview, progress);
  RecordHqFrames(scene, plan, cameras, poses, sensors, &hq_writer, &preview, progress);
  lq_writer.Finish();
  hq_writer.Finish();

  Json truth =
      SequenceTruthJson(options, plan, cameras, poses.world_from_lq, scene.FigureHeightM());
  if (chair_turn) {
    const double t0 = plan.lq_frames.front().capture_time_s;
    const TriangleMesh surface = FigureSurface(scene, t0, poses.world_from_lq);
    char when[160];
    std::snprintf(when, sizeof(when),
                  "at the capture of LQ frame 0 (world time %.6f s, LQ timestamp %.6f s)", t0,
                  plan.lq_frames.front().timestamp_s);
    WritePlyMesh(
        folder / "truth" / "surface.ply", surface,
        {"pairdepth simulate --scene chair-turn: the figure's true surface (person and chair)",
         when, "in LQ camera coordinates: x right, y down, z forward, metres"});
    WriteSubjectPoses(folder / "truth" / "subject_poses.txt", plan.lq_frames,
                      SubjectPoses(scene, plan.lq_frames, poses.world_from_lq));
    truth["chair_turn"] = ChairTurnTruthJson(scene, scene_options, poses.world_from_lq);
  }
  WriteJsonFile(folder / "truth.json", truth, false);
  if (options.preview) WritePreview(preview, cameras.lq, folder / "preview.png");
  result->name = plan.name;
  result->time_offset_s = plan.time_offset_s;
  result->lq_from_hq = plan.lq_from_hq;
  result->lq_frames = plan.lq_frames.size();
  result->hq_frames = plan.hq_frames.size();
}

}  // namespace

LqDepthNoiseOptions LoadLqNoise(const std::string& file_or_inline) {
  const size_t start = file_or_inline.find_first_not_of(" \t\r\n");
  if (start == std::string::npos) return {};
  if (file_or_inline[start] == '{' || file_or_inline[start] == '[') {
    return LqNoiseFromJson(ParseJson(file_or_inline, "--lq-noise"), "--lq-noise");
  }
  const Json json = ReadJsonFile(file_or_inline);
  // A take's truth.json: the LQ sensor's noise block.
  if (json.is_object() && json.contains("format") && json["format"] == kTruthFormat) {
    const JsonField root(file_or_inline, &json);
    return LqNoiseFromJson(root["lq"]["noise"].value(), file_or_inline + ": lq.noise");
  }
  return LqNoiseFromJson(json, file_or_inline);
}

void SimulateOptions::Check() const {
  if (preset != "default" && preset != "tiny") {
    THROW_INPUT_ERROR << "--preset: unknown preset '" << preset << "' (use default or tiny)";
  }
  if (scene != "default" && scene != "gaps" && !IsChairTurn(scene)) {
    THROW_INPUT_ERROR << "--scene: unknown scene '" << scene
                      << "' (use default, gaps or chair-turn)";
  }
  if (!(turn_arc_deg >= 10.0 && turn_arc_deg <= 360.0)) {
    THROW_INPUT_ERROR << "--turn-arc-deg: must be in [10, 360] degrees, got " << turn_arc_deg;
  }
  if (IsChairTurn(scene) && still) {
    THROW_INPUT_ERROR << "--still: a chair-turn take needs frames over the turn, not one still";
  }
  if (sequences < 1 || sequences > 1000) {
    THROW_INPUT_ERROR << "--sequences: must be between 1 and 1000, got " << sequences;
  }
  if (!std::isfinite(seconds) || seconds < 0 || seconds > 3600) {
    THROW_INPUT_ERROR << "--seconds: must be in [0, 3600] (0 = the preset's), got " << seconds;
  }
  if (time_offset != "random") {
    ParseFiniteDouble(time_offset, "--time-offset (seconds, or \"random\")");
  }
  if (!std::isfinite(max_offset_s) || max_offset_s < 0) {
    THROW_INPUT_ERROR << "--max-offset: must be >= 0 seconds, got " << max_offset_s;
  }
  if (!(lq_fps > 0 && lq_fps <= 240) || !(hq_fps > 0 && hq_fps <= 240)) {
    THROW_INPUT_ERROR << "--lq-fps/--hq-fps: must be in (0, 240]";
  }
  if (!(jitter_min_ms >= 0 && jitter_max_ms >= jitter_min_ms && jitter_max_ms < 8)) {
    THROW_INPUT_ERROR << "--jitter-min-ms/--jitter-max-ms: need 0 <= min <= max < 8 ms";
  }
  if (!(drop_probability >= 0 && drop_probability < 0.5)) {
    THROW_INPUT_ERROR << "--drop-probability: must be in [0, 0.5), got " << drop_probability;
  }
  if (rig != "random" && rig != "shared") {
    THROW_INPUT_ERROR << "--rig: unknown rig '" << rig << "' (use random or shared)";
  }
  if (!(rig_nudge_deg >= 0 && rig_nudge_deg <= 10)) {
    THROW_INPUT_ERROR << "--rig-nudge-deg: must be in [0, 10], got " << rig_nudge_deg;
  }
  if (!(rig_nudge_m >= 0 && rig_nudge_m <= 0.1)) {
    THROW_INPUT_ERROR << "--rig-nudge-mm: must be in [0, 100], got " << rig_nudge_m * 1e3;
  }
  try {
    lq_noise.Check();
  } catch (const InputError& e) {
    THROW_INPUT_ERROR << "--lq-noise: " << e.what();
  }
}

SceneOptions SceneSettings(const std::string& scene, const std::string& preset, double seconds,
                           double turn_arc_deg) {
  SceneOptions options;
  if (IsTiny(preset)) options.texture_size = 256;
  options.turnaround_s = std::min(options.turnaround_s, 0.4 * seconds);
  if (scene == "gaps") {
    options.stance = SceneOptions::Stance::kClose;
    options.back_wall_m = 4.2;
    options.chair = true;
  } else if (IsChairTurn(scene)) {
    if (!(turn_arc_deg >= 10.0 && turn_arc_deg <= 360.0)) {
      THROW_INPUT_ERROR << "--turn-arc-deg: must be in [10, 360] degrees, got " << turn_arc_deg;
    }
    options.chair_turn_arc_deg = turn_arc_deg;
    options.turn_start_s = 0.0;
    options.turn_end_s = std::max(seconds, 1e-3);
  } else if (scene != "default") {
    THROW_INPUT_ERROR << "--scene: unknown scene '" << scene
                      << "' (use default, gaps or chair-turn)";
  }
  return options;
}

RigCameras PresetCameras(const std::string& preset) {
  RigCameras cameras;
  // LQ: iPhone X TrueDepth at its 640x480 streaming resolution, depth registered to colour.
  cameras.lq = PinholeCamera::FromIntrinsics(640, 480, 593.7, 593.7, 319.5, 239.5);
  cameras.lq.distortion = {0.012, -0.025, 0.0, 0.0, 0.0};
  // HQ: Kinect v2, typical factory intrinsics of the 512x424 ToF camera and the 1920x1080
  // colour camera, colour about 5.2 cm to the side of the depth camera.
  cameras.hq_depth = PinholeCamera::FromIntrinsics(512, 424, 365.5, 365.5, 254.9, 205.4);
  cameras.hq_depth.distortion = {0.0905, -0.2707, 0.0, 0.0, 0.0957};
  cameras.hq_color = PinholeCamera::FromIntrinsics(1920, 1080, 1063.9, 1063.9, 946.7, 537.5);
  cameras.hq_color.distortion = {0.040, -0.045, 0.0, 0.0, 0.0};
  cameras.hq_color_from_depth = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.004, Eigen::Vector3d(0.2, 1.0, 0.1).normalized())),
      Eigen::Vector3d(0.0521, 0.0004, 0.0012));
  if (IsTiny(preset)) {
    cameras.lq = cameras.lq.Rescaled(80, 60);
    cameras.hq_depth = cameras.hq_depth.Rescaled(64, 53);
    cameras.hq_color = cameras.hq_color.Rescaled(160, 90);
  }
  return cameras;
}

SimulateResult Simulate(const fs::path& out, const SimulateOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const double seconds = options.seconds > 0
                             ? options.seconds
                             : (IsTiny(options.preset) || IsChairTurn(options.scene) ? 4.0 : 30.0);
  const RigCameras cameras = PresetCameras(options.preset);
  const SceneOptions scene_options =
      SceneSettings(options.scene, options.preset, seconds, options.turn_arc_deg);

  StagedDirectory staged(out, options.force);
  std::vector<SequencePlan> plans;
  size_t total_frames = 0;
  for (int k = 0; k < options.sequences; ++k) {
    plans.push_back(PlanSequence(options, k, seconds, cameras));
    total_frames += plans.back().lq_frames.size() + plans.back().hq_frames.size();
  }
  ProgressBar progress("simulate", total_frames, "frames");
  SimulateResult result;
  for (const SequencePlan& plan : plans) {
    SimulatedSequence sequence;
    SimulateSequence(options, plan, cameras, scene_options, staged.path() / plan.name, &progress,
                     &sequence);
    sequence.folder = out / plan.name;
    result.frames_written += sequence.lq_frames + sequence.hq_frames;
    result.sequences.push_back(sequence);
  }
  progress.Finish();

  Json listing = Json::array();
  for (const auto& s : result.sequences) {
    listing.push_back({{"name", s.name},
                       {"lq", s.name + "/lq"},
                       {"hq", s.name + "/hq"},
                       {"truth", s.name + "/truth.json"},
                       {"lq_frames", s.lq_frames},
                       {"hq_frames", s.hq_frames}});
  }
  const Json summary = {{"format", "pairdepth-simulation"},
                        {"version", 1},
                        {"preset", options.preset},
                        {"scene", options.scene},
                        {"seed", options.seed},
                        {"seconds", seconds},
                        {"sequences", listing}};
  WriteJsonFile(staged.path() / "simulation.json", summary, false);
  staged.Commit();
  result.elapsed_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

SimulationTruth ReadSimulationTruth(const fs::path& sequence_folder) {
  const fs::path path = sequence_folder / "truth.json";
  const Json json = ReadJsonFile(path);
  const JsonField root(path.string(), &json);
  if (root["format"].String() != kTruthFormat) root["format"].Fail("not a simulation truth file");
  SimulationTruth truth;
  truth.folder = sequence_folder;
  truth.time_offset_s = root["time_offset_s"].FiniteDouble();
  truth.lq_from_hq = ParseRigid3dJson(root["lq_from_hq"]);
  truth.world_from_lq = ParseRigid3dJson(root["world_from_lq"]);
  truth.truth_depth_unit_m = root["truth_depth_unit_m"].PositiveDouble();
  truth.lq_frames = ClockFramesFromJson(root["lq"]["frames"]);
  truth.hq_frames = ClockFramesFromJson(root["hq"]["frames"]);
  truth.lq_jitter_s = root["lq"]["jitter_s"].FiniteDouble();
  truth.hq_jitter_s = root["hq"]["jitter_s"].FiniteDouble();
  return truth;
}

cv::Mat SimulationTruth::ReadCleanDepth(size_t i) const {
  return ReadDepthMeters(folder / "truth" / "depth" / (FrameFileStem(i) + ".png"),
                         truth_depth_unit_m);
}

cv::Mat SimulationTruth::ReadMask(size_t i) const {
  const fs::path path = folder / "truth" / "mask" / (FrameFileStem(i) + ".png");
  cv::Mat color = ReadColorImage(path);
  cv::Mat gray;
  cv::cvtColor(color, gray, cv::COLOR_BGR2GRAY);
  return gray;
}

std::string SimulatedSequenceName(int k) {
  const std::string digits = std::to_string(k);
  return "seq" + std::string(3 - std::min<size_t>(3, digits.size()), '0') + digits;
}

}  // namespace pairdepth
