// DenoiseRecording and FilterRecording: every frame of a recording through a Denoiser (or a
// classic filter) into a native recording. No LibTorch here (the Denoiser hides it).

#include <algorithm>
#include <chrono>
#include <functional>
#include <future>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <vector>

#include "pairdepth/dataset/lq_view.h"
#include "pairdepth/filters/filters.h"
#include "pairdepth/infer/denoiser.h"
#include "pairdepth/infer/temporal_denoiser.h"
#include "pairdepth/io/recording_stats.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {

namespace fs = std::filesystem;

MaskSettings ResolveMaskSettings(const MaskSettings& model_mask, const std::string& mask_flag,
                                 const fs::path& mask_dir) {
  MaskSettings settings = model_mask;
  if (!mask_flag.empty()) {
    try {
      settings.source = ParseMaskSource(mask_flag);
    } catch (const InputError&) {
      THROW_INPUT_ERROR << "--mask '" << mask_flag << "': expected none, range or folder";
    }
  }
  const std::string why = mask_flag.empty() ? " (the model's mask source)" : "";
  if (settings.source == MaskSource::kFolder) {
    if (mask_dir.empty()) {
      THROW_INPUT_ERROR << "--mask folder" << why
                        << ": pass --mask-dir DIR with one mask per depth frame (or --mask "
                           "none|range)";
    }
    std::error_code ec;
    if (!fs::is_directory(mask_dir, ec)) {
      THROW_INPUT_ERROR << mask_dir.string() << ": mask folder not found";
    }
  } else if (!mask_dir.empty()) {
    THROW_INPUT_ERROR << "--mask-dir " << mask_dir.string() << ": only used with --mask folder, "
                      << "but the mask source is " << MaskSourceName(settings.source) << why;
  }
  settings.range.Check();
  return settings;
}

namespace {

fs::path MaskFileOrThrow(const fs::path& mask_dir, const Recording& in, size_t i) {
  const fs::path depth_file = in.DepthFileName(i);
  const fs::path file = FindMaskFile(mask_dir, depth_file);
  if (file.empty()) {
    THROW_INPUT_ERROR << mask_dir.string() << ": no mask for frame " << in.frames()[i].index
                      << " (expected " << depth_file.filename().string() << ")";
  }
  return file;
}

}  // namespace

cv::Mat MakeFrameMask(const MaskSettings& settings, const fs::path& mask_dir, const Recording& in,
                      size_t i, const cv::Mat& depth_m) {
  switch (settings.source) {
    case MaskSource::kNone:
      return cv::Mat(depth_m.size(), CV_8UC1, cv::Scalar(255));
    case MaskSource::kRange:
      return DepthRangeMask(depth_m, settings.range);
    case MaskSource::kFolder:
      return ReadMaskImage(MaskFileOrThrow(mask_dir, in, i), depth_m.size());
  }
  return cv::Mat();
}

namespace {

// One frame between reading and writing.
struct Slot {
  cv::Mat color_view;  // colour in the depth view (network input)
  cv::Mat color;       // as read, for writing when it is not copied
  cv::Mat depth_m;
  cv::Mat mask;
  cv::Mat denoised_m;
};

}  // namespace

DenoiseReport DenoiseRecording(const Recording& in, const fs::path& out,
                               const DenoiseOptions& options) {
  CheckOutputPathFree(out, options.force);  // before loading the model: fail fast
  const Denoiser denoiser(options.model, options.denoiser);
  return DenoiseRecording(denoiser, in, out, options);
}

namespace {

// One frame through the model (or filter): colour in the depth view, depth, mask, timestamp.
using FrameFn = std::function<cv::Mat(const cv::Mat& color_view, const cv::Mat& depth_m,
                                      const cv::Mat& mask, double timestamp_s, bool apply_mask)>;

// What the frame loop runs: the per-frame function and how to call it.
struct FrameLoop {
  std::string name;  // "denoise" or "filter": NAME.json beside the frames
  std::string progress_label;
  FrameFn fn;
  // The function may run on several frames at once (a filter); else one frame at a time,
  // in order (a network, a stream).
  bool concurrent = false;
  // Masks made as options.mask / the training mask say; without, the function gets an
  // empty mask and NAME.json records none.
  bool masks = true;
  bool color_view = true;  // the function gets the colour in the depth view (else empty)
  MaskSettings training_mask;
  std::function<Json()> provenance;  // called after the last frame: NAME.json's own fields
};

// Fails when `out` is the input recording, or is taken and not `force`.
void CheckOutputFolder(const Recording& in, const fs::path& out, bool force) {
  std::error_code ec;
  if (fs::exists(out) && fs::equivalent(in.root(), out, ec)) {
    THROW_INPUT_ERROR << out.string() << ": --out is the input recording; write to another folder";
  }
  CheckOutputPathFree(out, force);
}

// The masks the loop makes: options.mask over the training mask (ResolveMaskSettings), or
// none for a loop without masks. With a mask folder, every frame's mask must be there
// before the first minute of inference is spent.
MaskSettings LoopMaskSettings(const FrameLoop& loop, const Recording& in,
                              const DenoiseOptions& options) {
  if (!loop.masks) {
    MaskSettings none;
    none.source = MaskSource::kNone;
    return none;
  }
  const MaskSettings mask = ResolveMaskSettings(loop.training_mask, options.mask, options.mask_dir);
  if (mask.source == MaskSource::kFolder) {
    for (size_t i = 0; i < in.NumFrames(); ++i) MaskFileOrThrow(options.mask_dir, in, i);
  }
  return mask;
}

// What the frame loop reads from and writes to, fixed for the whole recording.
struct FrameIo {
  const Recording& in;
  const FrameLoop& loop;
  const MaskSettings& mask;  // as resolved (LoopMaskSettings)
  const fs::path& mask_dir;
  const LqColorRegistration& color_view;
  bool copy_color;  // colour files copied unchanged, else the decoded colour written as PNG
  RecordingWriter& writer;
};

// Reads frames [begin, end) in parallel into `slots`: the depth, the colour in the depth
// view (when the loop takes it), the colour to write (when not copied) and the mask; each
// frame's mask share into `mask_share` (1 without masks).
void ReadSlots(const FrameIo& io, size_t begin, size_t end, std::vector<Slot>* slots,
               std::vector<double>* mask_share) {
  slots->resize(end - begin);
  ParallelFor(begin, end, [&](size_t i) {
    Slot& s = (*slots)[i - begin];
    RgbdFrame frame = io.in.ReadFrame(i);
    s.depth_m = frame.depth_m;
    if (io.loop.color_view) s.color_view = io.color_view.InDepthView(frame.color, frame.depth_m);
    if (!io.copy_color) s.color = frame.color;
    if (io.loop.masks) {
      s.mask = MakeFrameMask(io.mask, io.mask_dir, io.in, i, frame.depth_m);
      (*mask_share)[i] = MaskShare(s.mask);
    } else {
      (*mask_share)[i] = 1.0;
    }
  });
}

// Writes the denoised depth of `slots` (frames begin, begin + 1, ...) in parallel, with
// their colour, and frees the slots.
void WriteSlots(const FrameIo& io, size_t begin, std::vector<Slot>* slots) {
  ParallelFor(begin, begin + slots->size(), [&](size_t i) {
    Slot& s = (*slots)[i - begin];
    if (io.copy_color) {
      io.writer.WriteFrameCopyingColor(i, io.in.ColorPath(i), s.denoised_m);
    } else {
      io.writer.WriteFrame(i, s.color, s.denoised_m);
    }
  });
  slots->clear();
  slots->shrink_to_fit();
}

// Runs the loop's function on `slots` (frames begin, begin + 1, ...): on several at once
// for a concurrent loop, else in order. Depth beyond max_depth_m becomes a hole, and so
// so does every pixel at or within keep_holes_margin of a hole of the input when that is >= 0; each
// frame's share of valid depth goes into `valid_share`. Returns the seconds it took.
double ProcessSlots(const FrameLoop& loop, const Recording& in, size_t begin, bool apply_mask,
                    int keep_holes_margin, float max_depth_m, std::vector<Slot>* slots,
                    std::vector<double>* valid_share, ProgressBar* progress) {
  const auto one = [&](size_t j) {
    Slot& s = (*slots)[j];
    s.denoised_m =
        loop.fn(s.color_view, s.depth_m, s.mask, in.frames()[begin + j].timestamp_s, apply_mask);
    s.denoised_m.setTo(0.0f, s.denoised_m > max_depth_m);
    if (keep_holes_margin >= 0) KeepMeasuredDepth(s.depth_m, keep_holes_margin, &s.denoised_m);
    (*valid_share)[begin + j] =
        static_cast<double>(cv::countNonZero(s.denoised_m > 0.0f)) / s.denoised_m.total();
    progress->Advance();
  };
  const auto start = std::chrono::steady_clock::now();
  if (loop.concurrent) {
    ParallelFor(0, slots->size(), one);
  } else {
    for (size_t j = 0; j < slots->size(); ++j) one(j);
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Every frame through the loop's function and into the writer, in chunks: while the
// function runs on chunk k, another thread writes chunk k-1 and reads chunk k+1 (decoding,
// colour registration and masks in parallel), so file work hides behind inference. Fills
// each frame's mask and valid shares; returns the seconds spent in the function.
double RunChunks(const FrameIo& io, bool apply_mask, int keep_holes_margin, float max_depth_m,
                 ProgressBar* progress, std::vector<double>* mask_share,
                 std::vector<double>* valid_share) {
  const size_t n = io.in.NumFrames();
  const size_t chunk = static_cast<size_t>(std::max(2, 2 * GetNumThreads()));
  const size_t num_chunks = (n + chunk - 1) / chunk;
  std::vector<std::vector<Slot>> chunks(num_chunks);
  const auto read_chunk = [&](size_t k) {
    ReadSlots(io, k * chunk, std::min(n, k * chunk + chunk), &chunks[k], mask_share);
  };
  const auto write_chunk = [&](size_t k) { WriteSlots(io, k * chunk, &chunks[k]); };
  double inference_seconds = 0.0;
  read_chunk(0);
  for (size_t k = 0; k < num_chunks; ++k) {
    std::future<void> pending_io = std::async(std::launch::async, [&, k] {
      if (k > 0) write_chunk(k - 1);
      if (k + 1 < num_chunks) read_chunk(k + 1);
    });
    try {
      inference_seconds += ProcessSlots(io.loop, io.in, k * chunk, apply_mask, keep_holes_margin,
                                        max_depth_m, &chunks[k], valid_share, progress);
    } catch (...) {
      pending_io.wait();  // the I/O thread uses this chunk's neighbours; let it stop first
      throw;
    }
    pending_io.get();  // rethrows a read or write error
  }
  write_chunk(num_chunks - 1);
  return inference_seconds;
}

// NAME.json beside the frames: what made this recording (the source, the masks, the
// loop's own provenance).
Json ProvenanceRecord(const FrameLoop& loop, const Recording& in, const DenoiseReport& report,
                      const DenoiseOptions& options) {
  Json record{{"format", "pairdepth-" + loop.name},
              {"source", fs::absolute(in.root()).lexically_normal().string()},
              {"frames", report.frames}};
  if (loop.masks) {
    Json mask = MaskSettingsToJson(report.mask);
    if (report.mask.source == MaskSource::kFolder) {
      mask["mask_dir"] = fs::absolute(options.mask_dir).lexically_normal().string();
    }
    record["mask"] = mask;
    record["full_frame"] = options.full_frame;
    record["keep_holes"] = options.keep_holes;
    if (options.keep_holes) record["hole_margin_px"] = options.hole_margin_px;
  }
  record.update(loop.provenance());
  return record;
}

// The frame loop shared by single-frame and streaming inference and the filters.
DenoiseReport RunFrameLoop(const FrameLoop& loop, const Recording& in, const fs::path& out,
                           const DenoiseOptions& options) {
  THROW_CHECK_GT(in.NumFrames(), size_t{0});
  CheckHoleMargin(options.hole_margin_px);
  CheckOutputFolder(in, out, options.force);
  DenoiseReport report;
  report.mask = LoopMaskSettings(loop, in, options);
  const RecordingMetadata& meta = in.metadata();
  const LqColorRegistration color_view(meta);

  // Colour files are copied unchanged when they share one extension the writer takes;
  // otherwise (and for a container file's frames) the decoded colour is written as PNG
  // (lossless either way).
  const std::string color_extension = CopyableColorExtension(in);
  const bool copy_color = color_extension == ".png" || color_extension == ".jpg";
  RecordingWriter writer(
      out, meta, RecordingWriterOptions{options.force, copy_color ? color_extension : ".png"});
  std::vector<long long> indices;
  for (const FrameEntry& f : in.frames()) indices.push_back(f.index);
  writer.DeclareFrames(in.Timestamps(), indices);
  // The most a depth PNG holds in this unit; deeper predictions become holes.
  const float max_depth_m = static_cast<float>(65535.0 * meta.depth_unit_m);

  const size_t n = in.NumFrames();
  const FrameIo io{in, loop, report.mask, options.mask_dir, color_view, copy_color, writer};
  std::vector<double> mask_share(n, 0.0), valid_share(n, 0.0);
  ProgressBar progress(loop.progress_label, n, "frames");
  const auto start = std::chrono::steady_clock::now();
  report.inference_seconds =
      RunChunks(io, !options.full_frame, options.keep_holes ? options.hole_margin_px : -1,
                max_depth_m, &progress, &mask_share, &valid_share);
  progress.Finish();
  report.frames = n;
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  report.frames_per_s = n / std::max(1e-9, report.seconds);
  for (size_t i = 0; i < n; ++i) {
    report.mean_mask_share += mask_share[i] / n;
    report.mean_valid_share += valid_share[i] / n;
  }
  WriteJsonFile(writer.staging_path() / (loop.name + ".json"),
                ProvenanceRecord(loop, in, report, options), false);
  writer.Finish();
  return report;
}

}  // namespace

DenoiseReport DenoiseRecording(const Denoiser& denoiser, const Recording& in, const fs::path& out,
                               const DenoiseOptions& options) {
  FrameLoop loop;
  loop.name = loop.progress_label = "denoise";
  loop.fn = [&](const cv::Mat& color, const cv::Mat& depth, const cv::Mat& mask, double,
                bool apply_mask) { return denoiser.Denoise(color, depth, mask, apply_mask); };
  loop.training_mask = denoiser.training_mask();
  loop.provenance = [&] {
    return Json{
        {"model", denoiser.ModelSummary()}, {"device", denoiser.device()}, {"temporal", false}};
  };
  return RunFrameLoop(loop, in, out, options);
}

DenoiseReport DenoiseRecordingTemporal(TemporalDenoiser& denoiser, const Recording& in,
                                       const fs::path& out, const DenoiseOptions& options) {
  denoiser.Reset();
  const size_t streams_before = denoiser.streams();
  // The recording's median frame interval (0 for one frame), as `pairdepth info` has it.
  const double interval = ComputeTimingStats(in.Timestamps()).interval_median_ms * 1e-3;
  const std::string rate = TemporalRateWarning(denoiser.trained_sample_interval_s(), interval);
  if (!rate.empty()) spdlog::warn("{}: {}", in.root().string(), rate);
  FrameLoop loop;
  loop.name = loop.progress_label = "denoise";
  loop.fn = [&](const cv::Mat& color, const cv::Mat& depth, const cv::Mat& mask, double timestamp_s,
                bool apply_mask) {
    return denoiser.Next(color, depth, mask, timestamp_s, apply_mask);
  };
  loop.training_mask = denoiser.training_mask();
  // Provenance after the loop: the number of streams is the denoiser's own count.
  loop.provenance = [&] {
    return Json{{"model", denoiser.ModelSummary()},
                {"device", denoiser.device()},
                {"temporal", true},
                {"reset_gap_s", denoiser.reset_gap_s()},
                {"streams", denoiser.streams() - streams_before},
                {"sample_interval_s",
                 {{"trained", denoiser.trained_sample_interval_s()}, {"recording", interval}}}};
  };
  return RunFrameLoop(loop, in, out, options);
}

DenoiseReport FilterRecording(const Recording& in, const fs::path& out, const FilterParams& params,
                              bool force) {
  params.Check();
  const bool guided = FilterMethodNeedsGuide(params.method);
  FrameLoop loop;
  loop.name = "filter";
  loop.progress_label = "filter " + FilterMethodName(params.method);
  loop.fn = [&](const cv::Mat& color_view, const cv::Mat& depth, const cv::Mat&, double, bool) {
    return FilterDepth(depth, guided ? color_view : cv::Mat(), params);
  };
  loop.concurrent = true;
  loop.masks = false;
  loop.color_view = guided;
  loop.provenance = [&] { return Json{{"params", FilterParamsToJson(params)}}; };
  DenoiseOptions options;
  options.full_frame = true;
  options.force = force;
  return RunFrameLoop(loop, in, out, options);
}

}  // namespace pairdepth
