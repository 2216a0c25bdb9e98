// Out-of-fold stacking on a small simulated dataset (three 1 s takes, one per fold): every
// sample gets a prediction from the member that did not train on its sequence, the stored
// PNG is that member's output to within the depth unit, reruns skip everything, and
// predictions of other models or leaking models are refused.

#include "pairdepth/train/stacking.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <map>
#include <set>

#include "pairdepth/alignment/alignment.h"
#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/torch_dataset.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/train/test_dataset.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

class StackingTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    InitTestProcess();
    torch::set_num_threads(1);
    dir_ = new ScopedTempDir();
    // Frame stride 2: fewer, less redundant samples, a faster test.
    BuildSimulatedTestDataset(dir_->path(), 3, 1.0, 3, 2);
    train_report_ = new FirstLevelReport(TrainFirstLevel(Dataset(), Models(), Small()));
    predict_report_ = new PredictReport(PredictFirstLevel(Dataset(), Models(), {}));
  }
  static void TearDownTestSuite() {
    delete predict_report_;
    delete train_report_;
    delete dir_;
  }

  static TrainOptions Small() {
    TrainOptions o;
    o.architecture.width = 4;
    o.architecture.levels = 2;
    o.crop = 48;
    o.batch = 4;
    o.steps = 12;
    o.steps_per_epoch = 6;
    o.checkpoint_every = 6;
    o.val_frames = 2;
    o.learning_rate = 3e-3;
    return o;
  }
  static fs::path Dataset() { return dir_->path() / "ds"; }
  static fs::path Models() { return dir_->path() / "models"; }
  // A copy of the dataset and the stack, for tests that change them.
  static void CopyStack(const std::string& name, fs::path* dataset, fs::path* models) {
    *dataset = dir_->path() / (name + "_ds");
    *models = dir_->path() / (name + "_models");
    fs::copy(Dataset(), *dataset, fs::copy_options::recursive);
    fs::copy(Models(), *models, fs::copy_options::recursive);
  }
  static ScopedTempDir* dir_;
  static FirstLevelReport* train_report_;
  static PredictReport* predict_report_;
};
ScopedTempDir* StackingTest::dir_ = nullptr;
FirstLevelReport* StackingTest::train_report_ = nullptr;
PredictReport* StackingTest::predict_report_ = nullptr;

std::set<std::string> TrainedSequences(const fs::path& model) {
  std::set<std::string> out;
  const ModelInfo info = ReadModelInfo(model);
  for (const Json& s : info.training["sequences"]) out.insert(s.get<std::string>());
  return out;
}

TEST_F(StackingTest, EverySampleIsPredictedOutOfFold) {
  const DatasetManifest m = ReadManifest(Dataset());
  std::map<Fold, int> sequences_in;
  for (const DatasetSequence& s : m.sequences) ++sequences_in[s.fold];
  ASSERT_EQ(sequences_in[Fold::kP1], 1);
  ASSERT_EQ(sequences_in[Fold::kP2], 1);
  ASSERT_EQ(sequences_in[Fold::kTest], 1);

  EXPECT_EQ(train_report_->trained, (std::vector<std::string>{"U1", "U2", "U"}));
  EXPECT_TRUE(train_report_->skipped.empty());
  for (const char* member : {kStackU1, kStackU2, kStackU}) {
    EXPECT_TRUE(fs::is_regular_file(Models() / member / "weights.pt")) << member;
  }
  EXPECT_EQ(TrainedSequences(Models() / "U1").size(), 1u);
  EXPECT_EQ(TrainedSequences(Models() / "U2").size(), 1u);
  EXPECT_EQ(TrainedSequences(Models() / "U").size(), 2u);

  ASSERT_GT(m.samples.size(), 6u);
  EXPECT_EQ(predict_report_->predicted, m.samples.size());
  EXPECT_EQ(predict_report_->skipped, 0u);
  ASSERT_FALSE(m.first_level.is_null());
  EXPECT_EQ(m.first_level["predicts"], Json({{"P1", "U2"}, {"P2", "U1"}, {"Ptest", "U"}}));
  EXPECT_EQ(m.first_level["stack"], fs::absolute(Models()).lexically_normal().string());
  EXPECT_EQ(m.first_level["models"]["U"]["folds"], Json::array({"P1", "P2"}));

  const std::map<Fold, std::string> expected = {
      {Fold::kP1, "U2"}, {Fold::kP2, "U1"}, {Fold::kTest, "U"}};
  std::map<std::string, LoadedModel> models;
  std::map<std::string, std::set<std::string>> trained;
  for (const char* member : {kStackU1, kStackU2, kStackU}) {
    models[member] = LoadModel(Models() / member);
    trained[member] = TrainedSequences(Models() / member);
    EXPECT_EQ(m.first_level["models"][member]["weights_fnv1a64"],
              models[member].info.weights_fnv1a64);
  }
  std::map<std::string, int> per_member;
  double worst_diff_m = 0;
  for (const DatasetSample& s : m.samples) {
    ASSERT_FALSE(s.first_level_depth.empty()) << s.lq_depth;
    EXPECT_EQ(s.first_level_model, expected.at(s.fold)) << s.lq_depth;
    EXPECT_EQ(trained[s.first_level_model].count(s.sequence), 0u)
        << s.first_level_model << " trained on " << s.sequence;
    EXPECT_EQ(fs::path(s.first_level_depth).parent_path().filename().string(), "first_level");
    EXPECT_EQ(fs::path(s.first_level_depth).stem().string(), fs::path(s.lq_depth).stem().string());
    ++per_member[s.first_level_model];

    const SampleImages im = LoadSample(Dataset(), m, s);
    ASSERT_EQ(im.first_level_depth_m.type(), CV_32FC1);
    ASSERT_EQ(im.first_level_depth_m.size(), im.lq_depth_m.size());
    const cv::Mat fresh = DepthTensorToMat(
        PredictDepth(models[s.first_level_model].model,
                     UNetInputFromMats(im.lq_color, im.lq_depth_m, im.mask), false));
    const cv::Mat stored = im.first_level_depth_m;
    const cv::Mat has = stored > 0.0f;
    // A residual UNet on hole-filled depth predicts nearly everywhere.
    EXPECT_GT(cv::countNonZero(has), stored.total() / 2) << s.first_level_depth;
    cv::Mat diff;
    cv::absdiff(stored, fresh, diff);
    double max_diff = 0;
    cv::minMaxLoc(diff, nullptr, &max_diff, nullptr, nullptr, has);
    worst_diff_m = std::max(worst_diff_m, max_diff);
    // Where nothing is stored the member predicted nothing (or less than half a unit).
    double max_missing = 0;
    cv::minMaxLoc(fresh, nullptr, &max_missing, nullptr, nullptr, stored == 0.0f);
    EXPECT_LE(max_missing, 0.0006) << s.first_level_depth;

    const SampleTensors t = SampleToTensors(im);
    ASSERT_TRUE(t.first_level_m.defined());
    EXPECT_EQ(t.first_level_m.sizes(), t.depth_m.sizes());
  }
  // 0.5 mm quantisation (depth unit 1 mm) plus float noise.
  EXPECT_LE(worst_diff_m, 0.0006);
  EXPECT_EQ(per_member.size(), 3u);

  // The cache counts the prediction's 4 bytes a pixel.
  std::vector<const DatasetSample*> one = {&m.samples[0]};
  const DatasetSequence& seq = m.Sequence(m.samples[0].sequence);
  const SampleStore store(Dataset(), &m, one, size_t{1} << 30);
  EXPECT_EQ(store.cached_bytes(),
            static_cast<size_t>(seq.lq_camera.width) * seq.lq_camera.height * 16);
}

TEST_F(StackingTest, SecondRunSkipsEverythingAndLeavesTheManifestAlone) {
  const std::string before = ReadFileBytes(Dataset() / "manifest.json");
  const std::string weights = ReadFileBytes(Models() / "U" / "weights.pt");
  const FirstLevelReport t = TrainFirstLevel(Dataset(), Models(), Small());
  EXPECT_TRUE(t.trained.empty());
  EXPECT_EQ(t.skipped, (std::vector<std::string>{"U1", "U2", "U"}));
  const PredictReport p = PredictFirstLevel(Dataset(), Models(), {});
  EXPECT_EQ(p.predicted, 0u);
  EXPECT_EQ(p.skipped, ReadManifest(Dataset()).samples.size());
  EXPECT_EQ(ReadFileBytes(Dataset() / "manifest.json"), before);
  EXPECT_EQ(ReadFileBytes(Models() / "U" / "weights.pt"), weights);
}

TEST_F(StackingTest, AKilledStackResumesMemberByMember) {
  const fs::path models = dir_->path() / "resumed_models";
  TrainOptions stopped = Small();
  stopped.stop_after_step = [](int step) { return step == 8; };  // U1's last checkpoint: 6
  const FirstLevelReport first = TrainFirstLevel(Dataset(), models, stopped);
  EXPECT_TRUE(first.trained.empty());
  EXPECT_TRUE(fs::exists(models / "U1.partial"));
  EXPECT_FALSE(fs::exists(models / "U1"));
  EXPECT_FALSE(fs::exists(models / "U2.partial"));

  const FirstLevelReport second = TrainFirstLevel(Dataset(), models, Small());
  EXPECT_EQ(second.trained, (std::vector<std::string>{"U1", "U2", "U"}));
  EXPECT_FALSE(fs::exists(models / "U1.partial"));
  // The resumed U1 is the uninterrupted one (same seed, same thread count).
  EXPECT_EQ(ReadFileBytes(models / "U1" / "weights.pt"),
            ReadFileBytes(Models() / "U1" / "weights.pt"));
  EXPECT_EQ(ReadFileBytes(models / "U" / "weights.pt"),
            ReadFileBytes(Models() / "U" / "weights.pt"));
}

TEST_F(StackingTest, PredictionsOfOtherModelsNeedForce) {
  fs::path ds, models;
  CopyStack("retrained", &ds, &models);
  // U1 again with another seed: other weights.
  TrainOptions o = Small();
  o.folds = {Fold::kP1};
  o.seed = 1;
  o.force = true;
  TrainUNet(ds, models / "U1", o);
  const std::string u1 = ReadModelInfo(models / "U1").weights_fnv1a64;
  const DatasetManifest old = ReadManifest(ds);
  ASSERT_NE(old.first_level["models"]["U1"]["weights_fnv1a64"], u1);

  const std::string before = ReadFileBytes(ds / "manifest.json");
  const std::string message = InputErrorMessage([&] { PredictFirstLevel(ds, models, {}); });
  EXPECT_TRUE(Contains(message, (ds / "manifest.json").string())) << message;
  EXPECT_TRUE(Contains(message, "made by other models")) << message;
  EXPECT_TRUE(Contains(message, "pass --force")) << message;
  EXPECT_EQ(ReadFileBytes(ds / "manifest.json"), before);

  PredictOptions force;
  force.force = true;
  const PredictReport p = PredictFirstLevel(ds, models, force);
  EXPECT_EQ(p.predicted, old.samples.size());
  const DatasetManifest now = ReadManifest(ds);
  EXPECT_EQ(now.first_level["models"]["U1"]["weights_fnv1a64"], u1);
  for (const DatasetSample& s : now.samples) EXPECT_FALSE(s.first_level_depth.empty());
  // The P2 predictions changed with U1; the P1 ones (U2) did not.
  bool p2_changed = false;
  for (size_t k = 0; k < now.samples.size(); ++k) {
    const std::string a = ReadFileBytes(Dataset() / old.samples[k].first_level_depth);
    const std::string b = ReadFileBytes(ds / now.samples[k].first_level_depth);
    if (now.samples[k].fold == Fold::kP1) {
      EXPECT_EQ(a, b) << now.samples[k].first_level_depth;
    }
    if (now.samples[k].fold == Fold::kP2 && a != b) p2_changed = true;
  }
  EXPECT_TRUE(p2_changed);

  // The stage that trains refuses the odd member without force.
  EXPECT_TRUE(Contains(InputErrorMessage([&] { TrainFirstLevel(ds, models, Small()); }),
                       "U1 was trained on another dataset or with other options; pass --force"));
}

TEST_F(StackingTest, ModelsThatSawTheirSequenceAreRefused) {
  fs::path ds, models;
  CopyStack("leak", &ds, &models);
  const DatasetManifest m = ReadManifest(ds);
  std::string p2;
  for (const DatasetSequence& s : m.sequences) {
    if (s.fold == Fold::kP2) p2 = s.name;
  }
  // Claim U1 also trained on P2's sequence (model.json only; the weights' checksum stays).
  const fs::path model_json = models / "U1" / "model.json";
  const Json original = ReadJsonFile(model_json);
  Json j = original;
  j["training"]["sequences"].push_back(p2);
  WriteJsonFile(model_json, j, true);
  PredictOptions force;
  force.force = true;
  const std::string before = ReadFileBytes(ds / "manifest.json");
  const std::string message = InputErrorMessage([&] { PredictFirstLevel(ds, models, force); });
  EXPECT_TRUE(Contains(message, model_json.string())) << message;
  EXPECT_TRUE(Contains(message, "U1 trained on sequence " + p2)) << message;
  EXPECT_EQ(ReadFileBytes(ds / "manifest.json"), before);

  // A missing member is named.
  WriteJsonFile(model_json, original, true);
  fs::remove_all(models / "U");
  EXPECT_TRUE(Contains(InputErrorMessage([&] { PredictFirstLevel(ds, models, force); }),
                       (models / "U").string() + ": no trained model"));
}

TEST_F(StackingTest, ManifestFirstLevelFieldsAreValidated) {
  fs::path ds, models;
  CopyStack("manifest", &ds, &models);
  const Json good = ReadJsonFile(ds / "manifest.json");
  const std::string missing = good["samples"][0]["lq_depth"].get<std::string>() + ".gone.png";

  Json j = good;
  j["samples"][0]["first_level_depth"] = missing;
  WriteJsonFile(ds / "manifest.json", j, true);
  std::string message = InputErrorMessage([&] { ReadManifest(ds); });
  EXPECT_TRUE(Contains(message, "first_level_depth")) << message;
  EXPECT_TRUE(Contains(message, (ds / missing).string() + " not found")) << message;

  j = good;
  j["samples"][0]["first_level_model"] = "L";
  WriteJsonFile(ds / "manifest.json", j, true);
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadManifest(ds); }), "expected U1, U2 or U"));

  j = good;
  j["samples"][0].erase("first_level_model");
  WriteJsonFile(ds / "manifest.json", j, true);
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadManifest(ds); }), "go together"));

  // A dataset made before stacking: no first-level fields at all.
  j = good;
  j.erase("first_level");
  for (Json& s : j["samples"]) {
    s.erase("first_level_depth");
    s.erase("first_level_model");
  }
  WriteJsonFile(ds / "manifest.json", j, true);
  const DatasetManifest old = ReadManifest(ds);
  EXPECT_TRUE(old.first_level.is_null());
  EXPECT_TRUE(old.samples[0].first_level_depth.empty());
  EXPECT_TRUE(LoadSample(ds, old, old.samples[0]).first_level_depth_m.empty());
  EXPECT_FALSE(ManifestToJson(old).contains("first_level"));
  EXPECT_FALSE(SampleToJson(old.samples[0]).contains("first_level_depth"));
  EXPECT_FALSE(SampleToTensors(LoadSample(ds, old, old.samples[0])).first_level_m.defined());

  // Stacking needs P1 and P2: all in P1 is refused, naming the manifest and the folds.
  for (Json& s : j["sequences"]) s["fold"] = "P1";
  for (Json& s : j["samples"]) s["fold"] = "P1";
  WriteJsonFile(ds / "manifest.json", j, true);
  message = InputErrorMessage([&] { TrainFirstLevel(ds, models, Small()); });
  EXPECT_TRUE(Contains(message, (ds / "manifest.json").string())) << message;
  EXPECT_TRUE(Contains(message, "P2: []")) << message;
}

}  // namespace
}  // namespace pairdepth
