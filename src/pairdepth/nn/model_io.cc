#include "pairdepth/nn/model_io.h"

#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

constexpr const char* kFormat = "pairdepth-model";
constexpr int kVersion = 1;
constexpr size_t kMaxWeightsBytes = size_t{4} << 30;

bool BoolField(const JsonField& field) {
  if (!field.value().is_boolean())
    field.Fail("expected true or false, got " + field.value().dump());
  return field.value().get<bool>();
}

// The first line of a c10::Error (the rest is a C++ stack trace).
std::string FirstLine(const std::string& text) {
  const size_t end = text.find('\n');
  return end == std::string::npos ? text : text.substr(0, end);
}

std::string ShapeString(const torch::Tensor& t) {
  std::ostringstream out;
  out << t.sizes();
  return out.str();
}

std::string ArchitectureString(const UNetOptions& o) {
  std::ostringstream out;
  out << "width " << o.width << ", levels " << o.levels << ", batch_norm "
      << (o.batch_norm ? "true" : "false");
  return out.str();
}

// Writes the module tree as nested archives, the layout torch::save(module) uses.
void SaveModuleTree(const torch::nn::Module& module, torch::serialize::OutputArchive& archive) {
  for (const auto& p : module.named_parameters(/*recurse=*/false)) {
    archive.write(p.key(), p.value().detach().to(torch::kCPU));
  }
  for (const auto& b : module.named_buffers(/*recurse=*/false)) {
    archive.write(b.key(), b.value().to(torch::kCPU), /*is_buffer=*/true);
  }
  for (const auto& child : module.named_children()) {
    torch::serialize::OutputArchive child_archive(archive.compilation_unit());
    SaveModuleTree(*child.value(), child_archive);
    archive.write(child.key(), child_archive);
  }
}

// torch's own Module::load resizes parameters to whatever the file holds; this one insists
// on the exact names and shapes the architecture has.
void LoadModuleTree(torch::nn::Module& module, torch::serialize::InputArchive& archive,
                    const std::string& prefix, const std::string& file,
                    const std::string& architecture) {
  std::set<std::string> expected;
  const auto fail = [&](const std::string& problem) {
    THROW_INPUT_ERROR << file << ": " << problem << " (model.json's architecture: " << architecture
                      << ")";
  };
  const auto load_tensor = [&](const std::string& name, torch::Tensor& target, bool is_buffer) {
    expected.insert(name);
    torch::Tensor stored;
    if (!archive.try_read(name, stored, is_buffer)) {
      fail("lacks tensor '" + prefix + name + "'");
    }
    if (stored.sizes() != target.sizes()) {
      fail("tensor '" + prefix + name + "' has shape " + ShapeString(stored) + ", expected " +
           ShapeString(target));
    }
    if (stored.scalar_type() != target.scalar_type()) {
      fail("tensor '" + prefix + name + "' has type " +
           std::string(c10::toString(stored.scalar_type())) + ", expected " +
           std::string(c10::toString(target.scalar_type())));
    }
    torch::NoGradGuard no_grad;
    target.copy_(stored);
  };
  for (auto& p : module.named_parameters(/*recurse=*/false)) load_tensor(p.key(), p.value(), false);
  for (auto& b : module.named_buffers(/*recurse=*/false)) load_tensor(b.key(), b.value(), true);
  for (const auto& child : module.named_children()) {
    expected.insert(child.key());
    torch::serialize::InputArchive child_archive;
    if (!archive.try_read(child.key(), child_archive)) {
      fail("lacks layer '" + prefix + child.key() + "'");
    }
    LoadModuleTree(*child.value(), child_archive, prefix + child.key() + ".", file, architecture);
  }
  for (const std::string& key : archive.keys()) {
    if (key == "training") continue;  // the jit module's own attribute
    if (expected.count(key) == 0) fail("holds '" + prefix + key + "', which the model lacks");
  }
}

}  // namespace

namespace {

// architecture.depth_correction {"cols", "rows"} of either network: written only when
// there is a grid; absent reads as none (every model written before it, and models trained
// without one).
void AddDepthCorrectionGrid(int cols, int rows, Json* architecture) {
  if (cols > 0) (*architecture)["depth_correction"] = {{"cols", cols}, {"rows", rows}};
}

void ReadDepthCorrectionGrid(const JsonField& architecture, int* cols, int* rows) {
  if (!architecture.Has("depth_correction")) return;
  const JsonField grid = architecture["depth_correction"];
  const long long c = grid["cols"].PositiveInteger(), r = grid["rows"].PositiveInteger();
  if (c > 1024) grid["cols"].Fail("must be at most 1024, got " + std::to_string(c));
  if (r > 1024) grid["rows"].Fail("must be at most 1024, got " + std::to_string(r));
  *cols = static_cast<int>(c);
  *rows = static_cast<int>(r);
}

}  // namespace

Json UNetOptionsToJson(const UNetOptions& options) {
  Json j{{"type", "unet"},
         {"input_channels", kUNetInputChannels},
         {"width", options.width},
         {"levels", options.levels},
         {"residual", options.residual},
         {"batch_norm", options.batch_norm},
         {"fill_holes", options.fill_holes},
         {"fill_within_mask", options.fill_within_mask}};
  AddDepthCorrectionGrid(options.depth_correction_cols, options.depth_correction_rows, &j);
  return j;
}

UNetOptions UNetOptionsFromJson(const JsonField& field) {
  if (field["type"].String() != "unet") {
    field["type"].Fail("unknown network type \"" + field["type"].String() +
                       "\", expected \"unet\"");
  }
  if (field["input_channels"].Integer() != kUNetInputChannels) {
    field["input_channels"].Fail("must be " + std::to_string(kUNetInputChannels) +
                                 " (colour, depth, depth validity, mask, XY)");
  }
  UNetOptions options;
  const long long width = field["width"].PositiveInteger();
  if (width > 512) field["width"].Fail("must be at most 512, got " + std::to_string(width));
  options.width = static_cast<int>(width);
  const long long levels = field["levels"].PositiveInteger();
  if (levels > 6) field["levels"].Fail("must be in [1, 6], got " + std::to_string(levels));
  options.levels = static_cast<int>(levels);
  options.residual = BoolField(field["residual"]);
  options.batch_norm = BoolField(field["batch_norm"]);
  options.fill_holes = BoolField(field["fill_holes"]);
  // Absent in models written before the option: their holes were filled ignoring the mask.
  options.fill_within_mask =
      field.Has("fill_within_mask") ? BoolField(field["fill_within_mask"]) : false;
  ReadDepthCorrectionGrid(field, &options.depth_correction_cols, &options.depth_correction_rows);
  return options;
}

Json InputNormalizationToJson(const InputNormalization& n) {
  return Json{{"depth_offset_m", n.depth_offset_m},
              {"depth_scale_m", n.depth_scale_m},
              {"color_mean_rgb", n.color_mean},
              {"color_std_rgb", n.color_std}};
}

InputNormalization InputNormalizationFromJson(const JsonField& field) {
  InputNormalization n;
  n.depth_offset_m = field["depth_offset_m"].FiniteDouble();
  n.depth_scale_m = field["depth_scale_m"].PositiveDouble();
  const std::vector<double> mean = field["color_mean_rgb"].FiniteDoubleArray(3);
  const std::vector<double> std_dev = field["color_std_rgb"].FiniteDoubleArray(3);
  for (int c = 0; c < 3; ++c) {
    n.color_mean[c] = mean[c];
    n.color_std[c] = std_dev[c];
    if (!(std_dev[c] > 0.0)) field["color_std_rgb"][c].Fail("must be > 0");
  }
  return n;
}

namespace {

ModelRecord WriteModelFolder(const fs::path& folder, const torch::nn::Module& module,
                             const Json& architecture, const InputNormalization& normalization,
                             const Json& training, const Json& metrics, bool overwrite) {
  std::error_code ec;
  if (fs::exists(folder, ec) && !fs::is_directory(folder, ec)) {
    THROW_INPUT_ERROR << folder.string() << " exists and is not a folder";
  }
  const fs::path json_path = folder / kModelJsonFile;
  const fs::path weights_path = folder / kModelWeightsFile;
  CheckOutputPathFree(json_path, overwrite);
  CheckOutputPathFree(weights_path, overwrite);
  fs::create_directories(folder, ec);
  if (ec) {
    THROW_INPUT_ERROR << folder.string() << ": cannot create folder (" << ec.message() << ")";
  }

  torch::serialize::OutputArchive archive;
  SaveModuleTree(module, archive);
  std::ostringstream stream;
  archive.save_to(stream);
  const std::string bytes = stream.str();

  ModelRecord r;
  r.normalization = normalization;
  r.training = training.is_null() ? Json::object() : training;
  r.metrics = metrics.is_null() ? Json::object() : metrics;
  r.weights_bytes = static_cast<int64_t>(bytes.size());
  r.weights_fnv1a64 = Fnv1a64Hex(bytes);
  for (const auto& p : module.parameters()) r.parameter_count += p.numel();

  const Json json{{"format", kFormat},
                  {"version", kVersion},
                  {"architecture", architecture},
                  {"normalization", InputNormalizationToJson(normalization)},
                  {"weights",
                   {{"file", kModelWeightsFile},
                    {"bytes", r.weights_bytes},
                    {"fnv1a64", r.weights_fnv1a64},
                    {"parameters", r.parameter_count}}},
                  {"training", r.training},
                  {"metrics", r.metrics}};
  // Weights first: model.json, renamed last, only ever describes weights that are in place.
  WriteFileAtomic(weights_path, bytes, /*overwrite=*/true);
  WriteJsonFile(json_path, json, /*overwrite=*/true);
  return r;
}

// Reads folder/model.json and checks its format and version.
Json ReadModelJson(const fs::path& folder) {
  std::error_code ec;
  if (!fs::exists(folder, ec)) {
    THROW_INPUT_ERROR << folder.string() << ": model folder does not exist";
  }
  if (!fs::is_directory(folder, ec)) {
    THROW_INPUT_ERROR << folder.string() << ": is a file; a model is a folder holding "
                      << kModelJsonFile << " and " << kModelWeightsFile;
  }
  const fs::path json_path = folder / kModelJsonFile;
  if (!fs::exists(json_path, ec)) {
    THROW_INPUT_ERROR << json_path.string() << ": file does not exist (not a model folder?)";
  }
  Json json = ReadJsonFile(json_path);
  const JsonField root(json_path.string(), &json);
  if (!json.is_object()) root.Fail("expected a JSON object");
  if (root["format"].String() != kFormat) {
    root["format"].Fail("expected \"" + std::string(kFormat) + "\", got \"" +
                        root["format"].String() + "\"");
  }
  if (root["version"].Integer() != kVersion) {
    root["version"].Fail("unsupported version " + root["version"].value().dump() +
                         " (this build reads version " + std::to_string(kVersion) + ")");
  }
  return json;
}

ModelRecord ReadModelRecord(const JsonField& root) {
  ModelRecord r;
  r.normalization = InputNormalizationFromJson(root["normalization"]);
  const JsonField weights = root["weights"];
  if (weights["file"].String() != kModelWeightsFile) {
    weights["file"].Fail("expected \"" + std::string(kModelWeightsFile) + "\"");
  }
  r.weights_bytes = weights["bytes"].PositiveInteger();
  r.weights_fnv1a64 = weights["fnv1a64"].String();
  r.parameter_count = weights["parameters"].Integer();
  if (root.Has("training")) r.training = root["training"].value();
  if (root.Has("metrics")) r.metrics = root["metrics"].value();
  return r;
}

// Loads folder/weights.pt into `module`, checking size and checksum against the record and
// every tensor's name and shape against the module.
void LoadWeights(const fs::path& folder, const ModelRecord& record, torch::nn::Module& module,
                 const std::string& architecture) {
  const fs::path weights_path = folder / kModelWeightsFile;
  const std::string file = weights_path.string();
  const std::string bytes = ReadTextFile(weights_path, kMaxWeightsBytes);
  if (static_cast<int64_t>(bytes.size()) != record.weights_bytes) {
    THROW_INPUT_ERROR << file << ": is " << bytes.size() << " bytes but " << kModelJsonFile
                      << " says " << record.weights_bytes
                      << " (truncated, or not the weights this model.json was written with)";
  }
  if (Fnv1a64Hex(bytes) != record.weights_fnv1a64) {
    THROW_INPUT_ERROR << file << ": checksum " << Fnv1a64Hex(bytes) << " differs from "
                      << kModelJsonFile << "'s " << record.weights_fnv1a64
                      << " (corrupt, or not the weights this model.json was written with)";
  }
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(bytes.data(), bytes.size(), torch::kCPU);
  } catch (const c10::Error& error) {
    THROW_INPUT_ERROR << file << ": not a readable torch archive (" << FirstLine(error.what())
                      << ")";
  }
  try {
    LoadModuleTree(module, archive, "", file, architecture);
  } catch (const c10::Error& error) {
    THROW_INPUT_ERROR << file << ": cannot read the weights (" << FirstLine(error.what()) << ")";
  }
}

std::string TemporalArchitectureString(const TemporalUNetOptions& o) {
  std::ostringstream out;
  out << "temporal, width " << o.width << ", levels " << o.levels
      << (o.previous_inputs ? ", previous-frame inputs" : "");
  return out.str();
}

}  // namespace

ModelInfo SaveModel(const fs::path& folder, UNet& model, const Json& training, const Json& metrics,
                    bool overwrite) {
  THROW_CHECK(!model.is_empty());
  ModelInfo info;
  static_cast<ModelRecord&>(info) =
      WriteModelFolder(folder, *model, UNetOptionsToJson(model->options()), model->normalization(),
                       training, metrics, overwrite);
  info.architecture = model->options();
  return info;
}

std::string ReadModelType(const fs::path& folder) {
  const Json json = ReadModelJson(folder);
  const JsonField root((folder / kModelJsonFile).string(), &json);
  return root["architecture"]["type"].String();
}

ModelInfo ReadModelInfo(const fs::path& folder) {
  const Json json = ReadModelJson(folder);
  const JsonField root((folder / kModelJsonFile).string(), &json);
  ModelInfo info;
  info.architecture = UNetOptionsFromJson(root["architecture"]);
  static_cast<ModelRecord&>(info) = ReadModelRecord(root);
  return info;
}

LoadedModel LoadModel(const fs::path& folder, const torch::Device& device) {
  LoadedModel loaded;
  loaded.info = ReadModelInfo(folder);
  const ModelInfo& info = loaded.info;
  loaded.model = UNet(info.architecture, info.normalization);
  LoadWeights(folder, info, *loaded.model, ArchitectureString(info.architecture));
  loaded.model->to(device);
  loaded.model->eval();
  return loaded;
}

Json TemporalUNetOptionsToJson(const TemporalUNetOptions& options) {
  Json j{{"type", kTemporalModelType},   {"input_channels", options.InputChannels()},
         {"width", options.width},       {"levels", options.levels},
         {"residual", options.residual}, {"previous_inputs", options.previous_inputs}};
  AddDepthCorrectionGrid(options.depth_correction_cols, options.depth_correction_rows, &j);
  return j;
}

TemporalUNetOptions TemporalUNetOptionsFromJson(const JsonField& field) {
  if (field["type"].String() != kTemporalModelType) {
    field["type"].Fail("network type \"" + field["type"].String() + "\", expected \"" +
                       kTemporalModelType + "\" (the second-level temporal model)");
  }
  TemporalUNetOptions options;
  // Written before channels 9-10 existed: without them.
  options.previous_inputs = field.Has("previous_inputs") && BoolField(field["previous_inputs"]);
  if (field["input_channels"].Integer() != options.InputChannels()) {
    field["input_channels"].Fail(
        "must be " + std::to_string(options.InputChannels()) +
        (options.previous_inputs ? " (the UNet's 8, the first-level prediction and its two changes)"
                                 : " (the UNet's 8 and the first-level prediction)"));
  }
  const long long width = field["width"].PositiveInteger();
  if (width > 256) field["width"].Fail("must be at most 256, got " + std::to_string(width));
  options.width = static_cast<int>(width);
  const long long levels = field["levels"].PositiveInteger();
  if (levels > 6) field["levels"].Fail("must be in [1, 6], got " + std::to_string(levels));
  options.levels = static_cast<int>(levels);
  options.residual = BoolField(field["residual"]);
  ReadDepthCorrectionGrid(field, &options.depth_correction_cols, &options.depth_correction_rows);
  return options;
}

TemporalModelInfo SaveTemporalModel(const fs::path& folder, TemporalUNet& model,
                                    const Json& training, const Json& metrics, bool overwrite) {
  THROW_CHECK(!model.is_empty());
  TemporalModelInfo info;
  static_cast<ModelRecord&>(info) =
      WriteModelFolder(folder, *model, TemporalUNetOptionsToJson(model->options()),
                       model->normalization(), training, metrics, overwrite);
  info.architecture = model->options();
  return info;
}

TemporalModelInfo ReadTemporalModelInfo(const fs::path& folder) {
  const Json json = ReadModelJson(folder);
  const JsonField root((folder / kModelJsonFile).string(), &json);
  TemporalModelInfo info;
  info.architecture = TemporalUNetOptionsFromJson(root["architecture"]);
  static_cast<ModelRecord&>(info) = ReadModelRecord(root);
  return info;
}

LoadedTemporalModel LoadTemporalModel(const fs::path& folder, const torch::Device& device) {
  LoadedTemporalModel loaded;
  loaded.info = ReadTemporalModelInfo(folder);
  loaded.model = TemporalUNet(loaded.info.architecture, loaded.info.normalization);
  LoadWeights(folder, loaded.info, *loaded.model,
              TemporalArchitectureString(loaded.info.architecture));
  loaded.model->to(device);
  loaded.model->eval();
  return loaded;
}

}  // namespace pairdepth
