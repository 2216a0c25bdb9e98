// manifest.json: writing, reading with validation, loading samples, the contact sheet.

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <set>
#include <system_error>

#include "pairdepth/dataset/dataset.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/visualize.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace pairdepth {

namespace fs = std::filesystem;

const DatasetSequence& DatasetManifest::Sequence(const std::string& name) const {
  for (const DatasetSequence& s : sequences) {
    if (s.name == name) return s;
  }
  THROW_CHECK_MSG(false, "no sequence '" << name << "' in the dataset");
  return sequences.front();
}

std::vector<const DatasetSample*> DatasetManifest::SamplesIn(const std::vector<Fold>& folds) const {
  std::vector<const DatasetSample*> out;
  for (const DatasetSample& s : samples) {
    if (std::find(folds.begin(), folds.end(), s.fold) != folds.end()) out.push_back(&s);
  }
  return out;
}

namespace {

std::string RelativePathField(const JsonField& field, const fs::path& dir) {
  const std::string value = field.String();
  const std::string problem = CheckRelativePath(value);
  if (!problem.empty()) field.Fail(problem);
  std::error_code ec;
  if (!fs::is_regular_file(dir / value, ec))
    field.Fail("file " + (dir / value).string() + " not found");
  return value;
}

}  // namespace

DatasetSample ParseSampleJson(const JsonField& s, const fs::path& dataset_dir) {
  DatasetSample d;
  d.sequence = s["sequence"].String();
  d.fold = ParseFoldName(s["fold"].String());
  d.lq_frame = static_cast<size_t>(s["lq_frame"].Integer());
  d.lq_index = s["lq_index"].Integer();
  d.hq_index = s["hq_index"].Integer();
  d.lq_timestamp_s = s["lq_timestamp_s"].FiniteDouble();
  d.dt_s = s["dt_s"].FiniteDouble();
  if (s.Has("hq_index2")) {
    d.hq_index2 = s["hq_index2"].Integer();
    d.hq_weight2 = s["hq_weight2"].FiniteDouble();
    if (!(d.hq_weight2 >= 0.0 && d.hq_weight2 <= 1.0)) s["hq_weight2"].Fail("need 0..1");
  }
  d.lq_color = RelativePathField(s["lq_color"], dataset_dir);
  d.lq_depth = RelativePathField(s["lq_depth"], dataset_dir);
  d.target_depth = RelativePathField(s["target_depth"], dataset_dir);
  d.target_color = RelativePathField(s["target_color"], dataset_dir);
  d.mask = RelativePathField(s["mask"], dataset_dir);
  d.mask_share = s["mask_share"].FiniteDouble();
  d.target_valid_share = s["target_valid_share"].FiniteDouble();
  if (s.Has("lq_compared_pixels") || s.Has("lq_disagreeing_pixels")) {
    const long long compared = s["lq_compared_pixels"].Integer();
    const long long disagreeing = s["lq_disagreeing_pixels"].Integer();
    if (compared < 0 || disagreeing < 0 || disagreeing > compared) {
      s["lq_disagreeing_pixels"].Fail("need 0 <= lq_disagreeing_pixels <= lq_compared_pixels");
    }
    d.lq_compared_pixels = static_cast<size_t>(compared);
    d.lq_disagreeing_pixels = static_cast<size_t>(disagreeing);
  }
  const bool has_depth = s.Has("first_level_depth"), has_model = s.Has("first_level_model");
  if (has_depth != has_model) {
    s[has_depth ? "first_level_depth" : "first_level_model"].Fail(
        "first_level_depth and first_level_model go together");
  }
  if (has_depth) {
    d.first_level_depth = RelativePathField(s["first_level_depth"], dataset_dir);
    d.first_level_model = s["first_level_model"].String();
    if (d.first_level_model != "U1" && d.first_level_model != "U2" && d.first_level_model != "U") {
      s["first_level_model"].Fail("expected U1, U2 or U");
    }
  }
  return d;
}

Json SampleToJson(const DatasetSample& s) {
  Json j = {{"sequence", s.sequence},
            {"fold", FoldName(s.fold)},
            {"lq_frame", s.lq_frame},
            {"lq_index", s.lq_index},
            {"hq_index", s.hq_index},
            {"lq_timestamp_s", s.lq_timestamp_s},
            {"dt_s", s.dt_s},
            {"lq_color", s.lq_color},
            {"lq_depth", s.lq_depth},
            {"target_depth", s.target_depth},
            {"target_color", s.target_color},
            {"mask", s.mask},
            {"mask_share", s.mask_share},
            {"target_valid_share", s.target_valid_share},
            {"lq_compared_pixels", s.lq_compared_pixels},
            {"lq_disagreeing_pixels", s.lq_disagreeing_pixels}};
  if (s.hq_index2 >= 0) {
    j["hq_index2"] = s.hq_index2;
    j["hq_weight2"] = s.hq_weight2;
  }
  THROW_CHECK_EQ(s.first_level_depth.empty(), s.first_level_model.empty());
  if (!s.first_level_depth.empty()) {
    j["first_level_depth"] = s.first_level_depth;
    j["first_level_model"] = s.first_level_model;
  }
  return j;
}

Json ManifestToJson(const DatasetManifest& m) {
  Json sequences = Json::array();
  Json folds = {{"P1", Json::array()}, {"P2", Json::array()}, {"Ptest", Json::array()}};
  for (const DatasetSequence& s : m.sequences) {
    sequences.push_back({{"name", s.name},
                         {"fold", FoldName(s.fold)},
                         {"lq", s.lq_path},
                         {"hq", s.hq_path},
                         {"alignment", s.alignment_path},
                         {"mask_dir", s.mask_dir},
                         {"time_offset_s", s.time_offset_s},
                         {"lq_from_hq", Rigid3dToJson(s.lq_from_hq)},
                         {"lq_frames", s.lq_frames},
                         {"samples", s.samples},
                         {"over_gap", s.over_gap},
                         {"lq_camera", CameraToJson(s.lq_camera)},
                         {"depth_unit_m", s.depth_unit_m},
                         {"target_check",
                          {{"lq_compared_pixels", s.lq_compared_pixels},
                           {"lq_disagreeing_pixels", s.lq_disagreeing_pixels},
                           {"disagreeing_share", s.DisagreeingShare()}}}});
    folds[FoldName(s.fold)].push_back(s.name);
  }
  Json samples = Json::array();
  for (const DatasetSample& s : m.samples) samples.push_back(SampleToJson(s));
  Json root = {{"format", kDatasetFormatName},
               {"version", kDatasetFormatVersion},
               {"max_gap_s", m.max_gap_s},
               {"mask_source", m.mask_source},
               {"folds", folds},
               {"sequences", sequences},
               {"options", m.options},
               {"samples", samples}};
  if (!m.first_level.is_null()) root["first_level"] = m.first_level;
  return root;
}

DatasetManifest ReadManifest(const fs::path& dataset_dir) {
  const fs::path path = dataset_dir / "manifest.json";
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    THROW_INPUT_ERROR << path.string() << ": not found (is " << dataset_dir.string()
                      << " a dataset made by pairdepth build-dataset?)";
  }
  const Json root = ReadJsonFile(path);
  const JsonField f(path.string(), &root);
  if (f["format"].String() != kDatasetFormatName) {
    f["format"].Fail(std::string("expected \"") + kDatasetFormatName + "\"");
  }
  if (f["version"].Integer() != kDatasetFormatVersion) {
    f["version"].Fail("unsupported version (this build reads version " +
                      std::to_string(kDatasetFormatVersion) + ")");
  }
  DatasetManifest m;
  m.max_gap_s = f["max_gap_s"].FiniteDouble();
  m.mask_source = f["mask_source"].String();
  if (f.Has("options")) m.options = f["options"].value();
  if (f.Has("first_level") && !f["first_level"].IsNull()) {
    if (!f["first_level"].value().is_object()) f["first_level"].Fail("expected an object");
    m.first_level = f["first_level"].value();
  }
  const JsonField seqs = f["sequences"];
  std::set<std::string> names;
  for (size_t k = 0; k < seqs.ArraySize(); ++k) {
    const JsonField s = seqs[k];
    DatasetSequence q;
    q.name = s["name"].String();
    if (q.name.empty() || !names.insert(q.name).second) s["name"].Fail("empty or repeated name");
    q.fold = ParseFoldName(s["fold"].String());
    q.lq_path = s["lq"].String();
    q.hq_path = s["hq"].String();
    q.alignment_path = s["alignment"].String();
    q.mask_dir = s.Has("mask_dir") ? s["mask_dir"].String() : "";
    q.time_offset_s = s["time_offset_s"].FiniteDouble();
    q.lq_from_hq = ParseRigid3dJson(s["lq_from_hq"]);
    q.lq_frames = static_cast<size_t>(s["lq_frames"].Integer());
    q.samples = static_cast<size_t>(s["samples"].Integer());
    q.over_gap = static_cast<size_t>(s["over_gap"].Integer());
    q.lq_camera = ParseCameraJson(s["lq_camera"]);
    q.depth_unit_m = s["depth_unit_m"].PositiveDouble();
    // (target_check is the samples' sum, recomputed below.)
    m.sequences.push_back(std::move(q));
  }
  const JsonField samples = f["samples"];
  for (size_t k = 0; k < samples.ArraySize(); ++k) {
    const JsonField s = samples[k];
    DatasetSample d = ParseSampleJson(s, dataset_dir);
    if (!names.count(d.sequence)) s["sequence"].Fail("not one of the manifest's sequences");
    if (d.fold != m.Sequence(d.sequence).fold) s["fold"].Fail("differs from its sequence's fold");
    if (!d.first_level_depth.empty() && m.first_level.is_null()) {
      s["first_level_depth"].Fail("the manifest has no first_level section naming its models");
    }
    for (DatasetSequence& q : m.sequences) {
      if (q.name != d.sequence) continue;
      q.lq_compared_pixels += d.lq_compared_pixels;
      q.lq_disagreeing_pixels += d.lq_disagreeing_pixels;
    }
    m.samples.push_back(std::move(d));
  }
  return m;
}

SampleImages LoadSample(const fs::path& dir, const DatasetManifest& manifest,
                        const DatasetSample& sample) {
  const DatasetSequence& seq = manifest.Sequence(sample.sequence);
  const cv::Size size(seq.lq_camera.width, seq.lq_camera.height);
  SampleImages images;
  images.lq_color = ReadColorImage(dir / sample.lq_color);
  images.lq_depth_m = ReadDepthMeters(dir / sample.lq_depth, seq.depth_unit_m);
  images.target_depth_m = ReadDepthMeters(dir / sample.target_depth, seq.depth_unit_m);
  images.target_color = ReadColorImage(dir / sample.target_color);
  images.mask = ReadMaskImage(dir / sample.mask, size);
  if (!sample.first_level_depth.empty()) {
    images.first_level_depth_m = ReadDepthMeters(dir / sample.first_level_depth, seq.depth_unit_m);
  }
  const std::pair<const cv::Mat*, const std::string*> checks[] = {
      {&images.lq_color, &sample.lq_color},
      {&images.lq_depth_m, &sample.lq_depth},
      {&images.target_depth_m, &sample.target_depth},
      {&images.target_color, &sample.target_color},
      {&images.first_level_depth_m, &sample.first_level_depth}};
  for (const auto& [image, name] : checks) {
    if (name->empty()) continue;  // an optional image the sample does not have
    if (image->size() != size) {
      THROW_INPUT_ERROR << (dir / *name).string() << ": is " << image->cols << "x" << image->rows
                        << ", the sequence's LQ camera is " << size.width << "x" << size.height;
    }
  }
  return images;
}

cv::Mat MakeDatasetContactSheet(const fs::path& dir, const DatasetManifest& manifest, int count) {
  THROW_CHECK_GT(count, 0);
  THROW_CHECK(!manifest.samples.empty());
  const size_t n = manifest.samples.size();
  const size_t shown = std::min<size_t>(static_cast<size_t>(count), n);
  // Spread over the dataset (the middle of each of `shown` equal slices), then the sample
  // whose target disagrees most with its LQ depth, if any does.
  std::vector<const DatasetSample*> rows;
  for (size_t k = 0; k < shown; ++k)
    rows.push_back(&manifest.samples[(2 * k + 1) * n / (2 * shown)]);
  const DatasetSample* worst = nullptr;
  for (const DatasetSample& s : manifest.samples) {
    if (s.lq_disagreeing_pixels > 0 &&
        (worst == nullptr || s.lq_disagreeing_pixels > worst->lq_disagreeing_pixels)) {
      worst = &s;
    }
  }
  if (worst != nullptr) rows.push_back(worst);
  const double bound = manifest.options.is_object() && manifest.options.contains("lq_gross_bound")
                           ? manifest.options.at("lq_gross_bound").get<double>()
                           : 0.3;
  std::vector<Tile> tiles;
  for (const DatasetSample* row : rows) {
    const DatasetSample& s = *row;
    const SampleImages im = LoadSample(dir, manifest, s);
    // One depth range for both depth tiles: the 2nd–98th percentile of the target.
    std::vector<float> values;
    for (int y = 0; y < im.target_depth_m.rows; ++y) {
      const float* row = im.target_depth_m.ptr<float>(y);
      for (int x = 0; x < im.target_depth_m.cols; ++x) {
        if (row[x] > 0.0f) values.push_back(row[x]);
      }
    }
    double lo = 0.3, hi = 4.0;
    if (values.size() > 10) {
      std::sort(values.begin(), values.end());
      lo = values[values.size() / 50];
      hi = std::max(lo + 0.05, static_cast<double>(values[values.size() * 49 / 50]));
    }
    cv::Mat error;
    cv::absdiff(im.lq_depth_m, im.target_depth_m, error);
    const cv::Mat valid = (im.lq_depth_m > 0.0f) & (im.target_depth_m > 0.0f) & (im.mask > 0);
    const std::string label = s.sequence + " #" + std::to_string(s.lq_index);
    char gap[64];
    std::snprintf(gap, sizeof gap, " dt %+.1f ms", s.dt_s * 1e3);
    cv::Mat masked_color = im.lq_color.clone();
    if (manifest.mask_source != "none") {
      // Darken what lies outside the mask.
      cv::Mat dim = masked_color * 0.35;
      dim.copyTo(masked_color, im.mask == 0);
    }
    tiles.push_back({masked_color, (row == worst ? "worst: " : "") + label + gap});
    tiles.push_back({ColorizeDepth(im.lq_depth_m, lo, hi), "LQ depth"});
    tiles.push_back({ColorizeDepth(im.target_depth_m, lo, hi), "target (HQ in LQ view)"});
    // The target check's pixels (off the LQ by more than the bound) in magenta.
    cv::Mat heat = ColorizeError(error, valid, 0.05, 1000.0, "mm");
    cv::Mat off = valid & (error > im.lq_depth_m * bound);
    cv::Mat off_in_heat(heat.size(), CV_8UC1, cv::Scalar(0));
    off.copyTo(off_in_heat(cv::Rect(0, 0, off.cols, off.rows)));
    heat.setTo(cv::Scalar(255, 0, 255), off_in_heat);
    char caption[96];
    std::snprintf(
        caption, sizeof caption, "|LQ-target|, >%.0f%% off: %.2f%%", 100 * bound,
        s.lq_compared_pixels ? 100.0 * s.lq_disagreeing_pixels / s.lq_compared_pixels : 0.0);
    tiles.push_back({heat, caption});
  }
  return MakeContactSheet(tiles, 4, 240);
}

}  // namespace pairdepth
