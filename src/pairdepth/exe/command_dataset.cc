// pairdepth dataset merge SHARD... --out DATASET [--force]: the shards of one sharded
// build-dataset (--shard K/N) joined into the dataset one build of all the pairs makes.

#include <filesystem>
#include <memory>
#include <vector>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/util/check.h"

namespace pairdepth {
namespace {

class DatasetCommand : public Command {
 public:
  std::string Name() const override { return "dataset"; }
  std::string Description() const override {
    return "Operations on datasets: merge joins the shards of a sharded build-dataset";
  }
  void Register(CLI::App* app) override {
    app->require_subcommand(1, 1);
    merge_ = app->add_subcommand(
        "merge",
        "Join the shards of one build (build-dataset --shard K/N, every K) into one dataset");
    merge_->add_option("shards", shards_, "The shard folders, in any order")->required();
    merge_->add_option("--out", out_, "The dataset folder to write")->required();
    merge_->add_flag("--force", force_, "Replace the output folder if it exists");
  }
  int Run() override {
    std::vector<std::filesystem::path> shards(shards_.begin(), shards_.end());
    const MergeReport r = MergeDatasetShards(shards, out_, force_);
    Print("merged %zu shards: %zu sequences, %zu samples\nwrote %s\n", r.shards, r.sequences,
          r.samples, (std::filesystem::path(out_) / "manifest.json").c_str());
    return 0;
  }

 private:
  CLI::App* merge_ = nullptr;
  std::vector<std::string> shards_;
  std::string out_;
  bool force_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeDatasetCommand() { return std::make_unique<DatasetCommand>(); }

}  // namespace pairdepth
