// Sharded builds: the shards of a build, merged, are the dataset one build of all the pairs
// makes, byte for byte (manifest and every sample file); shards that do not belong together
// are refused by name.

#include <gtest/gtest.h>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/true_alignment.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

class MergeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    InitTestProcess();
    dir_ = new ScopedTempDir();
    SimulateOptions sim;
    sim.preset = "tiny";
    sim.seconds = 0.5;
    sim.sequences = 3;
    sim.seed = 6;
    Simulate(dir_->path() / "sim", sim);
    for (int k = 0; k < 3; ++k) {
      const fs::path seq = dir_->path() / "sim" / SimulatedSequenceName(k);
      WriteTrueAlignment(seq);
      pairs_.push_back({seq / "lq", seq / "hq", seq / "alignment.json", seq / "truth" / "mask"});
    }
  }
  static void TearDownTestSuite() { delete dir_; }

  static BuildDatasetOptions Options(int index = 0, int count = 1) {
    BuildDatasetOptions o;
    o.mask_source = MaskSource::kFolder;
    o.max_gap_s = 0.03;
    o.shard_index = index;
    o.shard_count = count;
    return o;
  }
  static fs::path Path(const std::string& name) { return dir_->path() / name; }

  static ScopedTempDir* dir_;
  static std::vector<DatasetPair> pairs_;
};
ScopedTempDir* MergeTest::dir_ = nullptr;
std::vector<DatasetPair> MergeTest::pairs_;

// Every file under `root`, relative, with its bytes.
std::map<std::string, std::string> Files(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.is_regular_file()) files[fs::relative(e.path(), root).string()] = ReadFileBytes(e.path());
  }
  return files;
}

TEST_F(MergeTest, MergedShardsAreTheSingleBuildByteForByte) {
  ASSERT_TRUE(BuildDataset(pairs_, Path("single"), Options()).complete);
  // Two shards: pairs 0 and 2, and pair 1; names and folds are the whole list's.
  const BuildDatasetReport a = BuildDataset(pairs_, Path("shard0"), Options(0, 2));
  const BuildDatasetReport b = BuildDataset(pairs_, Path("shard1"), Options(1, 2));
  ASSERT_EQ(a.manifest.sequences.size(), 2u);
  ASSERT_EQ(b.manifest.sequences.size(), 1u);
  EXPECT_EQ(b.manifest.sequences[0].name, "seq001");
  const DatasetManifest single = ReadManifest(Path("single"));
  EXPECT_EQ(b.manifest.sequences[0].fold, single.sequences[1].fold);

  const MergeReport r = MergeDatasetShards({Path("shard1"), Path("shard0")}, Path("merged"), false);
  EXPECT_EQ(r.shards, 2u);
  EXPECT_EQ(r.sequences, 3u);
  EXPECT_EQ(r.samples, single.samples.size());
  EXPECT_GE(single.samples.size(), 20u);
  const auto expected = Files(Path("single"));
  const auto got = Files(Path("merged"));
  ASSERT_EQ(got.size(), expected.size());
  for (const auto& [name, bytes] : expected) {
    ASSERT_TRUE(got.count(name)) << name;
    EXPECT_TRUE(got.at(name) == bytes) << name;  // manifest.json included
  }
}

TEST_F(MergeTest, ShardsThatDoNotBelongTogetherAreRefusedByName) {
  BuildDataset(pairs_, Path("s0"), Options(0, 2));
  BuildDataset(pairs_, Path("s1"), Options(1, 2));
  BuildDatasetOptions other = Options(1, 2);
  other.max_gap_s = 0.02;
  BuildDataset(pairs_, Path("other1"), other);
  BuildDataset(pairs_, Path("plain"), Options());
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { MergeDatasetShards({Path("s0")}, Path("m"), false); }),
               "shard 1/2 is missing"));
  EXPECT_TRUE(Contains(InputErrorMessage([&] {
                         MergeDatasetShards({Path("s0"), Path("s0")}, Path("m"), false);
                       }),
                       "given twice"));
  EXPECT_TRUE(Contains(InputErrorMessage([&] {
                         MergeDatasetShards({Path("s0"), Path("other1")}, Path("m"), false);
                       }),
                       "other1/manifest.json: a shard of another build"));
  EXPECT_TRUE(
      Contains(InputErrorMessage([&] { MergeDatasetShards({Path("plain")}, Path("m"), false); }),
               "plain/manifest.json: not a shard"));
  EXPECT_FALSE(fs::exists(Path("m")));
  // An existing output is kept without force.
  fs::create_directories(Path("taken"));
  EXPECT_TRUE(Contains(InputErrorMessage([&] {
                         MergeDatasetShards({Path("s0"), Path("s1")}, Path("taken"), false);
                       }),
                       "already exists; pass --force"));
  // --shard parsing and a shard past the pairs.
  int k = 0, n = 0;
  ParseShard("2/5", &k, &n);
  EXPECT_EQ(k, 2);
  EXPECT_EQ(n, 5);
  for (const char* bad : {"5/5", "1", "a/2", "-1/2", "1/0", "1/2x"}) {
    EXPECT_TRUE(Contains(InputErrorMessage([&] { ParseShard(bad, &k, &n); }), "--shard")) << bad;
  }
  EXPECT_TRUE(Contains(InputErrorMessage([&] { BuildDataset(pairs_, Path("s4"), Options(4, 5)); }),
                       "no pair falls in this shard (3 pairs)"));
}

}  // namespace
}  // namespace pairdepth
