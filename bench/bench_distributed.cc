// Data-parallel training throughput on this machine (train/distributed.h): one process with
// 2 threads, one with 1, and 2 processes (ranks on loopback, each this program spawned
// again) with 1 thread each, on the same dataset, model and global batch, run one after the
// other. Prints crops/s, the all-reduce time per step and the scaling efficiency (2-rank
// crops/s over the 1-process-2-thread crops/s).
//
//   ./build/bin/bench_distributed [--dataset DS] [--steps 40] [--width 8] [--levels 4]
//                                 [--batch 8] [--crop 128]
//
// Without --dataset it simulates two 2 s takes and builds a dataset from them (a minute).

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_util.h"
#include "pairdepth/train/test_dataset.h"
#include "pairdepth/train/trainer.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/subprocess.h"

namespace {

namespace fs = std::filesystem;

struct Args {
  std::string dataset, out, report;
  int steps = 40, width = 8, levels = 4, batch = 8, crop = 128, threads = 1;
};

pairdepth::TrainOptions Options(const Args& a) {
  pairdepth::TrainOptions o;
  o.architecture.width = a.width;
  o.architecture.levels = a.levels;
  o.batch = a.batch;
  o.crop = a.crop;
  o.steps = a.steps;
  o.steps_per_epoch = a.steps;  // one validation, at the end
  o.checkpoint_every = a.steps;
  o.val_frames = 4;
  o.force = true;
  return o;
}

// One run in this process; its figures.
pairdepth::Json Train(const Args& a, const pairdepth::DistributedOptions& d) {
  pairdepth::SetTrainingThreads(a.threads);
  pairdepth::TrainOptions o = Options(a);
  o.distributed = d;
  const pairdepth::TrainReport r = pairdepth::TrainUNet(a.dataset, a.out, o);
  return {{"crops_per_s", r.samples_per_s},
          {"seconds", r.seconds},
          {"collective_s_per_step", r.collective_s / std::max(1, r.steps)}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Data-parallel training throughput: 1 process x 2 threads vs 2 processes x 1");
  Args a;
  bool rank_run = false;
  app.add_option("--dataset", a.dataset, "A dataset folder; default: two simulated 2 s takes");
  app.add_option("--steps", a.steps, "Optimiser steps per run");
  app.add_option("--width", a.width, "UNet width");
  app.add_option("--levels", a.levels, "UNet levels");
  app.add_option("--batch", a.batch, "Global batch (crops per step)");
  app.add_option("--crop", a.crop, "Crop side, pixels");
  app.add_flag("--rank-run", rank_run, "(internal) run as a rank of the 2-process configuration");
  app.add_option("--out", a.out, "(internal) the rank's output folder");
  app.add_option("--report", a.report, "(internal) where rank 0 writes its figures");
  CLI11_PARSE(app, argc, argv);
  pairdepth::bench::InitBenchProcess(1);
  if (rank_run) {
    const pairdepth::Json figures = Train(a, pairdepth::DistributedOptions::FromEnvironment());
    if (!a.report.empty()) pairdepth::WriteJsonFile(a.report, figures, true);
    return 0;
  }
  const fs::path temp =
      fs::temp_directory_path() / ("bench_distributed-" + std::to_string(getpid()));
  fs::create_directories(temp);
  if (a.dataset.empty()) {
    std::printf("bench_distributed: simulating and building a dataset (two 2 s takes)...\n");
    std::fflush(stdout);
    a.dataset = pairdepth::BuildSimulatedTestDataset(temp, 2, 2.0, 7, 1).string();
  }
  std::vector<std::pair<std::string, pairdepth::Json>> rows;
  for (int threads : {2, 1}) {
    Args one = a;
    one.threads = threads;
    one.out = (temp / ("one" + std::to_string(threads))).string();
    rows.push_back({"1 process x " + std::to_string(threads) + " thread(s)",
                    Train(one, pairdepth::DistributedOptions{})});
  }
  const int port = pairdepth::FreeLoopbackPort();
  std::vector<pairdepth::ChildProcess> ranks;
  for (int r = 0; r < 2; ++r) {
    std::vector<std::string> args{"--rank-run",
                                  "--dataset",
                                  a.dataset,
                                  "--steps",
                                  std::to_string(a.steps),
                                  "--width",
                                  std::to_string(a.width),
                                  "--levels",
                                  std::to_string(a.levels),
                                  "--batch",
                                  std::to_string(a.batch),
                                  "--crop",
                                  std::to_string(a.crop),
                                  "--out",
                                  (temp / "two").string()};
    if (r == 0) args.insert(args.end(), {"--report", (temp / "two.json").string()});
    ranks.push_back(
        pairdepth::SpawnProcess(pairdepth::SelfExecutable(), args,
                                {"WORLD_SIZE=2", "RANK=" + std::to_string(r),
                                 "MASTER_ADDR=127.0.0.1", "MASTER_PORT=" + std::to_string(port)},
                                temp / ("rank" + std::to_string(r) + ".log")));
  }
  for (const pairdepth::ChildProcess& c : ranks) {
    if (pairdepth::WaitProcess(c, 3600) != 0) {
      std::fprintf(stderr, "bench_distributed: a rank failed; its log is in %s\n", temp.c_str());
      return 1;
    }
  }
  rows.push_back({"2 processes x 1 thread", pairdepth::ReadJsonFile(temp / "two.json")});

  std::printf(
      "bench_distributed: UNet width %d levels %d, global batch %d crops of %d px, %d steps, "
      "load average %s\n",
      a.width, a.levels, a.batch, a.crop, a.steps, pairdepth::bench::LoadAverage().c_str());
  std::printf("%-28s %10s %10s %18s\n", "", "crops/s", "seconds", "all-reduce ms/step");
  for (const auto& [name, j] : rows) {
    std::printf("%-28s %10.1f %10.1f %18.1f\n", name.c_str(), j["crops_per_s"].get<double>(),
                j["seconds"].get<double>(), 1e3 * j["collective_s_per_step"].get<double>());
  }
  const double base = rows[0].second["crops_per_s"].get<double>();
  const double two = rows[2].second["crops_per_s"].get<double>();
  std::printf("scaling efficiency (2 processes x 1 thread / 1 process x 2 threads): %.2f\n",
              two / base);
  std::error_code ec;
  fs::remove_all(temp, ec);
  return 0;
}
