#include "pairdepth/nn/model_io.h"

#include <gtest/gtest.h>

#include "pairdepth/nn/losses.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

class ModelIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::set_num_threads(1);
    torch::manual_seed(0);
    input_.color = torch::rand({2, 3, 23, 29});
    input_.depth_m = 1.0 + torch::rand({2, 1, 23, 29});
    input_.mask = torch::rand({2, 1, 23, 29}).gt(0.3).to(torch::kFloat32);
  }

  // A model with non-trivial weights and BatchNorm statistics (a few Adam steps).
  UNet TrainedModel(const UNetOptions& options) {
    InputNormalization norm;
    norm.depth_offset_m = 1.75;
    norm.color_std = {0.2, 0.3, 0.4};
    UNet model(options, norm);
    torch::optim::Adam adam(model->parameters(), torch::optim::AdamOptions(1e-2));
    model->train();
    for (int step = 0; step < 3; ++step) {
      adam.zero_grad();
      MaskedL1Loss(model->forward(input_), input_.depth_m + 0.05, input_.mask).backward();
      adam.step();
    }
    return model;
  }

  // Saves a small model into dir_/"model" and returns the folder.
  fs::path SavedModel() {
    UNetOptions options;
    options.width = 2;
    UNet model = TrainedModel(options);
    SaveModel(dir_ / "model", model, Json::object(), Json::object(), false);
    return dir_ / "model";
  }

  ScopedTempDir dir_;
  UNetInput input_;
};

TEST_F(ModelIoTest, SaveThenLoadGivesBitIdenticalOutputs) {
  UNetOptions options;
  options.width = 3;
  options.levels = 3;
  UNet model = TrainedModel(options);
  const torch::Tensor before = PredictDepth(model, input_, false);
  const Json training = {{"dataset", "/data/set"}, {"folds", {"P1", "P2"}}, {"steps", 3}};
  const Json metrics = {{"val_rmse_mm", 31.5}};
  const ModelInfo saved = SaveModel(dir_ / "model", model, training, metrics, false);
  EXPECT_TRUE(fs::exists(dir_ / "model" / "weights.pt"));
  EXPECT_GT(saved.parameter_count, 1000);

  const LoadedModel loaded = LoadModel(dir_ / "model");
  UNet copy = loaded.model;
  EXPECT_FALSE(copy->is_training());
  EXPECT_EQ(loaded.info.architecture, options);
  EXPECT_EQ(loaded.info.normalization, model->normalization());
  EXPECT_EQ(loaded.info.training, training);
  EXPECT_EQ(loaded.info.metrics, metrics);
  EXPECT_EQ(loaded.info.parameter_count, saved.parameter_count);
  EXPECT_TRUE(torch::equal(PredictDepth(copy, input_, false), before));
  // BatchNorm statistics travel too.
  EXPECT_TRUE(torch::equal(copy->named_buffers()["enc1.bn1.running_var"],
                           model->named_buffers()["enc1.bn1.running_var"]));
  // No temporary files left behind.
  size_t files = 0;
  for (const auto& entry : fs::directory_iterator(dir_ / "model")) {
    (void)entry;
    ++files;
  }
  EXPECT_EQ(files, 2u);
}

TEST_F(ModelIoTest, SaveRefusesToReplaceWithoutOverwrite) {
  const fs::path folder = SavedModel();
  UNet other(UNetOptions{});
  EXPECT_TRUE(Contains(
      InputErrorMessage([&] { SaveModel(folder, other, Json::object(), Json::object(), false); }),
      "already exists"));
  // A checkpoint overwrite replaces both files consistently.
  SaveModel(folder, other, Json::object(), Json::object(), true);
  EXPECT_EQ(LoadModel(folder).info.architecture.width, UNetOptions{}.width);
}

TEST_F(ModelIoTest, MissingFolderOrFilesNameThePath) {
  const std::string missing = InputErrorMessage([&] { LoadModel(dir_ / "nope"); });
  EXPECT_TRUE(Contains(missing, "nope")) << missing;
  EXPECT_TRUE(Contains(missing, "does not exist")) << missing;

  fs::create_directories(dir_ / "empty");
  const std::string empty = InputErrorMessage([&] { LoadModel(dir_ / "empty"); });
  EXPECT_TRUE(Contains(empty, "model.json")) << empty;

  const fs::path folder = SavedModel();
  fs::remove(folder / "weights.pt");
  const std::string no_weights = InputErrorMessage([&] { LoadModel(folder); });
  EXPECT_TRUE(Contains(no_weights, "weights.pt")) << no_weights;
  EXPECT_TRUE(Contains(no_weights, "does not exist")) << no_weights;
}

TEST_F(ModelIoTest, TruncatedOrCorruptWeightsAreRefused) {
  const fs::path folder = SavedModel();
  const std::string bytes = ReadFileBytes(folder / "weights.pt");
  ASSERT_GT(bytes.size(), 1000u);

  WriteTestFile(folder / "weights.pt", bytes.substr(0, bytes.size() / 2));
  const std::string truncated = InputErrorMessage([&] { LoadModel(folder); });
  EXPECT_TRUE(Contains(truncated, "weights.pt: is ")) << truncated;
  EXPECT_TRUE(Contains(truncated, "truncated")) << truncated;

  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x5a;
  WriteTestFile(folder / "weights.pt", flipped);
  const std::string corrupt = InputErrorMessage([&] { LoadModel(folder); });
  EXPECT_TRUE(Contains(corrupt, "weights.pt: checksum")) << corrupt;

  // Garbage whose size and checksum model.json agrees with (someone edited both).
  const std::string garbage(bytes.size(), 'x');
  WriteTestFile(folder / "weights.pt", garbage);
  Json json = ReadJsonFile(folder / "model.json");
  json["weights"]["fnv1a64"] = Fnv1a64Hex(garbage);
  WriteJsonFile(folder / "model.json", json, true);
  const std::string unreadable = InputErrorMessage([&] { LoadModel(folder); });
  EXPECT_TRUE(Contains(unreadable, "weights.pt: not a readable torch archive")) << unreadable;
}

TEST_F(ModelIoTest, ArchitectureThatDoesNotMatchTheWeightsIsRefused) {
  const fs::path folder = SavedModel();  // width 2, levels 4
  const Json original = ReadJsonFile(folder / "model.json");

  Json wider = original;
  wider["architecture"]["width"] = 4;
  WriteJsonFile(folder / "model.json", wider, true);
  const std::string width = InputErrorMessage([&] { LoadModel(folder); });
  EXPECT_TRUE(Contains(width,
                       "weights.pt: tensor 'enc0.conv1.weight' has shape [2, 8, 3, 3], "
                       "expected [4, 8, 3, 3]"))
      << width;
  EXPECT_TRUE(Contains(width, "width 4")) << width;

  Json shallower = original;
  shallower["architecture"]["levels"] = 3;
  WriteJsonFile(folder / "model.json", shallower, true);
  const std::string levels = InputErrorMessage([&] { LoadModel(folder); });
  EXPECT_TRUE(Contains(levels, "weights.pt: ")) << levels;
  EXPECT_TRUE(Contains(levels, "enc4")) << levels;  // a layer the 3-level model lacks

  Json deeper = original;
  deeper["architecture"]["levels"] = 5;
  WriteJsonFile(folder / "model.json", deeper, true);
  const std::string deep = InputErrorMessage([&] { LoadModel(folder); });
  EXPECT_TRUE(Contains(deep, "lacks layer 'enc5'")) << deep;

  Json no_bn = original;
  no_bn["architecture"]["batch_norm"] = false;
  WriteJsonFile(folder / "model.json", no_bn, true);
  const std::string bn = InputErrorMessage([&] { LoadModel(folder); });
  EXPECT_TRUE(Contains(bn, "weights.pt: ")) << bn;
}

TEST_F(ModelIoTest, MalformedModelJsonNamesTheField) {
  const fs::path folder = SavedModel();
  const Json original = ReadJsonFile(folder / "model.json");
  const auto message_for = [&](const std::function<void(Json&)>& edit) {
    Json json = original;
    edit(json);
    WriteJsonFile(folder / "model.json", json, true);
    return InputErrorMessage([&] { LoadModel(folder); });
  };
  std::string m = message_for([](Json& j) { j["architecture"]["width"] = -3; });
  EXPECT_TRUE(Contains(m, "model.json: architecture.width: must be a positive integer")) << m;
  m = message_for([](Json& j) { j["normalization"]["depth_scale_m"] = 0; });
  EXPECT_TRUE(Contains(m, "normalization.depth_scale_m")) << m;
  m = message_for([](Json& j) { j["format"] = "something-else"; });
  EXPECT_TRUE(Contains(m, "model.json: format")) << m;
  m = message_for([](Json& j) { j["architecture"].erase("residual"); });
  EXPECT_TRUE(Contains(m, "missing field \"architecture.residual\"")) << m;
  WriteTestFile(folder / "model.json", "{\"format\": ");
  m = InputErrorMessage([&] { LoadModel(folder); });
  EXPECT_TRUE(Contains(m, "model.json")) << m;
}

// Models written before fill_within_mask existed keep the fill they were trained with.
TEST_F(ModelIoTest, TheDepthCorrectionTravelsWithTheWeights) {
  UNetOptions options;
  options.width = 2;
  options.depth_correction_cols = 5;
  options.depth_correction_rows = 4;
  UNet model = TrainedModel(options);
  model->set_depth_correction(0.003 * torch::randn({1, 1, 4, 5}));
  SaveModel(dir_ / "model", model, Json::object(), Json::object(), false);
  const Json json = ReadJsonFile(dir_ / "model" / "model.json");
  EXPECT_EQ(json["architecture"]["depth_correction"], (Json{{"cols", 5}, {"rows", 4}}));
  LoadedModel loaded = LoadModel(dir_ / "model");
  EXPECT_EQ(loaded.info.architecture, options);
  EXPECT_TRUE(torch::equal(loaded.model->depth_correction(), model->depth_correction()));
  EXPECT_TRUE(
      torch::equal(PredictDepth(loaded.model, input_, false), PredictDepth(model, input_, false)));
  // A model.json that lost the grid no longer matches its weights: refused, not ignored.
  Json without = json;
  without["architecture"].erase("depth_correction");
  WriteJsonFile(dir_ / "model" / "model.json", without, true);
  EXPECT_TRUE(Contains(InputErrorMessage([&] { LoadModel(dir_ / "model"); }), "depth_correction"));
}

TEST_F(ModelIoTest, AModelJsonWithoutFillWithinMaskReadsAsTheOldFill) {
  const fs::path folder = SavedModel();
  Json json = ReadJsonFile(folder / "model.json");
  EXPECT_TRUE(json["architecture"]["fill_within_mask"].get<bool>());  // new models
  EXPECT_TRUE(LoadModel(folder).info.architecture.fill_within_mask);
  json["architecture"].erase("fill_within_mask");
  WriteJsonFile(folder / "model.json", json, true);
  EXPECT_FALSE(LoadModel(folder).info.architecture.fill_within_mask);
}

TEST_F(ModelIoTest, Fnv1a64MatchesTheReferenceValues) {
  EXPECT_EQ(Fnv1a64Hex(""), "cbf29ce484222325");
  EXPECT_EQ(Fnv1a64Hex("a"), "af63dc4c8601ec8c");
}

}  // namespace
}  // namespace pairdepth
