// Data-parallel training on loopback (127.0.0.1 only): two ranks, each this test binary
// spawned again as a child, give the weights one process gets with the same global batch and
// seed; their checkpoints resume in two processes and in one to the same weights; a rank
// that dies makes the other fail with one clear message within the timeout.

#include "pairdepth/train/distributed.h"

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <vector>

#include "pairdepth/nn/model_io.h"
#include "pairdepth/train/stages.h"
#include "pairdepth/train/test_dataset.h"
#include "pairdepth/train/trainer.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/subprocess.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

// The run every test trains: a small UNet without BatchNorm (with it each rank normalises
// by its own slice of the batch, as PyTorch's DDP does, and the runs differ by design).
TrainOptions Small() {
  TrainOptions o;
  o.architecture.width = 4;
  o.architecture.levels = 2;
  o.architecture.batch_norm = false;
  o.crop = 48;
  o.batch = 4;
  o.steps = 8;
  o.steps_per_epoch = 4;
  o.checkpoint_every = 2;
  o.val_frames = 5;  // odd: the ranks validate different numbers of frames
  o.learning_rate = 3e-3;
  return o;
}

std::string Env(const char* name, const std::string& fallback = "") {
  const char* v = std::getenv(name);
  return v == nullptr ? fallback : v;
}

// A child: one rank of the run the parent describes in PAIRDEPTH_TEST_* variables.
TEST(DistributedRank, Run) {
  if (Env("PAIRDEPTH_TEST_RANK_RUN").empty()) GTEST_SKIP() << "a rank, spawned by the tests below";
  InitTestProcess();
  torch::set_num_threads(1);
  TrainOptions o = Small();
  o.distributed = DistributedOptions::FromEnvironment();
  o.distributed.timeout_s = std::stod(Env("PAIRDEPTH_TEST_TIMEOUT_S", "60"));
  o.resume = Env("PAIRDEPTH_TEST_RESUME") == "1";
  const int stop_at = std::stoi(Env("PAIRDEPTH_TEST_STOP_AT", "0"));
  const int die_at = std::stoi(Env("PAIRDEPTH_TEST_DIE_AT", "0"));    // rank 1 dies there
  const int hang_at = std::stoi(Env("PAIRDEPTH_TEST_HANG_AT", "0"));  // rank 1 hangs 20 s there
  o.stop_after_step = [&](int step) {
    if (die_at > 0 && step == die_at && o.distributed.rank == 1) _exit(9);     // as a kill would
    if (hang_at > 0 && step == hang_at && o.distributed.rank == 1) sleep(20);  // a stuck rank
    return stop_at > 0 && step == stop_at;
  };
  if (Env("PAIRDEPTH_TEST_STACK") == "1") {
    StackOptions stack;
    stack.unet = o;
    TrainStack(Env("PAIRDEPTH_TEST_DATASET"), Env("PAIRDEPTH_TEST_OUT"), TrainStage::kUNets, stack);
    return;
  }
  TrainUNet(Env("PAIRDEPTH_TEST_DATASET"), Env("PAIRDEPTH_TEST_OUT"), o);
}

// Spawns this binary as rank `rank` of `world` with the run's variables; its output to `log`.
ChildProcess SpawnRank(int rank, int world, int port, const std::vector<std::string>& extra,
                       const fs::path& log) {
  std::vector<std::string> env{"PAIRDEPTH_TEST_RANK_RUN=1",
                               "RANK=" + std::to_string(rank),
                               "LOCAL_RANK=" + std::to_string(rank),
                               "WORLD_SIZE=" + std::to_string(world),
                               "MASTER_ADDR=127.0.0.1",
                               "MASTER_PORT=" + std::to_string(port)};
  env.insert(env.end(), extra.begin(), extra.end());
  return SpawnProcess(SelfExecutable(), {"--gtest_filter=DistributedRank.Run"}, env, log);
}

class DistributedTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!Env("PAIRDEPTH_TEST_RANK_RUN").empty()) return;
    InitTestProcess();
    torch::set_num_threads(1);
    dir_ = new ScopedTempDir();
    BuildSimulatedTestDataset(dir_->path(), 2, 1.0, 2, 1);
  }
  static void TearDownTestSuite() { delete dir_; }
  void SetUp() override {
    if (!Env("PAIRDEPTH_TEST_RANK_RUN").empty()) GTEST_SKIP();
  }
  static fs::path Dataset() { return dir_->path() / "ds"; }

  // Two ranks over `out`; returns their exit codes.
  static std::vector<int> RunTwoRanks(const fs::path& out, const std::vector<std::string>& extra,
                                      const std::string& tag, double timeout_s = 240) {
    const int port = FreeLoopbackPort();
    std::vector<std::string> vars{"PAIRDEPTH_TEST_DATASET=" + Dataset().string(),
                                  "PAIRDEPTH_TEST_OUT=" + out.string()};
    vars.insert(vars.end(), extra.begin(), extra.end());
    std::vector<ChildProcess> children;
    for (int r = 0; r < 2; ++r) {
      children.push_back(
          SpawnRank(r, 2, port, vars, dir_->path() / (tag + "_rank" + std::to_string(r) + ".log")));
    }
    std::vector<int> codes;
    for (const ChildProcess& c : children) codes.push_back(WaitProcess(c, timeout_s));
    return codes;
  }

  // The largest difference between two models' parameters.
  static double MaxWeightDifference(const fs::path& a, const fs::path& b) {
    LoadedModel ma = LoadModel(a), mb = LoadModel(b);
    const auto pb = mb.model->named_parameters();
    double worst = 0;
    for (const auto& p : ma.model->named_parameters()) {
      worst = std::max(worst, (p.value() - pb[p.key()]).abs().max().item<double>());
    }
    return worst;
  }

  static ScopedTempDir* dir_;
};
ScopedTempDir* DistributedTest::dir_ = nullptr;

TEST_F(DistributedTest, TwoRanksGiveTheWeightsOfOneProcessWithTheSameGlobalBatch) {
  const fs::path one = dir_->path() / "one";
  const TrainReport single = TrainUNet(Dataset(), one, Small());
  ASSERT_TRUE(single.complete);
  const fs::path two = dir_->path() / "two";
  const std::vector<int> codes = RunTwoRanks(two, {}, "match");
  ASSERT_EQ(codes, (std::vector<int>{0, 0})) << ReadTextFile(dir_->path() / "match_rank0.log")
                                             << ReadTextFile(dir_->path() / "match_rank1.log");
  // Same weights to float rounding after 8 Adam steps (a different batch split or loss
  // normalisation moves them by 1e-3 and more).
  const double diff = MaxWeightDifference(one, two);
  EXPECT_LT(diff, 2e-5) << "DIFF " << diff;
  // The reduced validation equals the single process's over all frames.
  const ModelInfo a = ReadModelInfo(one), b = ReadModelInfo(two);
  EXPECT_NEAR(a.metrics["val_rmse_mm"].get<double>(), b.metrics["val_rmse_mm"].get<double>(), 1e-3);
  EXPECT_EQ(b.training["distributed"]["world_size"], 2);
  // Rank 0 alone wrote: the model folder, its log and plot, and no leftover partial folder.
  EXPECT_TRUE(fs::is_regular_file(two / "training_log.csv"));
  EXPECT_TRUE(fs::is_regular_file(two / "loss.png"));
  EXPECT_FALSE(fs::exists(ResumableDirectory::PartialPath(two)));
}

TEST_F(DistributedTest, TwoRankCheckpointsResumeInTwoProcessesAndInOne) {
  const fs::path reference = dir_->path() / "reference";
  ASSERT_TRUE(TrainUNet(Dataset(), reference, Small()).complete);
  const fs::path out = dir_->path() / "stopped";
  ASSERT_EQ(RunTwoRanks(out, {"PAIRDEPTH_TEST_STOP_AT=4"}, "stop"), (std::vector<int>{0, 0}));
  const fs::path partial = ResumableDirectory::PartialPath(out);
  ASSERT_TRUE(fs::is_regular_file(partial / "checkpoint" / "state.json"));
  // A copy for the one-process resume.
  const fs::path out1 = dir_->path() / "stopped1";
  fs::copy(partial, ResumableDirectory::PartialPath(out1), fs::copy_options::recursive);

  ASSERT_EQ(RunTwoRanks(out, {"PAIRDEPTH_TEST_RESUME=1"}, "resume"), (std::vector<int>{0, 0}))
      << ReadTextFile(dir_->path() / "resume_rank0.log");
  EXPECT_LT(MaxWeightDifference(reference, out), 2e-5);
  // Bit-exact against an uninterrupted 2-rank run (the same collectives in the same order).
  const fs::path whole = dir_->path() / "whole2";
  ASSERT_EQ(RunTwoRanks(whole, {}, "whole"), (std::vector<int>{0, 0}));
  EXPECT_EQ(ReadModelInfo(out).weights_fnv1a64, ReadModelInfo(whole).weights_fnv1a64);

  TrainOptions o = Small();
  o.resume = true;
  const TrainReport r = TrainUNet(Dataset(), out1, o);
  ASSERT_TRUE(r.complete);
  EXPECT_EQ(r.steps, 8);
  EXPECT_LT(MaxWeightDifference(reference, out1), 2e-5);
}

TEST_F(DistributedTest, TheStacksFirstLevelMembersTrainDataParallel) {
  StackOptions stack;
  stack.unet = Small();
  const fs::path one = dir_->path() / "stack1";
  TrainStack(Dataset(), one, TrainStage::kUNets, stack);
  const fs::path two = dir_->path() / "stack2";
  ASSERT_EQ(RunTwoRanks(two, {"PAIRDEPTH_TEST_STACK=1"}, "stack"), (std::vector<int>{0, 0}))
      << ReadTextFile(dir_->path() / "stack_rank0.log")
      << ReadTextFile(dir_->path() / "stack_rank1.log");
  // U1 (P1), U2 (P2) and U (P1+P2), each on its own group, each as one process trains it.
  for (const char* member : {"U1", "U2", "U"}) {
    EXPECT_LT(MaxWeightDifference(one / member, two / member), 2e-5) << member;
  }
  EXPECT_TRUE(fs::is_regular_file(two / "stack.json"));
}

TEST_F(DistributedTest, AKilledRankMakesTheOtherFailWithAClearMessage) {
  const fs::path out = dir_->path() / "killed";
  const auto start = std::chrono::steady_clock::now();
  const std::vector<int> codes =
      RunTwoRanks(out, {"PAIRDEPTH_TEST_DIE_AT=3", "PAIRDEPTH_TEST_TIMEOUT_S=20"}, "kill", 120);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(codes[1], 9) << codes[0];  // the killed rank
  EXPECT_NE(codes[0], 0);              // the survivor failed...
  EXPECT_NE(codes[0], -1);             // ...rather than hanging
  EXPECT_LT(seconds, 60.0);
  const std::string log = ReadTextFile(dir_->path() / "kill_rank0.log");
  EXPECT_TRUE(Contains(log, "distributed training, rank 0 of 2:"))
      << "exit " << codes[0] << ": " << log;
  EXPECT_TRUE(Contains(log, "rerun every rank with --resume")) << log;
  // Its checkpoint stays for that.
  EXPECT_TRUE(
      fs::is_regular_file(ResumableDirectory::PartialPath(out) / "checkpoint" / "state.json"));
}

TEST_F(DistributedTest, AHungRankMakesTheOtherFailAfterTheTimeout) {
  const fs::path out = dir_->path() / "hung";
  const auto start = std::chrono::steady_clock::now();
  const std::vector<int> codes =
      RunTwoRanks(out, {"PAIRDEPTH_TEST_HANG_AT=3", "PAIRDEPTH_TEST_TIMEOUT_S=3"}, "hang", 120);
  const std::string log = ReadTextFile(dir_->path() / "hang_rank0.log");
  EXPECT_NE(codes[0], 0) << log;
  EXPECT_NE(codes[0], -1);
  // Rank 0 gave up after its 3 s, not after rank 1's 20 s sleep (rank 1 then fails too).
  EXPECT_TRUE(Contains(log, "distributed training, rank 0 of 2:")) << log;
  EXPECT_TRUE(Contains(log, "did not answer within 3 s")) << log;
  EXPECT_NE(codes[1], 0);
  EXPECT_TRUE(Contains(log, "Timed out waiting 3000ms")) << log;  // Gloo's timeout, not a reset
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 90.0);
}

TEST(DistributedOptions, EnvironmentAndChecks) {
  if (!Env("PAIRDEPTH_TEST_RANK_RUN").empty()) GTEST_SKIP();
  setenv("WORLD_SIZE", "4", 1);
  setenv("RANK", "3", 1);
  setenv("MASTER_PORT", "29555", 1);
  const DistributedOptions o = DistributedOptions::FromEnvironment();
  EXPECT_EQ(o.world_size, 4);
  EXPECT_EQ(o.rank, 3);
  EXPECT_EQ(o.master_port, 29555);
  EXPECT_TRUE(o.enabled());
  setenv("RANK", "x", 1);
  EXPECT_TRUE(Contains(InputErrorMessage([] { DistributedOptions::FromEnvironment(); }),
                       "RANK='x': not an integer"));
  unsetenv("WORLD_SIZE");
  unsetenv("RANK");
  unsetenv("MASTER_PORT");
  DistributedOptions bad;
  bad.world_size = 2;
  bad.rank = 2;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { bad.Check(); }), "RANK / --rank: need 0..1"));
  TrainOptions t = Small();
  t.distributed.world_size = 3;
  EXPECT_TRUE(Contains(InputErrorMessage([&] { t.Check(); }), "must split evenly over the 3"));
}

}  // namespace
}  // namespace pairdepth
