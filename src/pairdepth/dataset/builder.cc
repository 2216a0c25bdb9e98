// BuildDataset: pairs -> samples, resumable, written under "<out>.partial" and renamed.

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <system_error>

#include "pairdepth/alignment/alignment.h"
#include "pairdepth/alignment/frame_matching.h"
#include "pairdepth/dataset/dataset.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/readers.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/digest.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {

namespace fs = std::filesystem;

void BuildDatasetOptions::Check() const {
  if (shard_count < 1 || shard_index < 0 || shard_index >= shard_count) {
    THROW_INPUT_ERROR << "--shard " << shard_index << "/" << shard_count
                      << ": need K/N with 0 <= K < N";
  }
  if (!(max_gap_s > 0.0 && max_gap_s <= 0.1)) {
    THROW_INPUT_ERROR << "max gap " << max_gap_s * 1e3 << " ms: need 0 < gap <= 100 ms";
  }
  if (!(lq_gross_bound > 0.0 && lq_gross_bound <= 10.0)) {
    THROW_INPUT_ERROR << "LQ gross bound " << lq_gross_bound << ": need 0 < bound <= 10";
  }
  if (!(warn_disagreeing_share >= 0.0 && warn_disagreeing_share <= 1.0)) {
    THROW_INPUT_ERROR << "warning share " << warn_disagreeing_share << ": need 0..1";
  }
  if (frame_stride < 1 || frame_stride > 1000) {
    THROW_INPUT_ERROR << "frame stride " << frame_stride << ": need 1..1000";
  }
  ground_truth.Check();
  range.Check();
  folds.Check();
}

Json BuildDatasetOptions::ToJson() const {
  return {{"max_gap_s", max_gap_s},
          {"frame_stride", frame_stride},
          {"mask_source", MaskSourceName(mask_source)},
          {"mask_range_m", {range.min_m, range.max_m}},
          {"mask_close_radius_px", range.close_radius_px},
          {"warp", WarpMethodName(ground_truth.warp.method)},
          {"hidden_tolerance", ground_truth.hidden_tolerance},
          {"occluder_clearance", ground_truth.occluder_clearance},
          {"hidden_gap_radius", ground_truth.hidden_gap_radius},
          {"splat_radius", ground_truth.warp.splat_radius},
          {"edge_tolerance", ground_truth.warp.edge_tolerance},
          {"hq_edge_jump", ground_truth.hq_edge_jump},
          {"time_blend_tolerance", ground_truth.time_blend_tolerance},
          {"time_blend_max_span_s", ground_truth.time_blend_max_span_s},
          {"see_through_radius", ground_truth.see_through_radius},
          {"see_through_tolerance", ground_truth.see_through_tolerance},
          {"lq_gross_bound", lq_gross_bound},
          {"test_share", folds.test_share},
          {"seed", folds.seed}};
}

std::vector<std::string> SequenceNames(const std::vector<DatasetPair>& pairs) {
  std::vector<std::string> names;
  std::map<std::string, int> seen;
  for (const DatasetPair& p : pairs) {
    fs::path lq = p.lq.lexically_normal();
    if (lq.filename().empty()) lq = lq.parent_path();  // "seq/lq/"
    std::string name = lq.filename().string();
    std::string lower = name;
    for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (lower == "lq") {
      const fs::path parent = fs::absolute(lq).lexically_normal().parent_path();
      if (!parent.filename().empty()) name = parent.filename().string();
    }
    if (name.empty() || name == "." || name == "..") name = "sequence";
    const int count = ++seen[name];
    names.push_back(count == 1 ? name : name + "-" + std::to_string(count));
  }
  return names;
}

namespace {

// One pair, opened and checked before any output: its recordings, the matches that make
// its samples, and the maker of its targets.
struct PreparedSequence {
  DatasetSequence info;
  Recording lq, hq;
  fs::path mask_dir;
  std::vector<FrameMatch> kept;  // the matches within the gap
  std::unique_ptr<GroundTruthMaker> maker;
};

// "12.3 ms".
std::string Ms(double seconds) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.1f ms", seconds * 1e3);
  return buffer;
}

// InputError when the alignment file `path` was made for recordings other than `lq` and
// `hq` (by their frame counts and first timestamps).
void CheckAlignmentBelongs(const Alignment& a, const fs::path& path, const Recording& lq,
                           const Recording& hq) {
  if (a.lq_frames == 0 && a.hq_frames == 0) return;  // written without the recordings section
  const bool lq_ok = a.lq_frames == lq.NumFrames() &&
                     std::abs(a.lq_first_timestamp_s - lq.frames().front().timestamp_s) < 1e-6;
  const bool hq_ok = a.hq_frames == hq.NumFrames() &&
                     std::abs(a.hq_first_timestamp_s - hq.frames().front().timestamp_s) < 1e-6;
  if (!lq_ok || !hq_ok) {
    THROW_INPUT_ERROR << path.string() << ": was made for another pair (" << (lq_ok ? "HQ" : "LQ")
                      << " recording " << (lq_ok ? a.hq_path : a.lq_path) << " with "
                      << (lq_ok ? a.hq_frames : a.lq_frames) << " frames, not "
                      << (lq_ok ? hq.root().string() : lq.root().string()) << " with "
                      << (lq_ok ? hq.NumFrames() : lq.NumFrames())
                      << "); run pairdepth align on this pair";
  }
}

// Copies a file byte for byte, atomically.
void CopyFile(const fs::path& from, const fs::path& to) {
  WriteFileAtomic(to, ReadTextFile(from), /*overwrite=*/true, /*sync=*/false);
}

// The file's extension in lower case (".JPG" -> ".jpg").
std::string Extension(const fs::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

// The mask file of LQ frame `lq_frame` in the sequence's mask folder (--mask folder);
// InputError naming the frame and the file expected when there is none.
fs::path MaskFileOrThrow(const PreparedSequence& p, size_t lq_frame) {
  const fs::path depth_file = p.lq.DepthFileName(lq_frame);
  const fs::path file = FindMaskFile(p.mask_dir, depth_file);
  if (file.empty()) {
    THROW_INPUT_ERROR << p.mask_dir.string() << ": no mask for LQ frame "
                      << p.lq.frames()[lq_frame].index << " (expected "
                      << depth_file.filename().string() << ")";
  }
  return file;
}

// --- One sample: read the pair of frames, make the target and the mask, write five files.

// The sample's mask (CV_8UC1, 255 = in): every pixel, the LQ depth's range, or the file of
// the mask folder, as options.mask_source says.
cv::Mat SampleMask(const PreparedSequence& p, size_t lq_frame, const cv::Mat& lq_depth_m,
                   const BuildDatasetOptions& options) {
  switch (options.mask_source) {
    case MaskSource::kNone:
      return cv::Mat(lq_depth_m.size(), CV_8UC1, cv::Scalar(255));
    case MaskSource::kRange:
      return DepthRangeMask(lq_depth_m, options.range);
    case MaskSource::kFolder:
      return ReadMaskImage(MaskFileOrThrow(p, lq_frame), lq_depth_m.size());
  }
  return cv::Mat();
}

// The LQ colour file to copy byte for byte into the dataset, or empty when the colour is
// encoded as PNG instead: a container's frames, colour resampled into the depth view, or a
// format other than PNG and JPEG.
fs::path CopyableColorFile(const PreparedSequence& p, size_t lq_frame) {
  if (!p.lq.HasFrameFiles()) return {};
  const fs::path color_file = p.lq.ColorPath(lq_frame);
  const std::string ext = Extension(color_file);
  const bool copy =
      !p.maker->LqColorNeedsResampling() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg");
  return copy ? color_file : fs::path();
}

// The manifest entry of one sample before its target check: the pair of frames and its five
// file names, relative to the dataset folder (the LQ colour's with `lq_color_ext`).
DatasetSample SampleEntry(const PreparedSequence& p, const FrameMatch& match,
                          const std::string& lq_color_ext) {
  char stem[32];
  std::snprintf(stem, sizeof stem, "%06zu", match.lq);
  const std::string seq = p.info.name;
  DatasetSample s;
  s.sequence = seq;
  s.fold = p.info.fold;
  s.lq_frame = match.lq;
  s.lq_index = p.lq.frames()[match.lq].index;
  s.hq_index = p.hq.frames()[match.hq].index;
  s.lq_timestamp_s = p.lq.frames()[match.lq].timestamp_s;
  s.dt_s = match.dt_s;
  s.lq_color = seq + "/lq_color/" + stem + lq_color_ext;
  s.lq_depth = seq + "/lq_depth/" + stem + ".png";
  s.target_depth = seq + "/target_depth/" + stem + ".png";
  s.target_color = seq + "/target_color/" + stem + ".png";
  s.mask = seq + "/mask/" + stem + ".png";
  return s;
}

// Writes the five files of sample `s` under `root`, each atomically. The LQ colour is
// copied from `color_file` when one is given, the LQ depth from a native recording's PNG;
// the target depth goes last, as the resume log relies on.
void WriteSampleFiles(const PreparedSequence& p, size_t lq_frame, const RgbdFrame& lq,
                      const GroundTruthMaker::Target& target, const cv::Mat& mask,
                      const fs::path& color_file, const DatasetSample& s, const fs::path& root) {
  const double unit = p.info.depth_unit_m;
  if (!color_file.empty()) {
    CopyFile(color_file, root / s.lq_color);
  } else {
    WriteImage(root / s.lq_color, p.maker->LqColorInDepthView(lq.color, lq.depth_m), true);
  }
  if (p.lq.HasFrameFiles() && p.lq.source_format() == "native" &&
      Extension(p.lq.DepthPath(lq_frame)) == ".png") {
    CopyFile(p.lq.DepthPath(lq_frame), root / s.lq_depth);  // already uint16 in the LQ unit
  } else {
    WriteDepthMetersPng16(root / s.lq_depth, lq.depth_m, unit, true);
  }
  WriteImage(root / s.target_color, target.color, true);
  WriteImage(root / s.mask, mask, true);
  WriteDepthMetersPng16(root / s.target_depth, target.depth_m, unit, true);  // last: see resume
}

// The target check, into `s`: the mask pixels with a target and an LQ depth, those where
// the two differ by more than lq_gross_bound x the LQ depth, the mask's share of the frame
// and the share of mask pixels with a target.
void CheckTargetAgainstLq(const cv::Mat& mask, const cv::Mat& target_depth_m,
                          const cv::Mat& lq_depth_m, double lq_gross_bound, DatasetSample* s) {
  const float bound = static_cast<float>(lq_gross_bound);
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const float* t = target_depth_m.ptr<float>(y);
    const float* l = lq_depth_m.ptr<float>(y);
    for (int x = 0; x < mask.cols; ++x) {
      if (!m[x] || !(t[x] > 0.0f) || !(l[x] > 0.0f)) continue;
      ++s->lq_compared_pixels;
      s->lq_disagreeing_pixels += std::abs(t[x] - l[x]) > bound * l[x];
    }
  }
  const int in_mask = cv::countNonZero(mask);
  s->mask_share = MaskShare(mask);
  s->target_valid_share =
      in_mask == 0
          ? 0.0
          : static_cast<double>(cv::countNonZero((target_depth_m > 0.0f) & (mask > 0))) / in_mask;
}

// The HQ frame on the other side of the LQ instant from match.hq (the nearer), for the
// target's interpolation in time, and (*weight) the instant's share of the way to it; -1
// when blending is off, the instant is on a frame, or the other frame is missing or
// further than time_blend_max_span_s (dropped frames).
long long OtherBracketingFrame(const PreparedSequence& p, const FrameMatch& match,
                               const GroundTruthOptions& options, double* weight) {
  *weight = 0.0;
  if (!(options.time_blend_tolerance > 0.0) || match.dt_s == 0.0) return -1;
  const long long other = static_cast<long long>(match.hq) + (match.dt_s > 0.0 ? 1 : -1);
  if (other < 0 || other >= static_cast<long long>(p.hq.NumFrames())) return -1;
  const double span = std::abs(p.hq.frames()[static_cast<size_t>(other)].timestamp_s -
                               p.hq.frames()[match.hq].timestamp_s);
  if (!(span > 0.0) || span > options.time_blend_max_span_s) return -1;
  *weight = std::min(1.0, std::abs(match.dt_s) / span);
  return other;
}

// One sample from one frame match: reads the LQ frame and the HQ frame, makes the target
// and the mask, writes the five files (each atomically) and returns the manifest entry.
DatasetSample BuildSample(const PreparedSequence& p, const FrameMatch& match, const fs::path& root,
                          const BuildDatasetOptions& options) {
  const RgbdFrame lq = p.lq.ReadFrame(match.lq);
  const cv::Mat hq_depth = p.hq.ReadDepthMeters(match.hq);
  const cv::Mat hq_color = p.hq.ReadColor(match.hq);
  double weight2 = 0.0;
  const long long other = OtherBracketingFrame(p, match, options.ground_truth, &weight2);
  GroundTruthMaker::Target target =
      other < 0 ? p.maker->Make(hq_depth, hq_color)
                : p.maker->MakeBetween(hq_depth, hq_color,
                                       p.hq.ReadDepthMeters(static_cast<size_t>(other)), weight2);
  // Depth the LQ unit cannot hold is no target (uint16 tops out at 65535 units).
  target.depth_m.setTo(0.0f, target.depth_m > static_cast<float>(65535.0 * p.info.depth_unit_m));
  const cv::Mat mask = SampleMask(p, match.lq, lq.depth_m, options);
  // Frame files are copied byte for byte; a container's frames are encoded as PNG.
  const fs::path color_file = CopyableColorFile(p, match.lq);
  DatasetSample s = SampleEntry(p, match, color_file.empty() ? ".png" : Extension(color_file));
  if (other >= 0) {
    s.hq_index2 = p.hq.frames()[static_cast<size_t>(other)].index;
    s.hq_weight2 = weight2;
  }
  WriteSampleFiles(p, match.lq, lq, target, mask, color_file, s, root);
  CheckTargetAgainstLq(mask, target.depth_m, lq.depth_m, options.lq_gross_bound, &s);
  return s;
}

// --- Resuming: a build folder's log of the samples it finished, one JSON line each.

constexpr char kProgressLogName[] = "progress.jsonl";

std::string SampleKey(const std::string& sequence, size_t lq_frame) {
  return sequence + "#" + std::to_string(lq_frame);
}

// Reads the log of finished samples of an interrupted build. A line cut short by a kill
// (the last one) is dropped, as is any entry whose files are gone.
std::map<std::string, DatasetSample> ReadProgressLog(const fs::path& log, const fs::path& root) {
  std::map<std::string, DatasetSample> done;
  std::ifstream in(log);
  std::string line;
  size_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.empty()) continue;
    try {
      const Json j = ParseJson(line, log.string() + " line " + std::to_string(number));
      const JsonField f(log.string(), &j);
      DatasetSample s = ParseSampleJson(f, root);
      done[SampleKey(s.sequence, s.lq_frame)] = std::move(s);
    } catch (const InputError&) {
      // Cut short or files missing: the sample is built again.
    }
  }
  return done;
}

Json ProgressLogLine(const DatasetSample& s) { return SampleToJson(s); }

// --- The build's stages, in the order BuildDataset runs them.

// The pair's mask folder for --mask folder; InputError when it is not given or not there.
fs::path CheckedMaskDir(const DatasetPair& pair) {
  std::error_code ec;
  if (pair.mask_dir.empty()) {
    THROW_INPUT_ERROR << "pair " << pair.lq.string()
                      << ": --mask folder needs a mask folder for every pair (--mask-dir)";
  }
  if (!fs::is_directory(pair.mask_dir, ec)) {
    THROW_INPUT_ERROR << pair.mask_dir.string() << ": mask folder not found";
  }
  return pair.mask_dir;
}

// The frame matches at Δ = time_offset_s that make samples: every frame_stride-th LQ frame
// whose HQ frame is within max_gap_s. `considered` counts the strided frames, kept or not.
std::vector<FrameMatch> KeptMatches(const Recording& lq, const Recording& hq, double time_offset_s,
                                    const BuildDatasetOptions& options, size_t* considered) {
  const std::string lq_problem = CheckTimeline(lq.Timestamps());
  if (!lq_problem.empty()) THROW_INPUT_ERROR << lq.root().string() << ": " << lq_problem;
  const std::string hq_problem = CheckTimeline(hq.Timestamps());
  if (!hq_problem.empty()) THROW_INPUT_ERROR << hq.root().string() << ": " << hq_problem;
  const std::vector<FrameMatch> matches =
      MatchFrames(lq.Timestamps(), hq.Timestamps(), time_offset_s);
  std::vector<FrameMatch> kept;
  *considered = 0;
  for (const FrameMatch& m : matches) {
    if (m.lq % static_cast<size_t>(options.frame_stride) != 0) continue;
    ++*considered;
    if (std::abs(m.dt_s) <= options.max_gap_s) kept.push_back(m);
  }
  return kept;
}

// The manifest's record of one sequence, less its fold and its target-check sums.
DatasetSequence DescribeSequence(const DatasetPair& pair, const std::string& name,
                                 const Alignment& alignment, const Recording& lq, size_t samples,
                                 size_t considered) {
  DatasetSequence info;
  info.name = name;
  // Absolute, so that the dataset still names its inputs when used from elsewhere.
  auto absolute = [](const fs::path& p) {
    return p.empty() ? std::string() : fs::absolute(p).lexically_normal().string();
  };
  info.lq_path = absolute(pair.lq);
  info.hq_path = absolute(pair.hq);
  info.alignment_path = absolute(pair.alignment);
  info.mask_dir = absolute(pair.mask_dir);
  info.time_offset_s = alignment.time_offset_s;
  info.lq_from_hq = alignment.lq_from_hq;
  info.lq_frames = lq.NumFrames();
  info.samples = samples;
  info.over_gap = considered - samples;
  info.lq_camera = lq.metadata().depth_camera;
  info.depth_unit_m = lq.metadata().depth_unit_m;
  return info;
}

// Opens one pair's recordings and alignment, checks that they belong together and that
// every kept frame has its mask, and keeps the matches within the gap: all that is known
// of a sequence before any output exists. The fold is set later, over all sequences.
PreparedSequence PrepareSequence(const DatasetPair& pair, const std::string& name,
                                 const BuildDatasetOptions& options, bool make_targets) {
  PreparedSequence p;
  p.lq = OpenRecording(pair.lq, RecordingReaderOptions{});
  p.hq = OpenRecording(pair.hq, RecordingReaderOptions{});
  const Alignment alignment = ReadAlignment(pair.alignment);
  CheckAlignmentBelongs(alignment, pair.alignment, p.lq, p.hq);
  if (!alignment.extrinsic_determined) {
    spdlog::warn(
        "{}: this alignment's extrinsic is flagged as not determined (align "
        "--keep-undetermined); its targets may be misregistered: {}",
        pair.alignment.string(),
        alignment.warnings.empty() ? std::string("no reason recorded") : alignment.warnings[0]);
  }
  if (options.mask_source == MaskSource::kFolder) p.mask_dir = CheckedMaskDir(pair);
  size_t considered = 0;
  p.kept = KeptMatches(p.lq, p.hq, alignment.time_offset_s, options, &considered);
  if (options.mask_source == MaskSource::kFolder) {
    // Every kept frame's mask must exist: fail now, on the first one missing, rather
    // than part-way through a parallel build.
    for (const FrameMatch& m : p.kept) MaskFileOrThrow(p, m.lq);
  }
  if (p.kept.empty()) {
    THROW_INPUT_ERROR << p.lq.root().string() << ": no LQ frame has an HQ frame within "
                      << Ms(options.max_gap_s) << " at Δ = " << Ms(alignment.time_offset_s) << " ("
                      << pair.alignment.string() << ")";
  }
  p.info = DescribeSequence(pair, name, alignment, p.lq, p.kept.size(), considered);
  if (make_targets) {
    p.maker = std::make_unique<GroundTruthMaker>(p.lq.metadata(), p.hq.metadata(),
                                                 alignment.lq_from_hq, options.ground_truth);
  }
  return p;
}

// Whether pair k is built by this shard.
bool InShard(size_t k, const BuildDatasetOptions& options) {
  return static_cast<int>(k % static_cast<size_t>(options.shard_count)) == options.shard_index;
}

// Every pair prepared (PrepareSequence), named (SequenceNames) and given its fold; only the
// shard's pairs get their target makers (the others count for names and folds).
std::vector<PreparedSequence> PrepareSequences(const std::vector<DatasetPair>& pairs,
                                               const BuildDatasetOptions& options) {
  const std::vector<std::string> names = SequenceNames(pairs);
  std::vector<PreparedSequence> seqs;
  std::vector<size_t> frame_counts;
  for (size_t k = 0; k < pairs.size(); ++k) {
    seqs.push_back(PrepareSequence(pairs[k], names[k], options, InShard(k, options)));
    frame_counts.push_back(seqs.back().lq.NumFrames());
  }
  const std::vector<Fold> folds = AssignFolds(frame_counts, options.folds);
  for (size_t k = 0; k < seqs.size(); ++k) seqs[k].info.fold = folds[k];
  return seqs;
}

// What the partial build is of: a later call resumes it only for the same key.
Json BuildKey(const std::vector<DatasetPair>& pairs, const std::vector<PreparedSequence>& seqs,
              const BuildDatasetOptions& options) {
  Json key_pairs = Json::array();
  for (size_t k = 0; k < pairs.size(); ++k) {
    key_pairs.push_back(
        {{"lq", fs::absolute(pairs[k].lq).lexically_normal().string()},
         {"hq", fs::absolute(pairs[k].hq).lexically_normal().string()},
         {"alignment", fs::absolute(pairs[k].alignment).lexically_normal().string()},
         {"mask_dir", pairs[k].mask_dir.empty()
                          ? std::string()
                          : fs::absolute(pairs[k].mask_dir).lexically_normal().string()},
         {"time_offset_s", seqs[k].info.time_offset_s},
         {"lq_from_hq", Rigid3dToJson(seqs[k].info.lq_from_hq)},
         {"lq_frames", seqs[k].info.lq_frames}});
  }
  return {
      {"format", "pairdepth-dataset-build"}, {"pairs", key_pairs}, {"options", options.ToJson()}};
}

// The build folder "<out>.partial" holding `key` in build.json (util/files.h's resumable
// folder, continued automatically): the one left by an interrupted build of the same key,
// or a fresh one. An unfinished build of another key is an InputError unless `force`, which
// discards it.
ResumableDirectoryOptions BuildFolderOptions(bool force) {
  ResumableDirectoryOptions o;
  o.policy = ResumePolicy::kAutomatic;
  o.force = force;
  o.key_file = "build.json";
  o.other_key_refusal =
      "holds an unfinished build of other inputs or options; pass --force to discard it, or "
      "rerun with the same inputs to resume it";
  return o;
}

// The five file folders of every sequence under the build folder `root`.
void CreateSampleFolders(const fs::path& root, const std::vector<PreparedSequence>& seqs) {
  for (const PreparedSequence& p : seqs) {
    for (const char* kind : {"lq_color", "lq_depth", "target_depth", "target_color", "mask"}) {
      fs::create_directories(root / p.info.name / kind);
    }
  }
}

// The samples an interrupted build finished (ReadProgressLog), by SampleKey. The log is
// rewritten with the entries that survived, so that appends start on a fresh line.
std::map<std::string, DatasetSample> ResumeProgressLog(const fs::path& log_file,
                                                       const fs::path& root) {
  std::map<std::string, DatasetSample> done = ReadProgressLog(log_file, root);
  std::string text;
  for (const auto& [k, s] : done) text += ProgressLogLine(s).dump() + "\n";
  WriteFileAtomic(log_file, text, true, false);
  return done;
}

// One sample to build: seqs[seq].kept[match].
struct Task {
  size_t seq;
  size_t match;
};

// The samples not in `done`, in sequence order; `resumed` counts those that are.
std::vector<Task> ListTasks(const std::vector<PreparedSequence>& seqs,
                            const std::map<std::string, DatasetSample>& done, size_t* resumed) {
  std::vector<Task> tasks;
  for (size_t k = 0; k < seqs.size(); ++k) {
    for (size_t m = 0; m < seqs[k].kept.size(); ++m) {
      if (done.count(SampleKey(seqs[k].info.name, seqs[k].kept[m].lq))) {
        ++*resumed;
      } else {
        tasks.push_back({k, m});
      }
    }
  }
  return tasks;
}

// Builds the tasks' samples in parallel under `root`, with a progress bar, appending each
// finished one to the log and to `done`; `built` counts them. Returns false when
// options.stop_requested stopped the build part-way (the partial build is resumable).
bool BuildSamples(const std::vector<PreparedSequence>& seqs, const std::vector<Task>& tasks,
                  const fs::path& root, const fs::path& log_file,
                  const BuildDatasetOptions& options, std::map<std::string, DatasetSample>* done,
                  size_t* built) {
  std::ofstream log(log_file, std::ios::app);
  if (!log) THROW_INPUT_ERROR << log_file.string() << ": cannot open for writing";
  std::mutex mutex;
  std::atomic<bool> stopped{false};
  ProgressBar bar("build-dataset", tasks.size(), "samples");
  try {
    ParallelFor(0, tasks.size(), [&](size_t t) {
      if (stopped.load()) return;
      if (options.stop_requested) {
        std::lock_guard<std::mutex> lock(mutex);
        if (stopped.load() || options.stop_requested()) {
          stopped = true;
          return;
        }
      }
      const PreparedSequence& p = seqs[tasks[t].seq];
      DatasetSample s = BuildSample(p, p.kept[tasks[t].match], root, options);
      {
        std::lock_guard<std::mutex> lock(mutex);
        log << ProgressLogLine(s).dump() << '\n';
        log.flush();
        (*done)[SampleKey(s.sequence, s.lq_frame)] = std::move(s);
        ++*built;
      }
      bar.Advance();
    });
  } catch (const InputError& e) {
    // A bad frame file met part-way: say where the finished samples are, so that a
    // rerun after fixing it resumes instead of starting over.
    throw InputError(std::string(e.what()) + " (" + std::to_string(done->size()) +
                     " finished samples are kept in " + root.string() +
                     "; rerun the same command to resume, or delete it)");
  }
  if (!log) THROW_INPUT_ERROR << log_file.string() << ": write failed (disk full?)";
  return !stopped.load();
}

// The manifest of the finished build: the sequences with their target-check sums and every
// sample in sequence and frame order. Warns of a sequence whose targets disagree with the
// LQ depth more than options.warn_disagreeing_share.
DatasetManifest AssembleManifest(const std::vector<PreparedSequence>& seqs,
                                 const std::map<std::string, DatasetSample>& done,
                                 const BuildDatasetOptions& options) {
  DatasetManifest manifest;
  manifest.max_gap_s = options.max_gap_s;
  manifest.mask_source = MaskSourceName(options.mask_source);
  manifest.options = options.ToJson();
  for (const PreparedSequence& p : seqs) {
    manifest.sequences.push_back(p.info);
    DatasetSequence& q = manifest.sequences.back();
    for (const FrameMatch& m : p.kept) {
      manifest.samples.push_back(done.at(SampleKey(p.info.name, m.lq)));
      q.lq_compared_pixels += manifest.samples.back().lq_compared_pixels;
      q.lq_disagreeing_pixels += manifest.samples.back().lq_disagreeing_pixels;
    }
    if (q.DisagreeingShare() > options.warn_disagreeing_share) {
      spdlog::warn(
          "build-dataset: {}: {:.2f} % of its target pixels are more than {:.0f} % off the LQ "
          "depth (warning above {:.2f} %): targets of the wrong surface (background seen "
          "through gaps, a subject that moved between the two captures, a bad alignment); "
          "look at the --check sheet, try --max-gap-ms 5, check {}",
          q.name, 100 * q.DisagreeingShare(), 100 * options.lq_gross_bound,
          100 * options.warn_disagreeing_share, q.alignment_path);
    }
  }
  return manifest;
}

// Writes the manifest into the build folder, drops the build's key and log, and renames
// the folder to `out` (replacing what is there: force was checked before the build).
void CommitBuild(const DatasetManifest& manifest, ResumableDirectory* folder) {
  WriteJsonFile(folder->path() / "manifest.json", ManifestToJson(manifest), true);
  std::error_code ec;
  fs::remove(folder->path() / kProgressLogName, ec);
  folder->Commit();  // removes build.json, replaces an existing dataset (--force)
}

}  // namespace

BuildDatasetReport BuildDataset(const std::vector<DatasetPair>& pairs, const fs::path& out,
                                const BuildDatasetOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  if (pairs.empty()) THROW_INPUT_ERROR << "build-dataset: no --pair given";
  std::error_code ec;
  if (fs::exists(out, ec) && !options.force) {
    THROW_INPUT_ERROR << out.string() << " already exists; pass --force to replace it";
  }
  // Open and check everything before any output exists.
  std::vector<PreparedSequence> all = PrepareSequences(pairs, options);
  // The build this is (a shard of): what the shards of one build share.
  const Json build_key = BuildKey(pairs, all, options);
  Json key = build_key;
  std::vector<PreparedSequence> seqs;
  for (size_t k = 0; k < all.size(); ++k) {
    if (InShard(k, options)) seqs.push_back(std::move(all[k]));
  }
  const bool sharded = options.shard_count > 1;
  Json shard;
  if (sharded) {
    if (seqs.empty()) {
      THROW_INPUT_ERROR << "--shard " << options.shard_index << "/" << options.shard_count
                        << ": no pair falls in this shard (" << pairs.size() << " pairs)";
    }
    shard = {{"index", options.shard_index},
             {"count", options.shard_count},
             {"sequences", pairs.size()},
             {"build_fnv1a64", Fnv1a64Hex(build_key.dump())}};
    key["shard"] = shard;
  }
  ResumableDirectory folder(out, key, BuildFolderOptions(options.force));
  const fs::path& partial = folder.path();
  CreateSampleFolders(partial, seqs);

  BuildDatasetReport report;
  const fs::path log_file = partial / kProgressLogName;
  std::map<std::string, DatasetSample> done = ResumeProgressLog(log_file, partial);
  const std::vector<Task> tasks = ListTasks(seqs, done, &report.resumed);
  if (report.resumed > 0) {
    spdlog::info("build-dataset: resuming {}: {} samples done, {} to build", partial.string(),
                 report.resumed, tasks.size());
  }
  const bool finished = BuildSamples(seqs, tasks, partial, log_file, options, &done, &report.built);
  if (finished) {
    report.manifest = AssembleManifest(seqs, done, options);
    if (sharded) report.manifest.options["shard"] = shard;
    CommitBuild(report.manifest, &folder);
    report.complete = true;
  }
  // A stopped build returns here, resumable, with no manifest.
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace pairdepth
