// pairdepth simulate --out DIR: synthetic LQ/HQ pairs with known truth.

#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/files.h"

namespace pairdepth {
namespace {

class SimulateCommand : public Command {
 public:
  std::string Name() const override { return "simulate"; }
  std::string Description() const override {
    return "Make synthetic LQ/HQ recording pairs (a moving person in a textured room) with "
           "known clock offset, rig extrinsic and clean depth";
  }
  void Register(CLI::App* app) override {
    app->add_option("--out", out_, "Output folder (must not exist unless --force)")->required();
    app->add_flag("--force", options_.force, "Replace the output folder if it exists");
    OptionsBinder& binder = NewBinder(app);
    binder.Add("preset", &options_.preset, "default (real sensor resolutions) or tiny (~80x60)");
    binder.Add("scene", &options_.scene,
               "default, or gaps: legs together, arms against the torso, a slatted chair and "
               "the far wall at ~4.2 m (inside the HQ's range, beyond the LQ's); or chair-turn: "
               "the person sits on a swivel chair ~1.45 m away and turns rigidly through "
               "--turn-arc-deg (true surface and subject poses in truth/)");
    binder.Add("turn-arc-deg", &options_.turn_arc_deg,
               "chair-turn: the arc of the turn, degrees in [10, 360], centred on facing the "
               "camera");
    binder.Add("seed", &options_.seed, "Random seed; the same seed gives the same output");
    binder.Add("sequences", &options_.sequences, "Number of takes (people, rooms, rigs)");
    binder.Add("seconds", &options_.seconds,
               "Length of each take; 0 = the preset's (30 / 4; chair-turn 4)");
    binder.Add("time-offset", &options_.time_offset,
               "Clock offset Δ in seconds (t_lq = t_hq + Δ), or random in ±max-offset");
    binder.Add("max-offset", &options_.max_offset_s, "Range of a random Δ, seconds");
    binder.Add("lq-fps", &options_.lq_fps, "Nominal LQ frame rate");
    binder.Add("hq-fps", &options_.hq_fps, "Nominal HQ frame rate");
    binder.Add("jitter-min-ms", &options_.jitter_min_ms, "Smallest timestamp jitter of a take");
    binder.Add("jitter-max-ms", &options_.jitter_max_ms, "Largest timestamp jitter of a take");
    binder.Add("drop-probability", &options_.drop_probability, "Share of frames dropped");
    binder.Add("rig", &options_.rig,
               "random (each take its own rig) or shared (one rig for every take)");
    binder.Add("rig-nudge-deg", &options_.rig_nudge_deg,
               "Move each take's rig by a random rotation of up to this many degrees");
    binder.Add("rig-nudge-mm", &rig_nudge_mm_,
               "... and a random translation of up to this many millimetres");
    binder.Add("still", &options_.still,
               "Each take is one still capture: one LQ and one HQ frame of the same instant");
    binder.Add("lq-noise", &lq_noise_,
               "LQ depth noise model: JSON object or file overriding its parameters, or a "
               "take's truth.json (docs/simulator.md#the-lq-noise-model)");
    binder.Add("preview", &options_.preview,
               "Write <seq>/preview.png: LQ colour, LQ depth, clean depth, HQ colour, HQ depth");
  }
  int Run() override {
    options_.lq_noise = LoadLqNoise(lq_noise_);
    options_.rig_nudge_m = rig_nudge_mm_ * 1e-3;
    CheckOutputPathFree(out_, options_.force);
    const SimulateResult result = Simulate(out_, options_);
    for (const SimulatedSequence& s : result.sequences) {
      Print("%s: %zu LQ + %zu HQ frames, Δ = %+.3f ms, baseline %.1f cm\n", s.name.c_str(),
            s.lq_frames, s.hq_frames, s.time_offset_s * 1e3,
            s.lq_from_hq.translation.norm() * 100.0);
    }
    Print("wrote %s: %zu frames in %.1f s (%.1f frames/s)\n", out_.c_str(), result.frames_written,
          result.elapsed_s, result.frames_written / std::max(1e-9, result.elapsed_s));
    return 0;
  }

 private:
  std::string out_, lq_noise_;
  double rig_nudge_mm_ = 0.0;
  SimulateOptions options_;
};

}  // namespace

std::unique_ptr<Command> MakeSimulateCommand() { return std::make_unique<SimulateCommand>(); }

}  // namespace pairdepth
