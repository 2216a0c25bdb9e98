#include "pairdepth/pipeline/demo.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "pairdepth/util/check.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

TEST(DemoPlan, PresetsAndOverrides) {
  DemoOptions options;
  const DemoPlan full = MakeDemoPlan(options);
  EXPECT_EQ(full.simulate.sequences, 10);  // more people to learn from than six takes gave
  EXPECT_DOUBLE_EQ(full.simulate.seconds, 6.0);
  EXPECT_EQ(full.simulate.preset, "default");
  EXPECT_EQ(full.dataset.mask_source, MaskSource::kFolder);
  EXPECT_EQ(full.dataset.ground_truth.warp.method, WarpMethod::kMesh);  // the denser target
  // Steps, not a time: the same options give the same model however loaded the machine is.
  EXPECT_EQ(full.train.time_limit_s, 0.0);
  EXPECT_EQ(full.train.steps, 2400);
  EXPECT_EQ(full.train.lr_schedule, "cosine");  // warmed up: the plateau rule stalled seed 3
  EXPECT_EQ(full.train.warmup_steps, 266);
  EXPECT_EQ(full.train.val_frames, 16);  // the validation picks the kept model
  EXPECT_FALSE(full.ToJson()["train"].contains("time_limit_s"));
  EXPECT_FALSE(full.temporal);
  EXPECT_FALSE(full.ToJson().contains("temporal"));
  // 48 test samples as 6 runs of 8 over the take (one stretch of the take decided the
  // verdict before), the filters on the scored region.
  EXPECT_EQ(full.eval_frames, 48);
  EXPECT_FALSE(full.train.flip);  // the simulated sensor's errors are one-sided
  EXPECT_EQ(full.ToJson()["train"]["flip"], false);
  EXPECT_EQ(full.eval_run_frames, 8);
  EXPECT_EQ(full.filter_region_radii, 2);
  EXPECT_EQ(full.rgf_max_iterations, 8);  // converged there on the simulated takes
  EXPECT_EQ(full.ToJson()["eval"]["rgf_max_iterations"], 8);
  EXPECT_EQ(full.ToJson()["eval"]["run_frames"], 8);
  // The estimates add up to the "about 15 minutes" the docs promise (measured 13.3 without
  // the reconstruction, which adds about 45 s).
  double total = 0;
  for (const auto& [stage, seconds] : full.estimate_s) total += seconds;
  EXPECT_EQ(full.estimate_s.size(), 7u);
  EXPECT_GT(total, 10 * 60.0);
  EXPECT_LT(total, 15 * 60.0);

  options.preset = "tiny";
  const DemoPlan tiny = MakeDemoPlan(options);
  EXPECT_EQ(tiny.simulate.sequences, 3);       // the fewest that give P1, P2 and Ptest
  EXPECT_EQ(tiny.simulate.preset, "default");  // the simulator's tiny preset cannot align
  EXPECT_EQ(tiny.train.time_limit_s, 0.0);     // steps, not time: the same result under load
  EXPECT_EQ(tiny.train.steps, 160);
  total = 0;
  for (const auto& [stage, seconds] : tiny.estimate_s) total += seconds;
  EXPECT_LT(total, 3.5 * 60.0);

  options.sequences = 4;
  options.seconds = 3;
  options.train_minutes = 2;
  options.width = 12;
  options.eval_frames = 9;
  const DemoPlan custom = MakeDemoPlan(options);
  EXPECT_EQ(custom.simulate.sequences, 4);
  EXPECT_DOUBLE_EQ(custom.simulate.seconds, 3.0);
  EXPECT_DOUBLE_EQ(custom.train.time_limit_s, 120.0);
  EXPECT_EQ(custom.train.lr_schedule, "plateau");  // a time limit: no known length to anneal over
  EXPECT_DOUBLE_EQ(custom.ToJson()["train"]["time_limit_s"].get<double>(), 120.0);
  EXPECT_EQ(custom.train.architecture.width, 12);
  EXPECT_EQ(custom.eval_frames, 9);
  // Different settings, different plans (a folder of one is not resumed with the other).
  EXPECT_NE(custom.ToJson(), tiny.ToJson());
  EXPECT_EQ(MakeDemoPlan(options).ToJson(), custom.ToJson());

  // --train-steps; --temporal: the stack, its UNets trained as the demo's, L by steps too,
  // and a longer estimate.
  DemoOptions steps;
  steps.train_steps = 900;
  const DemoPlan single = MakeDemoPlan(steps);
  EXPECT_EQ(single.train.steps, 900);
  double single_total = 0;
  for (const auto& [stage, seconds] : single.estimate_s) single_total += seconds;
  steps.temporal = true;
  const DemoPlan stack = MakeDemoPlan(steps);
  EXPECT_TRUE(stack.temporal);
  EXPECT_EQ(stack.stack.unet.steps, 900);
  EXPECT_EQ(stack.stack.temporal.steps, 1000);
  EXPECT_EQ(stack.stack.finetune_steps, 300);
  EXPECT_EQ(stack.stack.temporal.time_limit_s, 0.0);
  EXPECT_EQ(stack.stack.temporal.seed, 1u);
  EXPECT_TRUE(stack.ToJson().contains("temporal"));
  EXPECT_EQ(stack.ToJson()["temporal"]["L"]["steps"], 1000);
  double stack_total = 0;
  for (const auto& [stage, seconds] : stack.estimate_s) stack_total += seconds;
  // Three UNets instead of one, and L.
  EXPECT_GT(stack_total, single_total + 2 * 0.2 * 900);

  // --lq-noise: into the simulation and the plan; the default noise leaves the plan as it
  // was before the option existed (older demo folders resume).
  EXPECT_FALSE(full.ToJson()["simulate"].contains("lq_noise"));
  options.lq_noise = R"({"lowfreq_temporal_share": 1.0, "lowfreq_ratio": 1.2})";
  const DemoPlan noisy = MakeDemoPlan(options);
  EXPECT_EQ(noisy.simulate.lq_noise.lowfreq_temporal_share, 1.0);
  EXPECT_EQ(noisy.simulate.lq_noise.lowfreq_ratio, 1.2);
  EXPECT_EQ(noisy.ToJson()["simulate"]["lq_noise"]["lowfreq_ratio"], 1.2);
  EXPECT_NE(noisy.ToJson(), custom.ToJson());
}

TEST(DemoPlan, BadOptionsNameTheFlag) {
  auto message = [](const DemoOptions& o) {
    try {
      MakeDemoPlan(o);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  DemoOptions o;
  o.preset = "huge";
  EXPECT_NE(message(o).find("--preset: unknown preset 'huge'"), std::string::npos) << message(o);
  o = DemoOptions();
  o.sequences = 2;
  EXPECT_NE(message(o).find("--sequences: need at least 3"), std::string::npos) << message(o);
  o = DemoOptions();
  o.lq_noise = R"({"white": 1})";
  EXPECT_NE(message(o).find("--lq-noise: unknown LQ noise parameter \"white\""), std::string::npos)
      << message(o);
  o = DemoOptions();
  o.seconds = -1;
  EXPECT_NE(message(o).find("--seconds"), std::string::npos) << message(o);
  o = DemoOptions();
  o.train_minutes = std::nan("");
  EXPECT_NE(message(o).find("--train-minutes"), std::string::npos) << message(o);
  o = DemoOptions();
  o.train_steps = -5;
  EXPECT_NE(message(o).find("--train-steps"), std::string::npos) << message(o);
  o.train_steps = 100;
  o.train_minutes = 2;
  EXPECT_NE(message(o).find("give one"), std::string::npos) << message(o);
}

// Two runs in different folders, with different timings, give the same digests; a changed
// result changes its stage's digest and no other.
TEST(StageDigests, CompareResultsNotTimingsOrFolders) {
  ScopedTempDir dir;
  auto make = [&](const std::string& name, double time_offset_s, double seconds,
                  bool stack = false) {
    const fs::path root = dir.path() / name;
    fs::create_directories(root / "sim" / "seq000" / "lq");
    fs::create_directories(root / "dataset");
    fs::create_directories(root / "model");
    fs::create_directories(root / "denoised" / "seq000");
    fs::create_directories(root / "report");
    std::ofstream(root / "sim" / "seq000" / "lq" / "depth.png") << "depth";
    WriteJsonFile(root / "sim" / "seq000" / "alignment.json",
                  Json{{"time_offset_s", time_offset_s},
                       {"timing_s", {{"total", seconds}}},
                       {"cpu_timing_s", {{"total", 2 * seconds}}},
                       {"recordings", {{"lq", {{"path", (root / "sim/seq000/lq").string()}}}}}},
                  false);
    Json manifest{{"pairs", {{{"lq", (root / "sim/seq000/lq").string()}}}},
                  {"samples", {{{"lq_depth", "seq000/lq_depth/000000.png"}}}}};
    if (stack) {
      // What the stack's predict stage adds to the dataset.
      manifest["first_level"] = {{"models", Json::object()}};
      manifest["samples"][0]["first_level_depth"] = "seq000/first_level/000000.png";
      manifest["samples"][0]["first_level_model"] = "U1";
      fs::create_directories(root / "dataset" / "seq000" / "first_level");
      std::ofstream(root / "dataset" / "seq000" / "first_level" / "000000.png") << "prediction";
    }
    // The manifest records absolute paths; the demo folder may be given relative.
    manifest["sequences"] = {{{"lq", fs::absolute(root / "sim/seq000/lq").string()}}};
    WriteJsonFile(root / "dataset" / "manifest.json", manifest, false);
    WriteJsonFile(root / "dataset" / "build.json", Json{{"seconds", seconds}}, false);
    std::ofstream(root / "model" / "weights.pt") << "weights";
    std::ofstream(root / "report" / "per_frame.csv") << "frame,rmse\n0,1\n";
    return StageDigests(root / "sim", root / "dataset", root / "model", root / "denoised",
                        root / "report");
  };
  const auto a = make("a", 0.021, 4.2);
  const auto b = make("somewhere-else", 0.021, 5.7);
  ASSERT_EQ(a.size(), 6u);
  EXPECT_EQ(a, b);
  // A stack's first-level predictions in the dataset are not the dataset's.
  EXPECT_EQ(make("stack", 0.021, 4.2, true), a);
  const auto c = make("c", 0.022, 4.2);
  for (size_t k = 0; k < a.size(); ++k) {
    if (a[k].first == "align") {
      EXPECT_NE(a[k].second, c[k].second);
    } else {
      EXPECT_EQ(a[k].second, c[k].second) << a[k].first;
    }
  }
}

std::string RunMessage(const fs::path& out, const DemoOptions& options) {
  try {
    RunDemo(out, options);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

// A folder the user made is never emptied, not even with --force; a demo folder of other
// settings is not resumed. Both are refused before any work (nothing is written).
TEST(RunDemo, RefusesFoldersItDidNotMakeOrMadeWithOtherSettings) {
  ScopedTempDir dir;
  const fs::path mine = dir.path() / "mine";
  fs::create_directories(mine);
  std::ofstream(mine / "thesis.tex") << "precious";
  DemoOptions options;
  options.preset = "tiny";
  for (const bool force : {false, true}) {
    options.force = force;
    const std::string m = RunMessage(mine, options);
    EXPECT_NE(m.find("is not a demo folder"), std::string::npos) << m;
    EXPECT_TRUE(fs::exists(mine / "thesis.tex"));
    EXPECT_FALSE(fs::exists(mine / "demo-plan.json"));
  }

  const fs::path other = dir.path() / "other";
  fs::create_directories(other);
  DemoOptions before;
  before.preset = "tiny";
  before.seed = 7;
  WriteJsonFile(other / "demo-plan.json", MakeDemoPlan(before).ToJson(), false);
  options.force = false;
  const std::string m = RunMessage(other, options);
  EXPECT_NE(m.find("holds a demo run with other settings"), std::string::npos) << m;
  EXPECT_NE(m.find("--force"), std::string::npos) << m;
  EXPECT_FALSE(fs::exists(other / "sim"));

  const fs::path file = dir.path() / "file";
  std::ofstream(file) << "x";
  EXPECT_NE(RunMessage(file, options).find("is not a folder"), std::string::npos);
}

}  // namespace
}  // namespace pairdepth
