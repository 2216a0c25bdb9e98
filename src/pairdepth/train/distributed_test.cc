// Data-parallel training on loopback (127.0.0.1 only): two ranks, each this test binary
// spawned again as a child, give the weights one process gets with the same global batch and
// seed (the UNet, every stage of the stack: U1/U2/U, the predictions, L-pretrain and L);
// their checkpoints resume in two processes and in one to the same weights; the gradients'
// all-reduce goes on the wire during backward and sums exactly; a rank that dies makes the
// other fail with one clear message within the timeout.

#include "pairdepth/train/distributed.h"

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "pairdepth/nn/model_io.h"
#include "pairdepth/train/process_group.h"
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

// The stack the temporal test trains: Small()'s first level, a small L.
StackOptions SmallStack() {
  StackOptions stack;
  stack.unet = Small();
  stack.temporal.architecture.width = 4;
  stack.temporal.architecture.levels = 2;
  stack.temporal.crop = 48;
  stack.temporal.batch = 2;
  stack.temporal.steps = 8;
  stack.temporal.steps_per_epoch = 4;
  stack.temporal.val_frames = 3;  // odd: the ranks validate different numbers of streams
  stack.temporal.learning_rate = 2e-3;
  stack.finetune_steps = 4;
  return stack;
}

std::string Env(const char* name, const std::string& fallback = "") {
  const char* v = std::getenv(name);
  return v == nullptr ? fallback : v;
}

// A module with three layers and a parameter the loss never reaches.
struct ReducerNet : torch::nn::Module {
  ReducerNet() {
    a = register_module("a", torch::nn::Linear(8, 32));
    b = register_module("b", torch::nn::Linear(32, 32));
    c = register_module("c", torch::nn::Linear(32, 1));
    unused = register_parameter("unused", torch::ones({5}));
  }
  torch::Tensor forward(const torch::Tensor& x) {
    return c->forward(torch::tanh(b->forward(torch::tanh(a->forward(x)))));
  }
  torch::nn::Linear a{nullptr}, b{nullptr}, c{nullptr};
  torch::Tensor unused;
};

// The loss rank `rank` sees at `step`.
torch::Tensor ReducerLoss(ReducerNet& net, int rank, int step) {
  torch::manual_seed(100 + 10 * rank + step);
  return net.forward(torch::randn({6, 8})).pow(2).sum();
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
  if (Env("PAIRDEPTH_TEST_REDUCER") == "1") {
    const std::unique_ptr<ProcessGroup> group = ProcessGroup::Join(o.distributed, torch::kCPU);
    torch::manual_seed(7);
    ReducerNet net;
    GradientReducer reducer(group.get(), net, 2048);  // small buckets: several
    std::vector<torch::Tensor> grads;
    for (int step = 0; step < 2; ++step) {
      for (torch::Tensor& p : net.parameters()) p.mutable_grad() = torch::Tensor();
      reducer.Arm();
      ReducerLoss(net, o.distributed.rank, step).backward();
      reducer.Finish();
      for (const torch::Tensor& p : net.parameters()) grads.push_back(p.grad().clone());
    }
    const fs::path out = Env("PAIRDEPTH_TEST_OUT");
    torch::save(grads, (out / ("grads" + std::to_string(o.distributed.rank) + ".pt")).string());
    WriteTestFile(
        out / ("buckets" + std::to_string(o.distributed.rank) + ".txt"),
        std::to_string(reducer.buckets()) + " " + std::to_string(reducer.overlapped_buckets()));
    return;
  }
  if (const std::string stages = Env("PAIRDEPTH_TEST_STAGES"); !stages.empty()) {
    StackOptions stack = SmallStack();
    stack.unet.distributed = o.distributed;
    std::istringstream list(stages);
    for (std::string stage; std::getline(list, stage, ',');) {
      TrainStack(Env("PAIRDEPTH_TEST_DATASET"), Env("PAIRDEPTH_TEST_OUT"), ParseTrainStage(stage),
                 stack);
    }
    return;
  }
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

  // Two ranks over `out` (and `dataset`: Dataset() by default); returns their exit codes.
  static std::vector<int> RunTwoRanks(const fs::path& out, const std::vector<std::string>& extra,
                                      const std::string& tag, double timeout_s = 240,
                                      const fs::path& dataset = fs::path()) {
    const int port = FreeLoopbackPort();
    std::vector<std::string> vars{
        "PAIRDEPTH_TEST_DATASET=" + (dataset.empty() ? Dataset() : dataset).string(),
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

  // The largest difference between two models' parameters (UNets, or temporal models).
  static double MaxWeightDifference(const fs::path& a, const fs::path& b) {
    torch::OrderedDict<std::string, torch::Tensor> pa, pb;
    if (ReadModelType(a) == kTemporalModelType) {
      pa = LoadTemporalModel(a).model->named_parameters();
      pb = LoadTemporalModel(b).model->named_parameters();
    } else {
      pa = LoadModel(a).model->named_parameters();
      pb = LoadModel(b).model->named_parameters();
    }
    double worst = 0;
    for (const auto& p : pa) {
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

TEST_F(DistributedTest, PredictionsAndBothTemporalStagesRunDataParallel) {
  // One first level, copied twice with its dataset: the rest of the stack in one process
  // on one copy, in two ranks on the other.
  const fs::path base = dir_->path() / "tbase";
  fs::create_directories(base);
  fs::copy(Dataset(), base / "ds", fs::copy_options::recursive);
  TrainStack(base / "ds", base / "models", TrainStage::kUNets, SmallStack());
  for (const char* side : {"t1", "t2"}) {
    fs::copy(base, dir_->path() / side, fs::copy_options::recursive);
  }
  const fs::path one = dir_->path() / "t1", two = dir_->path() / "t2";
  for (const TrainStage stage :
       {TrainStage::kPredict, TrainStage::kTemporal, TrainStage::kFinetune}) {
    TrainStack(one / "ds", one / "models", stage, SmallStack());
  }
  ASSERT_EQ(RunTwoRanks(two / "models", {"PAIRDEPTH_TEST_STAGES=predict,temporal,finetune"},
                        "temporal", 300, two / "ds"),
            (std::vector<int>{0, 0}))
      << ReadTextFile(dir_->path() / "temporal_rank0.log")
      << ReadTextFile(dir_->path() / "temporal_rank1.log");
  // The predictions: each rank wrote its share, rank 0 the manifest naming them all; the
  // files are the one process's, byte for byte.
  const DatasetManifest m1 = ReadManifest(one / "ds"), m2 = ReadManifest(two / "ds");
  ASSERT_EQ(m1.samples.size(), m2.samples.size());
  size_t predicted = 0;
  for (size_t k = 0; k < m1.samples.size(); ++k) {
    ASSERT_FALSE(m2.samples[k].first_level_depth.empty()) << k;
    EXPECT_EQ(m1.samples[k].first_level_depth, m2.samples[k].first_level_depth);
    EXPECT_EQ(m1.samples[k].first_level_model, m2.samples[k].first_level_model);
    EXPECT_EQ(ReadTextFile(one / "ds" / m1.samples[k].first_level_depth),
              ReadTextFile(two / "ds" / m2.samples[k].first_level_depth))
        << m1.samples[k].first_level_depth;
    ++predicted;
  }
  EXPECT_GT(predicted, 10u);
  // L-pretrain and L: the one process's weights to float rounding (each rank streamed one
  // row of the two; a different split of the loss moves them by 1e-3 and more).
  for (const char* member : {"L-pretrain", "L"}) {
    const double diff = MaxWeightDifference(one / "models" / member, two / "models" / member);
    EXPECT_LT(diff, 2e-5) << member << " DIFF " << diff;
  }
  const TemporalModelInfo a = ReadTemporalModelInfo(one / "models" / "L-pretrain");
  const TemporalModelInfo b = ReadTemporalModelInfo(two / "models" / "L-pretrain");
  EXPECT_NEAR(a.metrics["val_rmse_mm"].get<double>(), b.metrics["val_rmse_mm"].get<double>(), 1e-3);
  EXPECT_EQ(b.training["distributed"]["world_size"], 2);
  EXPECT_TRUE(fs::is_regular_file(two / "models" / "stack.json"));
}

TEST_F(DistributedTest, TheGradientsAllReduceDuringBackwardAndSumExactly) {
  const fs::path out = dir_->path() / "reducer";
  fs::create_directories(out);
  ASSERT_EQ(RunTwoRanks(out, {"PAIRDEPTH_TEST_REDUCER=1"}, "reducer"), (std::vector<int>{0, 0}))
      << ReadTextFile(dir_->path() / "reducer_rank0.log");
  // The sums one process computes from both ranks' losses.
  torch::manual_seed(7);
  ReducerNet net;
  std::vector<torch::Tensor> expected;
  for (int step = 0; step < 2; ++step) {
    std::vector<torch::Tensor> sum;
    for (int rank = 0; rank < 2; ++rank) {
      for (torch::Tensor& p : net.parameters()) p.mutable_grad() = torch::Tensor();
      ReducerLoss(net, rank, step).backward();
      const std::vector<torch::Tensor> params = net.parameters();
      for (size_t k = 0; k < params.size(); ++k) {
        const torch::Tensor g =
            params[k].grad().defined() ? params[k].grad() : torch::zeros_like(params[k]);
        if (rank == 0) {
          sum.push_back(g.clone());
        } else {
          sum[k] += g;
        }
      }
    }
    expected.insert(expected.end(), sum.begin(), sum.end());
  }
  for (int rank = 0; rank < 2; ++rank) {
    std::vector<torch::Tensor> got;
    torch::load(got, (out / ("grads" + std::to_string(rank) + ".pt")).string());
    ASSERT_EQ(got.size(), expected.size());
    for (size_t k = 0; k < got.size(); ++k) {
      EXPECT_LT((got[k] - expected[k]).abs().max().item<double>(), 1e-6) << rank << " " << k;
    }
    // Several buckets, and all but the one holding the unused parameter on the wire
    // before backward returned (two steps).
    std::istringstream counts(ReadTextFile(out / ("buckets" + std::to_string(rank) + ".txt")));
    int buckets = 0, overlapped = -1;
    counts >> buckets >> overlapped;
    EXPECT_GE(buckets, 3);
    EXPECT_EQ(overlapped, 2 * (buckets - 1)) << buckets;
  }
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
