#include "pairdepth/eval/report_tables.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "pairdepth/util/strings.h"

namespace pairdepth {

std::string Fixed(double value, int decimals) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

std::string Mm(const std::optional<double>& value_m, int decimals) {
  return value_m ? Fixed(*value_m * 1e3, decimals) : "—";
}

std::string Percent(double share) { return Fixed(share * 100.0, 1) + " %"; }

std::optional<size_t> RawIndex(const EvaluationResult& result) {
  for (size_t m = 0; m < result.methods.size(); ++m) {
    if (result.methods[m].name == "raw") return m;
  }
  return std::nullopt;
}

std::optional<double> RatioToRaw(const EvaluationResult& result, size_t m) {
  const std::optional<size_t> raw = RawIndex(result);
  if (!raw) return std::nullopt;
  const auto& a = result.methods[m].metrics.rmse_m;
  const auto& b = result.methods[*raw].metrics.rmse_m;
  if (!a || !b || *b <= 0) return std::nullopt;
  return *a / *b;
}

std::optional<double> CommonRatioToRaw(const EvaluationResult& result, size_t m) {
  const std::optional<size_t> raw = RawIndex(result);
  if (!raw) return std::nullopt;
  const auto& a = result.methods[m].common_rmse_m;
  const auto& b = result.methods[*raw].common_rmse_m;
  if (!a || !b || *b <= 0) return std::nullopt;
  return *a / *b;
}

std::string GrossPercent(size_t gross, size_t pixels) {
  return pixels ? Fixed(100.0 * static_cast<double>(gross) / static_cast<double>(pixels), 2) + " %"
                : "—";
}

namespace {

std::vector<std::string> BandLabels(const MetricsOptions& options) {
  std::vector<std::string> labels;
  const auto& edges = options.band_edges_mm;
  for (size_t b = 0; b <= edges.size(); ++b) {
    const std::string lo = b == 0 ? "0" : FormatDouble(edges[b - 1]);
    labels.push_back(b < edges.size() ? lo + "–" + FormatDouble(edges[b]) + " mm"
                                      : "≥ " + lo + " mm");
  }
  return labels;
}

// The method's kind from its name ("rgf", "unet:/models/u" -> "unet").
std::string BaseName(const std::string& method) { return method.substr(0, method.find(':')); }

bool IsFilter(const std::string& method) {
  const std::string base = BaseName(method);
  return base == "bf" || base == "jbf" || base == "rgf";
}

}  // namespace

// The headline: every method on the same pixels (with raw: where the LQ measured).
TextTable SamePixelTable(const EvaluationResult& result) {
  TextTable t;
  t.header = {"method", "RMSE (mm)", "× raw", "MAE (mm)", "median (mm)"};
  for (const std::string& label : BandLabels(result.metrics_options)) t.header.push_back(label);
  for (const char* h : {"gross errors", "flicker (mm)", "frames", "pixels"}) t.header.push_back(h);
  for (size_t m = 0; m < result.methods.size(); ++m) {
    const MethodEvaluation& e = result.methods[m];
    const AggregateMetrics& a = e.same_pixels;
    const std::optional<double> ratio = CommonRatioToRaw(result, m);
    std::vector<std::string> row = {e.name, Mm(a.rmse_m), ratio ? Fixed(*ratio, 3) : "—",
                                    Mm(a.mae_m), Mm(a.median_m)};
    for (const double share : a.band_shares) row.push_back(Percent(share));
    row.push_back(GrossPercent(a.gross_pixels, a.pixels));
    row.push_back(Mm(a.flicker_m));
    row.push_back(std::to_string(a.scored_frames));
    row.push_back(std::to_string(a.pixels));
    t.rows.push_back(std::move(row));
  }
  return t;
}

// Second: every method on all the target pixels of the mask it gave a depth for (a method
// that fills holes is scored on more, and harder, pixels).
TextTable MethodTable(const EvaluationResult& result) {
  TextTable t;
  t.header = {"method",       "RMSE (mm)", "× raw",        "MAE (mm)", "median (mm)",
              "gross errors", "coverage",  "flicker (mm)", "frames"};
  for (size_t m = 0; m < result.methods.size(); ++m) {
    const MethodEvaluation& e = result.methods[m];
    const AggregateMetrics& a = e.metrics;
    const std::optional<double> ratio = RatioToRaw(result, m);
    t.rows.push_back({e.name, Mm(a.rmse_m), ratio ? Fixed(*ratio, 3) : "—", Mm(a.mae_m),
                      Mm(a.median_m), GrossPercent(a.gross_pixels, a.pixels), Fixed(a.coverage, 3),
                      Mm(a.flicker_m), std::to_string(a.scored_frames)});
  }
  return t;
}

// RMSE and gross errors per bin of target depth, from the same-pixel or the own-pixel
// metrics.
TextTable DistanceTable(const EvaluationResult& result, bool same_pixels) {
  TextTable t;
  t.header = {"target depth"};
  const double width = result.metrics_options.distance_bin_m;
  std::map<long, std::vector<std::string>> cells;  // bin index -> one cell per method
  for (size_t m = 0; m < result.methods.size(); ++m) {
    t.header.push_back(result.methods[m].name + " RMSE (mm), gross");
    const AggregateMetrics& a =
        same_pixels ? result.methods[m].same_pixels : result.methods[m].metrics;
    for (const DistanceBin& bin : a.distance_bins) {
      std::vector<std::string>& row = cells[std::lround(bin.min_m / width)];
      row.resize(result.methods.size(), "—");
      if (bin.rmse_m) {
        row[m] = Mm(bin.rmse_m, 1) + ", " + GrossPercent(bin.gross_pixels, bin.pixels) + " (" +
                 std::to_string(bin.pixels) + " px)";
      }
    }
  }
  for (auto& [index, values] : cells) {
    values.resize(result.methods.size(), "—");
    std::vector<std::string> row = {Fixed(static_cast<double>(index) * width, 1) + "–" +
                                    Fixed(static_cast<double>(index + 1) * width, 1) + " m"};
    row.insert(row.end(), values.begin(), values.end());
    t.rows.push_back(std::move(row));
  }
  return t;
}

// The tables' titles: what each one scores.
std::string SamePixelTitle(const EvaluationResult& result) {
  return RawIndex(result)
             ? "On the pixels the LQ measured (the same pixels for every method, in the mask)"
             : "On the pixels every method gave a depth for (the same pixels, in the mask)";
}
const char* const kAllPixelsTitle =
    "On all target pixels in the mask, hole filling included (each method on its own pixels)";

std::string MarkdownTables(const EvaluationResult& result) {
  std::string out;
  for (const std::string& w : result.warnings) out += "**Warning:** " + w + ".\n\n";
  out += SamePixelTitle(result) + ":\n\n" + ToMarkdown(SamePixelTable(result)) +
         "\nBy target depth, same pixels (pooled over frames):\n\n" +
         ToMarkdown(DistanceTable(result, true)) + "\n" + kAllPixelsTitle + ":\n\n" +
         ToMarkdown(MethodTable(result)) +
         "\nBy target depth, all target pixels in the mask (pooled over frames):\n\n" +
         ToMarkdown(DistanceTable(result, false));
  return out;
}

std::vector<std::pair<std::string, std::string>> MetricDefinitions(const MetricsOptions& o) {
  const std::vector<std::string> bands = BandLabels(o);
  std::string band_text;
  for (const std::string& b : bands) band_text += (band_text.empty() ? "" : ", ") + b;
  return {
      {"reference pixels R",
       "the pixels of a frame where the target (HQ depth reprojected into the LQ depth camera) "
       "is valid (> 0) and the mask is set"},
      {"scored pixels S",
       "the pixels of R where the method gave a depth (> 0); every error below is over S, "
       "e(p) = |prediction(p) − target(p)|"},
      {"RMSE (mm)",
       "per frame sqrt(mean over S of e²), then the mean over frames with S non-empty. This "
       "is the paper's \"MSE (mm)\" of Table 1: a root-mean-square error (its unit is mm, not "
       "mm²) per depth frame, averaged over frames"},
      {"× raw", "the method's RMSE divided by the raw LQ depth's RMSE (below 1 = better than raw)"},
      {"MAE (mm)", "per frame the mean of e over S, then the mean over frames"},
      {"median (mm)", "per frame the median of e over S, then the mean over frames"},
      {"error bands",
       "the share of all scored pixels of all frames (pooled) with e in " + band_text},
      {"coverage",
       "per frame |S| / |R|, the share of reference pixels the method gave a depth for, then "
       "the mean over frames: a method that leaves holes is scored on fewer pixels, and this "
       "shows it"},
      {"same pixels (the first table)",
       "every metric over only the pixels of R where every evaluated method gave a depth -- "
       "with raw among the methods, the pixels the LQ measured: every method is scored on "
       "exactly the same pixels, where the LQ saw something to denoise, and a method that "
       "fills holes is judged neither for nor by the holes it fills. The headline"},
      {"gross errors",
       "the share of the scored pixels (pooled over frames) with e > " +
           FormatDouble(100 * o.gross_relative) +
           " % of the target depth: another surface, not noise (a background painted into the "
           "subject, a hole filled with a wall, a target of the wrong surface)"},
      {"flicker (mm)",
       "for each pair of consecutive samples of a sequence (LQ frame numbers differing by 1): "
       "the mean of |prediction_t(p) − prediction_t−1(p)| over the static pixels, where both "
       "targets are valid, both masks set, both predictions valid and the target moved by "
       "less than " +
           FormatDouble(o.static_threshold_m * 1e3) +
           " mm; then the mean over pairs. Lower = steadier on surfaces that stood still"},
      {"by target depth",
       "pooled over all frames: sqrt(mean of e²) and the gross-error share over the scored "
       "pixels whose target depth falls in each " +
           FormatDouble(o.distance_bin_m) + " m bin"},
  };
}

// The verdict in one sentence, on the headline (same-pixel) scores: the best method, its
// RMSE, its ratio to raw and to the best filter, the split and the frames.
std::string VerdictSentence(const EvaluationResult& result) {
  std::optional<size_t> best, best_filter;
  for (size_t m = 0; m < result.methods.size(); ++m) {
    const auto& rmse = result.methods[m].common_rmse_m;
    if (!rmse) continue;
    if (!best || *rmse < *result.methods[*best].common_rmse_m) best = m;
    if (IsFilter(result.methods[m].name) &&
        (!best_filter || *rmse < *result.methods[*best_filter].common_rmse_m)) {
      best_filter = m;
    }
  }
  std::ostringstream out;
  if (!best) return "No method was scored on these samples.";
  const MethodEvaluation& b = result.methods[*best];
  out << "Best: <b>" << HtmlEscape(b.name) << "</b> at " << Mm(b.common_rmse_m, 1) << " mm RMSE";
  const std::optional<double> to_raw = CommonRatioToRaw(result, *best);
  if (to_raw && b.name != "raw") out << ", " << Fixed(*to_raw, 2) << "× raw";
  if (best_filter && *best_filter != *best) {
    const MethodEvaluation& f = result.methods[*best_filter];
    out << " and " << Fixed(*b.common_rmse_m / *f.common_rmse_m, 2) << "× the best tuned filter ("
        << HtmlEscape(f.name) << ", " << Mm(f.common_rmse_m, 1) << " mm)";
  } else if (best_filter) {
    out << " (the best tuned filter)";
  }
  out << ", on the " << HtmlEscape(FoldsText(result.folds)) << " split, " << b.common_frames
      << " frames, on the pixels " << (RawIndex(result) ? "the LQ measured" : "every method gave")
      << " (the same for every method).";
  // Flicker: say so when the best method flickers more than a filter.
  if (best_filter && b.same_pixels.flicker_m &&
      result.methods[*best_filter].same_pixels.flicker_m &&
      *b.same_pixels.flicker_m > *result.methods[*best_filter].same_pixels.flicker_m) {
    out << " It flickers more than " << HtmlEscape(result.methods[*best_filter].name) << " ("
        << Mm(b.same_pixels.flicker_m, 1) << " against "
        << Mm(result.methods[*best_filter].same_pixels.flicker_m, 1)
        << " mm between consecutive frames).";
  }
  return out.str();
}

}  // namespace pairdepth
