#include "pairdepth/train/stacking.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <set>
#include <system_error>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/nn/model_io.h"
#include "pairdepth/nn/unet.h"
#include "pairdepth/train/process_group.h"
#include "pairdepth/train/training_core.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/timer.h"

namespace pairdepth {

namespace fs = std::filesystem;

namespace {

// One first-level member: what it trains on and the fold it predicts (paper Fig. 4).
struct Member {
  const char* name;
  std::vector<Fold> trains_on;
  Fold predicts;
};

const std::vector<Member>& Members() {
  static const std::vector<Member> members = {{kStackU1, {Fold::kP1}, Fold::kP2},
                                              {kStackU2, {Fold::kP2}, Fold::kP1},
                                              {kStackU, {Fold::kP1, Fold::kP2}, Fold::kTest}};
  return members;
}

std::string AbsoluteString(const fs::path& path) {
  return fs::absolute(path).lexically_normal().string();
}

// "P1: [seq000], P2: [], Ptest: [seq001]".
std::string DescribeFolds(const DatasetManifest& manifest) {
  std::string out;
  for (Fold fold : {Fold::kP1, Fold::kP2, Fold::kTest}) {
    std::string names;
    for (const DatasetSequence& s : manifest.sequences) {
      if (s.fold == fold) names += (names.empty() ? "" : ", ") + s.name;
    }
    out += (out.empty() ? "" : ", ") + FoldName(fold) + ": [" + names + "]";
  }
  return out;
}

// Whether the finished model folder `out` was trained by TrainUNet on `dataset` with `o`
// (model.json's training section; an unreadable folder does not match).
bool MemberMatches(const fs::path& out, const std::string& dataset, const TrainOptions& o) {
  ModelInfo info;
  try {
    info = ReadModelInfo(out);
  } catch (const InputError&) {
    return false;
  }
  return info.training.is_object() && info.training.value("dataset", std::string()) == dataset &&
         info.training.contains("options") && info.training["options"] == o.ToJson();
}

// Metres -> the sequence's uint16 unit; what is not finite, not positive or does not fit
// 16 bits becomes 0 (none).
cv::Mat PredictionToUnits(const cv::Mat& depth_m, double depth_unit_m) {
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  cv::Mat units(depth_m.size(), CV_16UC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* in = depth_m.ptr<float>(y);
    uint16_t* out = units.ptr<uint16_t>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      const double d = in[x];
      const double r = std::isfinite(d) && d > 0.0 ? std::round(d / depth_unit_m) : 0.0;
      out[x] = r <= 65535.0 ? static_cast<uint16_t>(r) : 0;
    }
  }
  return units;
}

// Sets `o` (options for TrainUNet) for training `member` into `out`: false when `out` is
// that member trained already with this dataset and these options (skipped). A finished
// member of other inputs is retrained only with force; an unfinished "<out>.partial" of the
// same key is resumed, one without a key started over, one of another key started over
// only with force (InputError naming the folder otherwise).
bool PlanMember(const Member& member, const fs::path& dataset, const fs::path& out,
                const TrainOptions& options, TrainOptions* o) {
  *o = options;
  o->folds = member.trains_on;
  o->force = false;
  o->resume = false;
  std::error_code ec;
  if (fs::exists(out, ec)) {
    if (MemberMatches(out, AbsoluteString(dataset), *o)) return false;
    if (!options.force) {
      THROW_INPUT_ERROR << out.string()
                        << " was trained on another dataset or with other options; pass --force "
                           "to retrain it";
    }
    o->force = true;  // TrainUNet replaces it when done
  }
  switch (ResumableDirectory::Inspect(out, TrainRunKey(dataset, *o))) {
    case Leftover::kNone:
      break;
    case Leftover::kNoKey:
      o->force = true;  // not a run this trainer can continue: nothing to keep
      break;
    case Leftover::kSameKey:
      o->resume = true;
      break;
    case Leftover::kOtherKey:
      if (!options.force) {
        THROW_INPUT_ERROR << ResumableDirectory::PartialPath(out).string()
                          << " holds an unfinished run with another dataset or options; rerun "
                             "with the same ones, or pass --force to start it over";
      }
      o->force = true;  // another run's leftovers: start over
      break;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// Predicting

// The members' record for the manifest's first_level section, after checking that each
// exists and did not train on a sequence it predicts (its model.json training.sequences).
// InputError naming the member's model.json otherwise.
Json FirstLevelRecord(const fs::path& models, const DatasetManifest& manifest,
                      const fs::path& manifest_path) {
  Json models_json = Json::object(), predicts = Json::object();
  std::error_code ec;
  for (const Member& member : Members()) {
    const fs::path folder = models / member.name;
    const fs::path model_json = folder / kModelJsonFile;
    if (!fs::is_regular_file(model_json, ec)) {
      THROW_INPUT_ERROR << folder.string()
                        << ": no trained model; train the first-level stack first (stage unets)";
    }
    const ModelInfo info = ReadModelInfo(folder);
    if (!info.training.is_object() || !info.training.contains("sequences") ||
        !info.training["sequences"].is_array()) {
      THROW_INPUT_ERROR << model_json.string()
                        << ": training.sequences: missing; cannot tell which sequences "
                        << member.name << " saw (not a model made by pairdepth train?)";
    }
    std::set<std::string> seen;
    for (const Json& name : info.training["sequences"]) {
      if (!name.is_string())
        THROW_INPUT_ERROR << model_json.string() << ": training.sequences: expected names";
      seen.insert(name.get<std::string>());
    }
    for (const DatasetSequence& s : manifest.sequences) {
      if (s.fold == member.predicts && seen.count(s.name)) {
        THROW_INPUT_ERROR << model_json.string() << ": " << member.name << " trained on sequence "
                          << s.name << ", which it would predict (fold " << FoldName(s.fold)
                          << " of " << manifest_path.string()
                          << "); its predictions would not be out-of-fold. Retrain the stack on "
                             "this dataset";
      }
    }
    Json folds = Json::array();
    if (info.training.contains("options") && info.training["options"].is_object() &&
        info.training["options"].contains("folds")) {
      folds = info.training["options"]["folds"];
    }
    models_json[member.name] = {{"weights_fnv1a64", info.weights_fnv1a64},
                                {"sequences", info.training["sequences"]},
                                {"folds", folds}};
    predicts[FoldName(member.predicts)] = member.name;
  }
  return {{"stack", AbsoluteString(models)}, {"models", models_json}, {"predicts", predicts}};
}

// Whether the manifest's first_level section names the same members (weights checksums)
// as `record`.
bool SameMembers(const Json& recorded, const Json& record) {
  if (!recorded.contains("models") || !recorded["models"].is_object()) return false;
  const Json& m = recorded["models"];
  for (const Member& member : Members()) {
    const bool same = m.contains(member.name) && m[member.name].is_object() &&
                      m[member.name].value("weights_fnv1a64", std::string()) ==
                          record["models"][member.name]["weights_fnv1a64"].get<std::string>();
    if (!same) return false;
  }
  return true;
}

// Predictions the manifest records from other members: an InputError unless force; with
// force they are forgotten (manifest.json rewritten) before any of their files is
// overwritten, so a kill part-way leaves a manifest with no predictions rather than one
// naming files of mixed origin.
void DropPredictionsOfOtherModels(const fs::path& models, const fs::path& manifest_path,
                                  const Json& record, bool force, DatasetManifest* manifest) {
  if (manifest->first_level.is_null() || SameMembers(manifest->first_level, record)) return;
  if (!force) {
    THROW_INPUT_ERROR << manifest_path.string()
                      << ": the dataset's first-level predictions were made by other models "
                         "than those in "
                      << models.string() << "; pass --force to replace them";
  }
  manifest->first_level = Json();
  for (DatasetSample& s : manifest->samples) {
    s.first_level_depth.clear();
    s.first_level_model.clear();
  }
  WriteJsonFile(manifest_path, ManifestToJson(*manifest), true);
}

// The samples of the fold `member` predicts that have no prediction yet; `skipped` counts
// the others (made by these members already).
std::vector<DatasetSample*> SamplesToPredict(const Member& member, DatasetManifest* manifest,
                                             size_t* skipped) {
  std::vector<DatasetSample*> todo;
  for (DatasetSample& s : manifest->samples) {
    if (s.fold != member.predicts) continue;
    if (!s.first_level_depth.empty()) {
      ++*skipped;
      continue;
    }
    todo.push_back(&s);
  }
  return todo;
}

// DATASET/<sequence>/first_level/ for every sequence of `todo`.
void CreateFirstLevelFolders(const fs::path& dataset, const std::vector<DatasetSample*>& todo) {
  std::set<std::string> sequences;
  for (const DatasetSample* s : todo) sequences.insert(s->sequence);
  std::error_code ec;
  for (const std::string& seq : sequences) {
    fs::create_directories(dataset / seq / "first_level", ec);
    if (ec) {
      THROW_INPUT_ERROR << (dataset / seq / "first_level").string() << ": cannot create folder ("
                        << ec.message() << ")";
    }
  }
}

// Where a sample's first-level prediction goes, relative to the dataset.
std::string FirstLevelPath(const DatasetSample& s) {
  return s.sequence + "/first_level/" + fs::path(s.lq_depth).stem().string() + ".png";
}

// Predicts `samples` with `model` and writes each prediction beside its sample. Decoding and
// encoding run on the thread pool; the network uses torch's own threads.
void PredictSamples(const fs::path& dataset, const DatasetManifest& manifest, UNet& model,
                    const torch::Device& device, const std::vector<DatasetSample*>& samples) {
  const size_t n = samples.size();
  std::vector<UNetInput> inputs(n);
  ParallelFor(0, n, [&](size_t k) {
    const SampleImages im = LoadSample(dataset, manifest, *samples[k]);
    inputs[k] = UNetInputFromMats(im.lq_color, im.lq_depth_m, im.mask);
  });
  std::vector<cv::Mat> predictions(n);
  for (size_t k = 0; k < n; ++k) {
    predictions[k] =
        DepthTensorToMat(PredictDepth(model, inputs[k].To(device), false).to(torch::kCPU));
  }
  ParallelFor(0, n, [&](size_t k) {
    DatasetSample& s = *samples[k];
    WriteDepthPng16(dataset / FirstLevelPath(s),
                    PredictionToUnits(predictions[k], manifest.Sequence(s.sequence).depth_unit_m),
                    true);
  });
}

// `member`'s predictions of its fold's samples that have none yet, in chunks of
// 2 × the pool's threads: of those, every `ranks`-th from `rank` (data-parallel: the other
// ranks write the others). All of them are recorded in `manifest`'s sample fields. Returns
// how many there were.
size_t PredictMember(const Member& member, const fs::path& dataset, const fs::path& models,
                     const torch::Device& device, DatasetManifest* manifest, PredictReport* report,
                     size_t rank, size_t ranks) {
  const std::vector<DatasetSample*> all = SamplesToPredict(member, manifest, &report->skipped);
  if (all.empty()) return 0;
  std::vector<DatasetSample*> todo;
  for (size_t k = rank; k < all.size(); k += ranks) todo.push_back(all[k]);
  spdlog::info("stacking: {} predicts {} ({} samples)", member.name, FoldName(member.predicts),
               todo.size());
  LoadedModel model = LoadModel(models / member.name, device);
  CreateFirstLevelFolders(dataset, todo);
  ScopedProgressPrefix prefix(ProgressPrefix() + "[" + member.name + "] ");
  ProgressBar bar("predict", todo.size(), "frames");
  const size_t chunk = static_cast<size_t>(std::max(1, GetNumThreads())) * 2;
  for (size_t begin = 0; begin < todo.size(); begin += chunk) {
    const size_t n = std::min(chunk, todo.size() - begin);
    const std::vector<DatasetSample*> samples(todo.begin() + begin, todo.begin() + begin + n);
    PredictSamples(dataset, *manifest, model.model, device, samples);
    bar.Advance(n);
  }
  for (DatasetSample* s : all) {
    s->first_level_depth = FirstLevelPath(*s);
    s->first_level_model = member.name;
  }
  return all.size();
}

}  // namespace

FirstLevelReport TrainFirstLevel(const fs::path& dataset, const fs::path& models,
                                 const TrainOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const DatasetManifest manifest = ReadManifest(dataset);
  size_t p1 = 0, p2 = 0;
  for (const DatasetSequence& s : manifest.sequences) {
    p1 += s.fold == Fold::kP1;
    p2 += s.fold == Fold::kP2;
  }
  if (p1 == 0 || p2 == 0) {
    THROW_INPUT_ERROR << (dataset / "manifest.json").string()
                      << ": out-of-fold stacking needs at least one sequence in each of P1 and P2 "
                         "(the dataset's folds: "
                      << DescribeFolds(manifest) << "); build the dataset from more sequences";
  }
  std::error_code ec;
  fs::create_directories(models, ec);
  if (ec) THROW_INPUT_ERROR << models.string() << ": cannot create folder (" << ec.message() << ")";

  FirstLevelReport report;
  int member_index = 0;
  for (const Member& member : Members()) {
    const fs::path out = models / member.name;
    TrainOptions o;
    const bool planned = PlanMember(member, dataset, out, options, &o);
    // Data-parallel: each member's group on its own port (MASTER_PORT, +1, +2), so that no
    // rank can join the group of the member before.
    o.distributed.master_port += member_index++;
    if (!planned) {
      spdlog::info("stacking: {} is trained already ({})", member.name, out.string());
      report.skipped.push_back(member.name);
      continue;
    }
    spdlog::info("stacking: training {} on {} -> {}{}", member.name,
                 member.trains_on.size() == 1 ? FoldName(member.trains_on[0]) : "P1+P2",
                 out.string(), o.resume ? " (resuming)" : "");
    ScopedProgressPrefix prefix(ProgressPrefix() + "[" + member.name + "] ");
    const TrainReport r = TrainUNet(dataset, out, o);
    if (!r.complete) break;  // stopped as by a kill: the next call resumes this member
    report.trained.push_back(member.name);
  }
  report.seconds = SecondsSince(start);
  return report;
}

PredictReport PredictFirstLevel(const fs::path& dataset, const fs::path& models,
                                const PredictOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  if (options.device != "cpu" && options.device != "cuda") {
    THROW_INPUT_ERROR << "--device '" << options.device << "': expected cpu or cuda";
  }
  const torch::Device device = TrainingDevice(options.device);
  const fs::path manifest_path = dataset / "manifest.json";
  DatasetManifest manifest = ReadManifest(dataset);
  // The members, and the out-of-fold check, before anything is written.
  const Json first_level = FirstLevelRecord(models, manifest, manifest_path);
  const std::unique_ptr<ProcessGroup> group = ProcessGroup::Join(options.distributed, device);
  const bool root = group == nullptr || group->rank() == 0;
  if (root)
    DropPredictionsOfOtherModels(models, manifest_path, first_level, options.force, &manifest);
  if (group != nullptr) {
    group->Barrier();  // rank 0's manifest, without other models' predictions, for every rank
    if (!root) manifest = ReadManifest(dataset);
  }

  PredictReport report;
  const size_t rank = group == nullptr ? 0 : static_cast<size_t>(group->rank());
  const size_t ranks = group == nullptr ? 1 : static_cast<size_t>(group->size());
  for (const Member& member : Members()) {
    report.predicted +=
        PredictMember(member, dataset, models, device, &manifest, &report, rank, ranks);
  }
  if (group != nullptr) group->Barrier();  // every rank's files are written
  // Files first, manifest.json last (atomically), so a kill leaves the old manifest valid;
  // with nothing new, manifest.json is left as it is.
  if (root && (report.predicted > 0 || manifest.first_level.is_null())) {
    manifest.first_level = first_level;
    WriteJsonFile(manifest_path, ManifestToJson(manifest), true);
  }
  if (group != nullptr) group->Barrier();  // the next stage reads the manifest
  report.seconds = SecondsSince(start);
  return report;
}

}  // namespace pairdepth
