// The temporal model's training: windows never span a sequence change or a dropped
// stretch, fine-tuning scores only pairs within 5 ms, and `TrainStack(all)` on a small
// simulated dataset makes a stack whose L belongs to its U, streams, learns from its
// windows, and is skipped on a second run.

#include "pairdepth/train/temporal_trainer.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/train/stages.h"
#include "pairdepth/train/test_dataset.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

std::vector<DatasetSample> Samples() {
  // seqA: 8 samples 1/15 s apart, a 0.5 s drop after the 5th; seqB: 4 samples.
  std::vector<DatasetSample> out;
  const double dt[] = {0.004, 0.012, -0.003, 0.008, 0.001, 0.010, -0.011, 0.002};
  for (int k = 0; k < 8; ++k) {
    DatasetSample s;
    s.sequence = "A";
    s.lq_frame = static_cast<size_t>(2 * k);
    s.lq_timestamp_s = k / 15.0 + (k >= 5 ? 0.5 : 0.0);
    s.dt_s = dt[k];
    out.push_back(s);
  }
  for (int k = 0; k < 4; ++k) {
    DatasetSample s;
    s.sequence = "B";
    s.lq_frame = static_cast<size_t>(2 * k);
    s.lq_timestamp_s = 10.0 + k / 15.0;
    s.dt_s = 0.009;  // none within 5 ms
    out.push_back(s);
  }
  return out;
}

std::vector<const DatasetSample*> Pointers(const std::vector<DatasetSample>& v) {
  std::vector<const DatasetSample*> out;
  for (const DatasetSample& s : v) out.push_back(&s);
  return out;
}

TEST(TemporalWindowsTest, WindowsStayInsideUnbrokenRunsOfOneSequence) {
  const std::vector<DatasetSample> samples = Samples();
  const auto p = Pointers(samples);
  EXPECT_NEAR(MedianSampleInterval(p), 1.0 / 15.0, 1e-9);
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<TemporalWindow> w = MakeTemporalWindows(p, 4, 2.5 / 15.0, inf);
  // A: run 0..4 gives windows ending at 3 and 4; run 5..7 is too short; B: one window.
  ASSERT_EQ(w.size(), 3u);
  EXPECT_EQ(w[0].samples, (std::vector<size_t>{0, 1, 2, 3}));
  EXPECT_EQ(w[1].samples, (std::vector<size_t>{1, 2, 3, 4}));
  EXPECT_EQ(w[2].samples, (std::vector<size_t>{8, 9, 10, 11}));
  for (const TemporalWindow& x : w) {
    EXPECT_EQ(x.scored, std::vector<bool>(4, true));
  }
  // With a gap limit above the drop, A is one run of 8: five windows; B still separate.
  EXPECT_EQ(MakeTemporalWindows(p, 4, 1.0, inf).size(), 6u);
  // Windows of 2 across the whole list: 4 + 2 + 3.
  EXPECT_EQ(MakeTemporalWindows(p, 2, 2.5 / 15.0, inf).size(), 9u);
}

TEST(TemporalWindowsTest, FineTuningScoresOnlyPairsWithinFiveMilliseconds) {
  const std::vector<DatasetSample> samples = Samples();
  const auto p = Pointers(samples);
  const std::vector<TemporalWindow> w = MakeTemporalWindows(p, 4, 2.5 / 15.0, 0.005);
  // B has no pair within 5 ms: its window is left out.
  ASSERT_EQ(w.size(), 2u);
  for (const TemporalWindow& x : w) {
    for (size_t k = 0; k < x.samples.size(); ++k) {
      EXPECT_EQ(x.scored[k], std::abs(samples[x.samples[k]].dt_s) <= 0.005)
          << "sample " << x.samples[k];
    }
  }
  EXPECT_EQ(w[0].scored, (std::vector<bool>{true, false, true, false}));
  EXPECT_EQ(w[1].scored, (std::vector<bool>{false, true, false, true}));
}

// Truncated back-propagation through time (--l-chain): a row goes on through the windows
// that follow its first without overlap, never across a drop or a sequence change, and
// starts again after `chain` windows.
TEST(TemporalStreamsTest, StreamsFollowTheirSequenceAndRestartAtBreaksAndAfterTheChain) {
  const std::vector<DatasetSample> samples = Samples();
  const auto p = Pointers(samples);
  const double inf = std::numeric_limits<double>::infinity();
  const double gap = 2.5 / 15.0;
  // Windows of 2: A 0..4 gives [0,1] [1,2] [2,3] [3,4]; A 5..7 [5,6] [6,7]; B [8,9] [9,10]
  // [10,11].
  const std::vector<TemporalWindow> w = MakeTemporalWindows(p, 2, gap, inf);
  ASSERT_EQ(w.size(), 9u);
  std::vector<uint64_t> picks;
  auto draw = [&picks](uint64_t n) {
    EXPECT_EQ(n, 9u);
    EXPECT_FALSE(picks.empty());
    const uint64_t k = picks.empty() ? 0 : picks.front();
    if (!picks.empty()) picks.erase(picks.begin());
    return k;
  };
  using V = std::vector<size_t>;
  {
    TemporalStreams streams(p, w, 1, 3, gap, inf);
    EXPECT_EQ(streams.window_length(), 2u);
    picks = {0, 4, 6, 1};
    const TemporalStreams::Step a = streams.Next(0, draw);  // drawn: [0,1]
    EXPECT_TRUE(a.restarted);
    EXPECT_EQ(a.window.samples, (V{0, 1}));
    const TemporalStreams::Step b = streams.Next(0, draw);  // goes on: [2,3]
    EXPECT_FALSE(b.restarted);
    EXPECT_EQ(b.window.samples, (V{2, 3}));
    EXPECT_EQ(b.window.scored, std::vector<bool>(2, true));
    // [4,5] would span the 0.5 s drop: a new stream, drawn [5,6].
    const TemporalStreams::Step c = streams.Next(0, draw);
    EXPECT_TRUE(c.restarted);
    EXPECT_EQ(c.window.samples, (V{5, 6}));
    // [7,8] would run from A into B: drawn [8,9], then on to [10,11], then the end.
    EXPECT_TRUE(streams.Next(0, draw).restarted);
    const TemporalStreams::Step e = streams.Next(0, draw);
    EXPECT_FALSE(e.restarted);
    EXPECT_EQ(e.window.samples, (V{10, 11}));
    const TemporalStreams::Step f = streams.Next(0, draw);
    EXPECT_TRUE(f.restarted);
    EXPECT_EQ(f.window.samples, (V{1, 2}));
    EXPECT_TRUE(picks.empty());
  }
  {
    // Windows of 1, chain 3, two rows: each row runs 3 windows, then draws again, and the
    // rows do not move each other on.
    const std::vector<TemporalWindow> w1 = MakeTemporalWindows(p, 1, gap, inf);
    ASSERT_EQ(w1.size(), 12u);
    TemporalStreams streams(p, w1, 2, 3, gap, inf);
    std::vector<uint64_t> order = {0, 8, 1};
    auto draw1 = [&order](uint64_t) {
      const uint64_t k = order.front();
      order.erase(order.begin());
      return k;
    };
    EXPECT_EQ(streams.Next(0, draw1).window.samples, (V{0}));
    EXPECT_EQ(streams.Next(1, draw1).window.samples, (V{8}));
    EXPECT_EQ(streams.Next(0, draw1).window.samples, (V{1}));
    EXPECT_EQ(streams.Next(0, draw1).window.samples, (V{2}));
    EXPECT_EQ(streams.Next(1, draw1).window.samples, (V{9}));
    const TemporalStreams::Step again = streams.Next(0, draw1);  // chain of 3 done
    EXPECT_TRUE(again.restarted);
    EXPECT_EQ(again.window.samples, (V{1}));
    EXPECT_TRUE(order.empty());
  }
  {
    // Fine-tuning: a continued window is scored pair by pair, and may have no scored step.
    const std::vector<TemporalWindow> fw = MakeTemporalWindows(p, 2, gap, 0.005);
    TemporalStreams streams(p, fw, 1, 4, gap, 0.005);
    // Drawn windows all have a scored step; the first of them is [0,1] (dt 4, 12 ms).
    picks.clear();
    auto first = [](uint64_t) { return uint64_t{0}; };
    const TemporalStreams::Step a = streams.Next(0, first);
    EXPECT_EQ(a.window.samples, (V{0, 1}));
    EXPECT_EQ(a.window.scored, (std::vector<bool>{true, false}));
    const TemporalStreams::Step b = streams.Next(0, first);  // [2,3]: dt -3, 8 ms
    EXPECT_FALSE(b.restarted);
    EXPECT_EQ(b.window.scored, (std::vector<bool>{true, false}));
  }
  // The same with chain 1: every window is drawn.
  TemporalStreams one(p, w, 1, 1, gap, inf);
  picks = {0, 0};
  EXPECT_TRUE(one.Next(0, draw).restarted);
  EXPECT_TRUE(one.Next(0, draw).restarted);
}

class TemporalStackTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    InitTestProcess();
    torch::set_num_threads(2);
    dir_ = new ScopedTempDir();
    BuildSimulatedTestDataset(dir_->path(), 3, 1.2, 5, 1);
  }
  static void TearDownTestSuite() { delete dir_; }
  static StackOptions Small() {
    StackOptions o;
    o.unet.architecture.width = 4;
    o.unet.architecture.levels = 2;
    o.unet.crop = 48;
    o.unet.batch = 4;
    o.unet.steps = 30;
    o.unet.steps_per_epoch = 10;
    o.unet.checkpoint_every = 10;
    o.unet.val_frames = 2;
    o.unet.learning_rate = 3e-3;
    o.temporal.architecture.width = 4;
    o.temporal.architecture.levels = 2;
    o.temporal.crop = 48;
    o.temporal.batch = 2;
    o.temporal.steps = 24;
    o.temporal.steps_per_epoch = 8;
    o.temporal.val_frames = 4;
    o.temporal.learning_rate = 2e-3;
    o.finetune_steps = 8;
    return o;
  }
  static fs::path Dataset() { return dir_->path() / "ds"; }
  static ScopedTempDir* dir_;
};
ScopedTempDir* TemporalStackTest::dir_ = nullptr;

TEST_F(TemporalStackTest, AllStagesMakeAStackThatStreamsAndRerunsSkipEverything) {
  const fs::path models = dir_->path() / "models";
  // Before the predictions exist, the temporal stage names what is missing.
  const std::string early =
      InputErrorMessage([&] { TrainStack(Dataset(), models, TrainStage::kTemporal, Small()); });
  EXPECT_NE(early.find("--stage predict"), std::string::npos) << early;

  const StackReport r = TrainStack(Dataset(), models, TrainStage::kAll, Small());
  EXPECT_EQ(r.first_level.trained.size(), 3u);
  EXPECT_GT(r.predict.predicted, 0u);
  ASSERT_TRUE(r.temporal_trained);
  ASSERT_TRUE(r.finetune_trained);
  EXPECT_EQ(r.temporal.steps, 24);
  EXPECT_GT(r.temporal.train_windows, 0u);
  EXPECT_GT(r.temporal.val_frames, 0u);
  EXPECT_GT(r.temporal.first_level_val_rmse_mm, 0.0);
  // The fine-tune scores only pairs within 5 ms: fewer windows, or (when the two simulated
  // clocks keep a phase with no pair that close) none, and L is L-pretrain as it was.
  const TemporalModelInfo pre = ReadTemporalModelInfo(models / "L-pretrain");
  const TemporalModelInfo fine = ReadTemporalModelInfo(models / "L");
  if (r.finetune.steps == 0) {
    EXPECT_EQ(fine.training["finetune_skipped"],
              "no training window has a pair within max_pair_gap_s");
    EXPECT_EQ(fine.weights_fnv1a64, pre.weights_fnv1a64);
  } else {
    EXPECT_EQ(r.finetune.steps, 8);
    EXPECT_LT(r.finetune.train_windows, r.temporal.train_windows);
    EXPECT_NE(fine.weights_fnv1a64, pre.weights_fnv1a64);
  }

  for (const char* m : {"U1", "U2", "U", "L-pretrain", "L"}) {
    EXPECT_TRUE(fs::exists(models / m / "model.json")) << m;
    EXPECT_TRUE(r.summary["members"].contains(m)) << m;
  }
  EXPECT_TRUE(fs::exists(models / "L" / "loss.png"));
  EXPECT_TRUE(fs::exists(models / "L" / "training_log.csv"));
  const ModelInfo u = ReadModelInfo(models / "U");
  const TemporalModelInfo l = ReadTemporalModelInfo(models / "L");
  EXPECT_EQ(l.training["stack"]["U_fnv1a64"], u.weights_fnv1a64);
  EXPECT_EQ(l.training["options"]["max_pair_gap_s"], 0.005);
  EXPECT_EQ(l.training["init_fnv1a64"],
            ReadTemporalModelInfo(models / "L-pretrain").weights_fnv1a64);
  EXPECT_TRUE(l.normalization == u.normalization);
  // L corrects the LQ depth it sees with U's depth correction (the same grid, bit for bit),
  // and the fine-tuned L keeps it.
  EXPECT_EQ(l.architecture.depth_correction_cols, 40);
  EXPECT_EQ(l.architecture.depth_correction_rows, 30);
  EXPECT_TRUE(torch::equal(LoadTemporalModel(models / "L").model->depth_correction(),
                           LoadModel(models / "U").model->depth_correction()));
  EXPECT_TRUE(torch::equal(LoadTemporalModel(models / "L-pretrain").model->depth_correction(),
                           LoadModel(models / "U").model->depth_correction()));
  // L was trained beside this U: the streaming denoiser takes the stack.
  TemporalDenoiser denoiser(models);
  EXPECT_NEAR(denoiser.reset_gap_s(), l.training["max_step_gap_s"].get<double>(), 1e-12);
  EXPECT_GT(denoiser.reset_gap_s(), 0.03);
  EXPECT_LT(denoiser.reset_gap_s(), 0.2);

  // A second run trains nothing and leaves every file as it was.
  const std::string l_json = ReadTextFile(models / "L" / "model.json");
  const std::string manifest = ReadTextFile(Dataset() / "manifest.json");
  const StackReport again = TrainStack(Dataset(), models, TrainStage::kAll, Small());
  EXPECT_TRUE(again.first_level.trained.empty());
  EXPECT_EQ(again.first_level.skipped.size(), 3u);
  EXPECT_EQ(again.predict.predicted, 0u);
  EXPECT_FALSE(again.temporal_trained);
  EXPECT_FALSE(again.finetune_trained);
  EXPECT_EQ(ReadTextFile(models / "L" / "model.json"), l_json);
  EXPECT_EQ(ReadTextFile(Dataset() / "manifest.json"), manifest);

  // Other options for L are refused without --force, and retrain with it.
  StackOptions other = Small();
  other.temporal.steps = 16;
  const std::string refused =
      InputErrorMessage([&] { TrainStack(Dataset(), models, TrainStage::kTemporal, other); });
  EXPECT_NE(refused.find("L-pretrain"), std::string::npos) << refused;
  EXPECT_NE(refused.find("--force"), std::string::npos) << refused;
  other.force = true;
  const StackReport forced = TrainStack(Dataset(), models, TrainStage::kTemporal, other);
  EXPECT_TRUE(forced.temporal_trained);
  EXPECT_EQ(forced.temporal.steps, 16);
}

TEST_F(TemporalStackTest, LLearnsFromItsWindows) {
  // On one small dataset, L's steps lower its validation error below the first level's:
  // the windows, the crops and the loss are wired to the network.
  // The same with streams of 3 windows carrying their state (--l-chain 3).
  const fs::path models = dir_->path() / "learn";
  StackOptions o = Small();
  // First-level members without the depth correction: 30 steps leave them near the
  // identity, and L's easiest lesson on these 1 s takes is the sensor's fixed offset. With
  // the correction the members start without it (first level 28.8 against 30.3 mm) and 90
  // steps of L only match them (29.07 mm): nothing left to learn quickly, not a broken L.
  o.unet.depth_correction_cell_px = 0;
  TrainStack(Dataset(), models, TrainStage::kUNets, o);
  o.force = true;  // the dataset holds the other test's stack's predictions
  TrainStack(Dataset(), models, TrainStage::kPredict, o);
  o.temporal.steps = 90;
  o.temporal.steps_per_epoch = 30;
  o.temporal.learning_rate = 3e-3;
  for (int chain : {1, 3}) {
    SCOPED_TRACE("chain " + std::to_string(chain));
    o.temporal.chain = chain;
    o.force = chain > 1;
    TrainStack(Dataset(), models, TrainStage::kTemporal, o);
    const std::string csv = ReadTextFile(models / "L-pretrain" / "training_log.csv");
    std::vector<double> l1;
    size_t pos = csv.find('\n') + 1;
    while (pos < csv.size()) {
      const size_t end = csv.find('\n', pos);
      const std::string line = csv.substr(pos, end - pos);
      const size_t a = line.find(',');
      const size_t b = line.find(',', a + 1);
      const size_t c = line.find(',', b + 1);
      l1.push_back(std::stod(line.substr(b + 1, c - b - 1)));
      pos = end + 1;
    }
    ASSERT_EQ(l1.size(), 3u) << csv;
    for (double v : l1) EXPECT_TRUE(std::isfinite(v) && v > 0.0) << csv;
    // The best validation beats the out-of-fold first level L started from (the identity)
    // by at least 1 %: over seeds 0-3 and both chains it went from 30.28 mm to 29.62-29.71
    // (1.9-2.2 %). The epochs' training L1 is no test: on two rows of crops it moves by up
    // to 25 % between epochs with what the crops hold, up or down, seed to seed.
    const TemporalModelInfo l = ReadTemporalModelInfo(models / "L-pretrain");
    EXPECT_LT(l.metrics["val_rmse_mm"].get<double>(),
              0.99 * l.metrics["first_level_val_rmse_mm"].get<double>());
    // Chain 1 is written as before the option existed (old stacks still resume).
    EXPECT_EQ(l.training["options"].contains("chain"), chain > 1);
    if (chain > 1) {
      EXPECT_EQ(l.training["options"]["chain"], chain);
    }
  }
}

}  // namespace
}  // namespace pairdepth
