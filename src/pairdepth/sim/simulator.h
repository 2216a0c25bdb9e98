#pragma once
// `pairdepth simulate`: synthetic LQ/HQ recording pairs with known truth — the built-in
// default data of every later stage and their test oracle.
//
// For each sequence, OUT/<seq>/ holds
//   lq/          a native recording of the LQ sensor (TrueDepth-like, registered 640x480)
//   hq/          a native recording of the HQ sensor (Kinect v2-like: 512x424 depth,
//                1920x1080 colour, its own color_from_depth)
//   truth.json   the true clock offset Δ (t_lq = t_hq + Δ), the true lq_from_hq, each
//                frame's true capture time, the scene and noise parameters
//   truth/depth/ the clean depth of every LQ frame in the LQ view (PNG16, truth_depth_unit_m)
//   truth/mask/  the figure's mask in the LQ view (PNG8, 255 = figure)
//   truth/surface.ply, truth/subject_poses.txt  chair-turn takes only: the figure's true
//                surface at LQ frame 0 in LQ camera coordinates, and per LQ frame the LQ
//                camera's pose relative to the rigidly turning subject (TUM trajectory)
//   preview.png  with --preview: LQ colour | LQ depth | clean LQ depth | HQ colour | HQ depth
// and OUT/simulation.json lists the sequences. lq/ and hq/ are exactly what a real
// capture converted with `pairdepth convert` looks like; consumers of recordings never
// read truth.

#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/rigid3d.h"
#include "pairdepth/sim/clock.h"
#include "pairdepth/sim/noise.h"
#include "pairdepth/sim/scene.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

struct SimulateOptions {
  std::string preset = "default";  // "default" (real resolutions) or "tiny" (~80x60)
  // The world (SceneSettings): "default", or "gaps": the person stands with the legs
  // together and the arms against the torso, an office chair with a slatted back stands
  // beside the person's area, and the far wall is about 4.2 m away (inside the HQ's range,
  // beyond the LQ's) -- the narrow gaps and silhouettes the HQ sees background through;
  // or "chair-turn": the person sits on a swivel chair 1.35-1.55 m in front of the LQ
  // camera and turns rigidly with it through turn_arc_deg, centred on facing the camera,
  // over the LQ recording (section 6 of the paper; docs/simulator.md#the-chair-turn-take).
  std::string scene = "default";
  double turn_arc_deg = 90.0;  // chair-turn: the arc, degrees in [10, 360]
  uint64_t seed = 1;           // everything is determined by the seed
  int sequences = 1;           // takes, each with its own person, room, rig and clocks
  double seconds = 0.0;        // length of each take; 0 = the preset's (30 s / 4 s; chair-turn 4 s)
  // Clock offset Δ: "random" draws it uniformly in [-max_offset_s, max_offset_s] per
  // sequence; a number (seconds) fixes it for every sequence, any magnitude.
  std::string time_offset = "random";
  double max_offset_s = 0.06;
  double lq_fps = 30.0;        // nominal rates; each take perturbs them by up to 0.5%
  double hq_fps = 30.0;        // and keeps them unequal
  double jitter_min_ms = 1.0;  // timestamp jitter per take, drawn in [min, max]
  double jitter_max_ms = 3.0;
  double drop_probability = 0.01;  // share of frames each sensor drops
  // The rig: "random" (each take its own, drawn from its seed) or "shared" (one rig, drawn
  // from the seed, for every take: one rig over many takes), moved per take by a random
  // rotation of up to rig_nudge_deg and a translation of up to rig_nudge_m.
  std::string rig = "random";
  double rig_nudge_deg = 0.0;
  double rig_nudge_m = 0.0;
  // Each take is one still capture: one LQ and one HQ frame of the same instant (no
  // jitter, nothing dropped), somewhere in the take's motion.
  bool still = false;
  bool preview = false;  // write preview.png per sequence
  bool force = false;    // replace an existing output folder
  // The LQ depth sensor's noise model (--lq-noise); its pixel sizes (lowfreq_cell_px,
  // shadow_band_px) are in pixels of a 640-wide image and scale with the preset.
  LqDepthNoiseOptions lq_noise;
  void Check() const;  // InputError naming the bad field
};

// --lq-noise: an inline JSON object ('{"lowfreq_temporal_share": 1}') or a JSON file with
// such an object, or a simulated take's truth.json (its LQ noise is used); "" = the defaults.
LqDepthNoiseOptions LoadLqNoise(const std::string& file_or_inline);

// The scene options of a --scene name (InputError when unknown) for a preset's take; a
// chair-turn's arc is turn_arc_deg and its window the whole take (the simulator narrows it
// to the LQ recording).
SceneOptions SceneSettings(const std::string& scene, const std::string& preset, double seconds,
                           double turn_arc_deg = 90.0);

// The cameras of a preset.
struct RigCameras {
  PinholeCamera lq;        // LQ depth and colour (registered)
  PinholeCamera hq_depth;  // HQ depth camera
  PinholeCamera hq_color;  // HQ colour camera
  Rigid3d hq_color_from_depth;
};
RigCameras PresetCameras(const std::string& preset);

struct SimulatedSequence {
  std::string name;              // "seq000", ...
  std::filesystem::path folder;  // OUT/<name>
  double time_offset_s = 0.0;
  Rigid3d lq_from_hq;
  size_t lq_frames = 0;
  size_t hq_frames = 0;
};

struct SimulateResult {
  std::vector<SimulatedSequence> sequences;
  double elapsed_s = 0.0;
  size_t frames_written = 0;  // LQ + HQ frames
};

// Writes the whole output folder (staged: nothing appears under `out` until it is
// complete). Shows progress.
SimulateResult Simulate(const std::filesystem::path& out, const SimulateOptions& options);

// The folder name of take k under the output folder: seq000, seq001, … (at least 3 digits).
std::string SimulatedSequenceName(int k);

// truth.json, read back (for tests and evaluation programs; never for the pipeline).
struct SimulationTruth {
  std::filesystem::path folder;  // the sequence folder
  double time_offset_s = 0.0;
  Rigid3d lq_from_hq;
  Rigid3d world_from_lq;
  std::vector<ClockFrame> lq_frames;  // one per LQ recording frame, same order
  std::vector<ClockFrame> hq_frames;
  double truth_depth_unit_m = 0.0;
  double lq_jitter_s = 0.0, hq_jitter_s = 0.0;
  // The clean depth (CV_32FC1 metres) and figure mask (CV_8UC1) of LQ frame i.
  cv::Mat ReadCleanDepth(size_t i) const;
  cv::Mat ReadMask(size_t i) const;
};
SimulationTruth ReadSimulationTruth(const std::filesystem::path& sequence_folder);

}  // namespace pairdepth
