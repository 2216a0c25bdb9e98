// pairdepth demo [--out DIR] [--preset tiny]: the whole pipeline on simulated pairs, end to
// end (pipeline/demo.h), ending with the evaluation table and the report's path.

#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/pipeline/demo.h"

namespace pairdepth {
namespace {

class DemoCommand : public Command {
 public:
  std::string Name() const override { return "demo"; }
  std::string Description() const override {
    return "Run the whole pipeline on simulated LQ/HQ pairs: simulate → align → build-dataset "
           "→ train → denoise → eval → reconstruct, then print the tables and the report's path "
           "(about 15 min on a 2-core CPU; --preset tiny: about 3.5 min; --temporal adds the "
           "two-level model). Rerun to resume after a stop";
  }
  void Register(CLI::App* app) override {
    app->add_option("--out", out_, "Demo folder (created; a rerun of the same demo resumes it)")
        ->capture_default_str();
    app->add_flag("--force", options_.force, "Start over in an existing demo folder");
    OptionsBinder& b = NewBinder(app);
    b.Add("preset", &options_.preset,
          "default (10 takes of 6 s, ~15 min) or tiny (3 takes of 4 s, ~3.5 min)");
    b.Add("seed", &options_.seed, "Seed of the simulation, the folds and the training");
    b.Add("sequences", &options_.sequences, "Simulated takes (>= 3); 0 = the preset's");
    b.Add("seconds", &options_.seconds, "Length of each take, s; 0 = the preset's");
    b.Add("train-steps", &options_.train_steps,
          "UNet training steps (each UNet's, with --temporal); 0 = the preset's (2400; tiny "
          "160)");
    b.Add("train-minutes", &options_.train_minutes,
          "Train for this time instead of a number of steps (the model then depends on the "
          "machine's speed: not reproducible); 0 = by steps");
    app->add_flag("--temporal", options_.temporal,
                  "Train the paper's whole two-level model (U1, U2, U, out-of-fold predictions, "
                  "the temporal L) and evaluate the stack U → L beside the UNet (about 40 min "
                  "on a 2-core CPU; tiny: about 5 min)");
    b.Add("width", &options_.width, "UNet width; 0 = the preset's (8)");
    b.Add("eval-frames", &options_.eval_frames, "Test samples evaluated; 0 = the preset's");
    b.Add("lq-noise", &options_.lq_noise,
          "Simulated LQ depth noise: JSON object or file overriding the model's parameters "
          "(pairdepth simulate --lq-noise)");
  }
  int Run() override {
    const DemoResult r = RunDemo(out_, options_);
    Print("\n%s", r.tables.c_str());
    Print("UNet vs raw LQ depth: %.3f × the RMSE (%s)\n", r.unet_to_raw,
          r.unet_to_raw < 1.0 ? "better" : "NOT better");
    for (size_t k = 0; k < r.unet_to_filter.size(); ++k) {
      const auto& [name, ratio] = r.unet_to_filter[k];
      const double same =
          k < r.unet_to_filter_same_pixels.size() ? r.unet_to_filter_same_pixels[k].second : 0.0;
      Print("UNet vs tuned %-3s: %.3f × its RMSE, %.3f × on the same pixels (%s)\n", name.c_str(),
            ratio, same, ratio < 1.0 && same < 1.0 ? "better" : "NOT better");
    }
    if (!r.flicker_mm.empty()) {
      Print("flicker on static pixels (mm):");
      for (const auto& [name, mm] : r.flicker_mm) Print(" %s %.2f", name.c_str(), mm);
      Print("\n");
    }
    if (r.temporal) {
      Print(
          "stack U → L vs the UNet: %.3f × its RMSE, %.3f × on the same pixels (%s); "
          "flicker %.2f mm against the UNet's %.2f mm\n",
          r.temporal_to_unet, r.temporal_to_unet_same_pixels,
          r.temporal_to_unet < 1.0 && r.temporal_to_unet_same_pixels < 1.0 ? "better"
                                                                           : "NOT better",
          r.temporal_flicker_mm, r.unet_flicker_mm);
    }
    for (const char* poses : {"true", "tracked"}) {
      std::string line;
      for (const ReconRow& row : r.recon) {
        if (row.poses != poses) continue;
        char cell[96];
        std::snprintf(cell, sizeof(cell), "%s %s %.2f mm%s", line.empty() ? "" : ",",
                      row.method.c_str(), 1e3 * row.to_truth.mean_m,
                      row.poses == "tracked" && !row.tracking_converged ? " (tracking lost)" : "");
        line += cell;
      }
      if (!line.empty()) {
        Print("chair-turn reconstruction, %s poses, mean distance to the true surface:%s\n", poses,
              line.c_str());
      }
    }
    Print("seed %llu; output digests (FNV-1a):", static_cast<unsigned long long>(r.seed));
    for (const auto& [stage, digest] : r.digests) {
      Print(" %s %s", stage.c_str(), digest.c_str());
    }
    Print("\n");
    Print("demo finished in %.1f min%s\nwrote %s\n", r.seconds / 60.0,
          r.resumed ? " (resumed)" : "",
          (std::filesystem::path(out_) / "report" / "report.html").c_str());
    return 0;
  }

 private:
  std::string out_ = "pairdepth-demo";
  DemoOptions options_;
};

}  // namespace

std::unique_ptr<Command> MakeDemoCommand() { return std::make_unique<DemoCommand>(); }

}  // namespace pairdepth
