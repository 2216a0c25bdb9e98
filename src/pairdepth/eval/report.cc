#include "pairdepth/eval/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

#include "pairdepth/eval/report_tables.h"
#include "pairdepth/io/html.h"
#include "pairdepth/io/visualize.h"
#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {
namespace {

namespace fs = std::filesystem;

cv::Mat ScaleToHeight(const cv::Mat& image, int height) {
  if (image.rows == height) return image;
  cv::Mat out;
  const int width = std::max(1, image.cols * height / image.rows);
  cv::resize(image, out, cv::Size(width, height), 0, 0,
             height > image.rows ? cv::INTER_NEAREST : cv::INTER_AREA);
  return out;
}

// The 2nd and 98th percentiles of the valid target depth: one colour range per frame.
std::pair<double, double> DepthRange(const cv::Mat& target_m) {
  std::vector<float> values;
  for (int y = 0; y < target_m.rows; ++y) {
    const float* row = target_m.ptr<float>(y);
    for (int x = 0; x < target_m.cols; ++x) {
      if (row[x] > 0.0f) values.push_back(row[x]);
    }
  }
  if (values.size() < 10) return {0.3, 4.0};
  std::sort(values.begin(), values.end());
  const double lo = values[values.size() / 50];
  return {lo, std::max(lo + 0.05, static_cast<double>(values[values.size() * 49 / 50]))};
}

cv::Mat ScoredMask(const cv::Mat& pred_m, const SampleImages& im) {
  cv::Mat valid = (pred_m > 0.0f) & (im.target_depth_m > 0.0f);
  if (!im.mask.empty()) valid &= im.mask > 0;
  return valid;
}

double ErrorScaleMm(const EvaluationResult& result, const ReportOptions& options) {
  if (options.error_max_mm > 0) return options.error_max_mm;
  const std::optional<size_t> raw = RawIndex(result);
  std::vector<float> errors;
  for (const VisualSample& v : result.visuals) {
    for (size_t m = 0; m < v.predictions_m.size(); ++m) {
      if (raw && m != *raw) continue;
      cv::Mat error;
      cv::absdiff(v.predictions_m[m], v.images.target_depth_m, error);
      const cv::Mat valid = ScoredMask(v.predictions_m[m], v.images);
      for (int y = 0; y < error.rows; ++y) {
        for (int x = 0; x < error.cols; ++x) {
          if (valid.at<uchar>(y, x)) errors.push_back(error.at<float>(y, x) * 1e3f);
        }
      }
    }
  }
  if (errors.empty()) return 50.0;
  const size_t k = errors.size() * 95 / 100;
  std::nth_element(errors.begin(), errors.begin() + static_cast<std::ptrdiff_t>(k), errors.end());
  return std::max(5.0, 5.0 * std::ceil(errors[k] / 5.0));
}

std::vector<fs::path> ModelDirs(const EvaluationResult& result, const ReportOptions& options) {
  std::vector<fs::path> dirs = options.model_dirs;
  for (const MethodEvaluation& m : result.methods) {
    if (!m.model_dir.empty()) dirs.push_back(m.model_dir);
  }
  std::vector<fs::path> unique;
  for (const fs::path& d : dirs) {
    const fs::path normal = fs::absolute(d).lexically_normal();
    if (std::find(unique.begin(), unique.end(), normal) == unique.end()) unique.push_back(normal);
  }
  return unique;
}

cv::Mat PlotTrainingLog(const TrainingLog& log, const std::string& title) {
  std::vector<double> x = log.step;
  const bool have_steps =
      std::any_of(x.begin(), x.end(), [](double v) { return std::isfinite(v); });
  if (!have_steps) x = log.epoch;
  std::vector<double> train_mm;
  for (const double v : log.train_l1_m) train_mm.push_back(v * 1e3);
  std::vector<PlotSeries> series = {
      {x, train_mm, "train L1 (mm)", cv::Scalar(200, 90, 30)},
      {x, log.val_rmse_mm, "validation RMSE (mm)", cv::Scalar(40, 40, 220)},
      {x, log.val_mae_mm, "validation MAE (mm)", cv::Scalar(40, 160, 40)}};
  PlotOptions options;
  options.title = title;
  options.x_label = have_steps ? "step" : "epoch";
  options.y_label = "mm";
  return PlotLines(series, options);
}

}  // namespace

void ReportOptions::Check() const {
  if (!std::isfinite(error_max_mm) || error_max_mm < 0) {
    THROW_INPUT_ERROR << "error scale: must be >= 0 mm (0 = automatic), got " << error_max_mm;
  }
  if (tile_height < 16 || tile_height > 2000) {
    THROW_INPUT_ERROR << "tile height: must be in [16, 2000] pixels, got " << tile_height;
  }
  for (const fs::path& dir : model_dirs) {
    if (!fs::is_regular_file(dir / kTrainingLogName)) {
      THROW_INPUT_ERROR << (dir / kTrainingLogName).string()
                        << ": file does not exist (a model folder holds the trainer's log)";
    }
  }
}

Json ReportToJson(const EvaluationResult& result, const ReportOptions& options) {
  Json methods = Json::array();
  for (size_t m = 0; m < result.methods.size(); ++m) {
    const MethodEvaluation& e = result.methods[m];
    const std::optional<double> ratio = RatioToRaw(result, m);
    const std::optional<double> common_ratio = CommonRatioToRaw(result, m);
    methods.push_back(
        {{"name", e.name},
         {"info", e.info},
         {"model_dir", e.model_dir.string()},
         {"predict_s", e.predict_s},
         {"ratio_to_raw", ratio ? Json(*ratio) : Json(nullptr)},
         {"common_rmse_mm", e.common_rmse_m ? Json(*e.common_rmse_m * 1e3) : Json(nullptr)},
         {"common_ratio_to_raw", common_ratio ? Json(*common_ratio) : Json(nullptr)},
         {"common_frames", e.common_frames},
         {"common_pixels", e.common_pixels},
         {"same_pixels", AggregateMetricsToJson(e.same_pixels, result.metrics_options)},
         {"metrics", AggregateMetricsToJson(e.metrics, result.metrics_options)}});
  }
  std::vector<std::string> sequences;
  for (const DatasetSample& s : result.samples) {
    if (std::find(sequences.begin(), sequences.end(), s.sequence) == sequences.end()) {
      sequences.push_back(s.sequence);
    }
  }
  Json definitions = Json::object();
  for (const auto& [term, text] : MetricDefinitions(result.metrics_options)) {
    definitions[term] = text;
  }
  const MetricsOptions& mo = result.metrics_options;
  return Json{{"format", "pairdepth-eval-report"},
              {"version", 1},
              {"run", options.run},
              {"split", FoldsText(result.folds)},
              {"split_samples", result.split_samples},
              {"evaluated_samples", result.samples.size()},
              {"consecutive_pairs", result.consecutive_pairs},
              {"sequences", sequences},
              {"metrics_options",
               {{"band_edges_mm", mo.band_edges_mm},
                {"distance_bin_m", mo.distance_bin_m},
                {"static_threshold_m", mo.static_threshold_m},
                {"gross_relative", mo.gross_relative}}},
              {"methods", methods},
              {"reference_pixels", result.reference_pixels},
              {"reference_without_lq_share", result.ReferenceWithoutLqShare()},
              {"warnings", result.warnings},
              {"definitions", definitions},
              {"load_s", result.load_s},
              {"evaluate_s", result.elapsed_s}};
}

namespace {

// RMSE per method as an inline SVG bar chart: the same pixels (dark) and each method's
// own pixels (light), scaled to the largest; width follows the page.
std::string RmseBarChartSvg(const EvaluationResult& result) {
  double largest = 0.0;
  for (const MethodEvaluation& m : result.methods) {
    if (m.common_rmse_m) largest = std::max(largest, *m.common_rmse_m);
    if (m.metrics.rmse_m) largest = std::max(largest, *m.metrics.rmse_m);
  }
  if (!(largest > 0.0)) return "";
  const int label_w = 150, bar_h = 14, gap = 10, width = 900, plot_w = width - label_w - 90;
  const int row_h = 2 * bar_h + gap;
  const int height = static_cast<int>(result.methods.size()) * row_h + 30;
  std::ostringstream svg;
  svg << "<svg class=\"chart\" viewBox=\"0 0 " << width << " " << height
      << "\" role=\"img\" aria-label=\"RMSE per method\" font-family=\"sans-serif\" "
         "font-size=\"12\">\n";
  for (size_t i = 0; i < result.methods.size(); ++i) {
    const MethodEvaluation& m = result.methods[i];
    const int y = static_cast<int>(i) * row_h;
    svg << "<text x=\"" << label_w - 8 << "\" y=\"" << y + bar_h + 4 << "\" text-anchor=\"end\">"
        << HtmlEscape(m.name.size() > 22 ? m.name.substr(0, 21) + "…" : m.name) << "</text>\n";
    const std::pair<const std::optional<double>*, const char*> bars[] = {
        {&m.common_rmse_m, "#2b6cb0"}, {&m.metrics.rmse_m, "#9ec5ea"}};
    for (int k = 0; k < 2; ++k) {
      const std::optional<double>& v = *bars[k].first;
      if (!v) continue;
      const int w = std::max(1, static_cast<int>(std::lround(plot_w * *v / largest)));
      svg << "<rect x=\"" << label_w << "\" y=\"" << y + k * bar_h << "\" width=\"" << w
          << "\" height=\"" << bar_h - 2 << "\" fill=\"" << bars[k].second << "\"/>"
          << "<text x=\"" << label_w + w + 4 << "\" y=\"" << y + k * bar_h + bar_h - 3 << "\">"
          << Mm(v, 1) << "</text>\n";
    }
  }
  const int legend_y = static_cast<int>(result.methods.size()) * row_h + 12;
  svg << "<rect x=\"" << label_w << "\" y=\"" << legend_y << "\" width=\"12\" height=\"12\" "
      << "fill=\"#2b6cb0\"/><text x=\"" << label_w + 16 << "\" y=\"" << legend_y + 11
      << "\">RMSE (mm), same pixels</text><rect x=\"" << label_w + 210 << "\" y=\"" << legend_y
      << "\" width=\"12\" height=\"12\" fill=\"#9ec5ea\"/><text x=\"" << label_w + 226 << "\" y=\""
      << legend_y + 11 << "\">RMSE (mm), each method's own pixels</text>\n</svg>\n";
  return svg.str();
}

// --- The HTML page (ReportHtml), section by section.

// The page's head and style, through the opening of the body and its title.
constexpr char kHtmlHead[] =
    "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    "<meta name=\"viewport\" content=\"width=device-width\">"
    "<title>pairdepth evaluation</title>\n<style>\n"
    "body{font-family:sans-serif;margin:1.2em;color:#222;max-width:1500px}\n"
    "table{border-collapse:collapse;margin:0.5em 0 1.2em}\n"
    "th,td{border:1px solid #ccc;padding:3px 8px}\n"
    "table.num td{text-align:right}table.num td:first-child{text-align:left}\n"
    "th{background:#f0f0f0}\n"
    ".scroll{overflow-x:auto;max-width:100%}\n"
    "p.verdict{font-size:1.15em;background:#eef5fb;border-left:4px solid #2b6cb0;"
    "padding:8px 12px}\n"
    "svg.chart{width:100%;max-width:900px;height:auto;display:block;margin:0.5em 0}\n"
    "table.grid{width:100%;table-layout:fixed;border-collapse:collapse}\n"
    "table.grid td{border:none;padding:2px;vertical-align:top;text-align:center;"
    "font-size:11px;overflow-wrap:anywhere}\n"
    "table.grid td.bar{width:6%}\n"
    "table.grid img{width:100%;height:auto;display:block}\n"
    "table.kv{margin:0.2em 0}table.kv th{text-align:left;font-weight:normal;"
    "background:#f7f7f7}\n"
    "details{margin:0.6em 0}summary{font-weight:bold;cursor:pointer;font-size:1.1em}\n"
    "dt{font-weight:bold;margin-top:0.4em}\n"
    "p.warning{background:#fff3cd;border:1px solid #e0c060;padding:6px 10px}\n"
    "</style></head><body>\n<h1>Depth evaluation</h1>\n";

// What a person opens the page for: the verdict, the chart, the warnings and the tables.
std::string SummaryHtml(const EvaluationResult& result) {
  std::ostringstream html;
  html << "<p class=\"verdict\" id=\"verdict\">" << VerdictSentence(result) << "</p>\n";
  html << RmseBarChartSvg(result);
  for (const std::string& w : result.warnings) {
    html << "<p class=\"warning\"><b>Warning:</b> " << HtmlEscape(w) << ".</p>\n";
  }
  html << "<h2>" << HtmlEscape(SamePixelTitle(result)) << "</h2>\n<div class=\"scroll\">"
       << ToHtml(SamePixelTable(result)) << "</div>";
  html << "<h2>" << HtmlEscape(kAllPixelsTitle) << "</h2>\n<div class=\"scroll\">"
       << ToHtml(MethodTable(result)) << "</div>";
  html << "<h3>By target depth, same pixels</h3>\n<div class=\"scroll\">"
       << ToHtml(DistanceTable(result, true)) << "</div>";
  html << "<h3>By target depth, all target pixels in the mask</h3>\n<div class=\"scroll\">"
       << ToHtml(DistanceTable(result, false)) << "</div>";
  return html.str();
}

// One cell of a frame's grid: the caption over the image, scaled to `height`.
std::string ImageCell(const cv::Mat& image, const std::string& caption, int height,
                      const char* css = nullptr) {
  std::ostringstream html;
  html << "<td" << (css ? std::string(" class=\"") + css + "\"" : std::string()) << ">"
       << HtmlEscape(caption) << "<br><img alt=\"" << HtmlEscape(caption) << "\" src=\""
       << PngDataUri(ScaleToHeight(image, height)) << "\"></td>";
  return html.str();
}

// The cell of one method's |depth − target| on one frame: the heat-map on the scored
// pixels (grey elsewhere) on the scale 0..error_max_mm, gross errors (off by more than
// gross_relative x the target depth) in magenta, captioned with its RMSE and gross share.
std::string ErrorCell(const cv::Mat& pred_m, const SampleImages& im, const std::string& name,
                      int height, double error_max_mm, double gross_relative) {
  cv::Mat error;
  cv::absdiff(pred_m, im.target_depth_m, error);
  const cv::Mat valid = ScoredMask(pred_m, im);
  const std::optional<double> rmse = FrameRmseM(pred_m, im.target_depth_m, im.mask);
  // The bar's labels are drawn at the map's size: scale the map first so they stay
  // legible. Gross errors (another surface) in magenta over the heat-map.
  const cv::Mat gross = valid & (error > im.target_depth_m * gross_relative);
  const int gross_count = cv::countNonZero(gross), scored = cv::countNonZero(valid);
  cv::Mat error_big, valid_big, gross_big;
  const cv::Size size(std::max(1, error.cols * height / error.rows), height);
  cv::resize(error, error_big, size, 0, 0, cv::INTER_NEAREST);
  cv::resize(valid, valid_big, size, 0, 0, cv::INTER_NEAREST);
  cv::resize(gross, gross_big, size, 0, 0, cv::INTER_NEAREST);
  cv::Mat heat = ColorizeError(error_big, valid_big, error_max_mm * 1e-3, 1e3, "mm");
  cv::Mat gross_in_heat(heat.size(), CV_8UC1, cv::Scalar(0));
  gross_big.copyTo(gross_in_heat(cv::Rect(0, 0, gross_big.cols, gross_big.rows)));
  heat.setTo(cv::Scalar(255, 0, 255), gross_in_heat);
  return ImageCell(heat,
                   "|" + name + " − target|, RMSE " + Mm(rmse, 1) + " mm, gross " +
                       GrossPercent(static_cast<size_t>(gross_count), static_cast<size_t>(scored)),
                   height);
}

// One frame's grid: LQ colour, each method's depth, the target and the depth bar on top;
// the mask, each method's error (ErrorCell) and the target colour below.
std::string FrameGridHtml(const VisualSample& v, const EvaluationResult& result, int h,
                          double error_max_mm) {
  const SampleImages& im = v.images;
  const auto [lo, hi] = DepthRange(im.target_depth_m);
  char title[256];
  std::snprintf(title, sizeof title, "%s, LQ frame %lld (dt %+.1f ms)", v.sample.sequence.c_str(),
                v.sample.lq_index, v.sample.dt_s * 1e3);
  std::ostringstream html;
  html << "<h3>" << HtmlEscape(title) << "</h3>\n<table class=\"grid\"><tr>";
  html << ImageCell(im.lq_color, "LQ colour", h);
  for (size_t m = 0; m < result.methods.size(); ++m) {
    html << ImageCell(ColorizeDepth(v.predictions_m[m], lo, hi), result.methods[m].name, h);
  }
  html << ImageCell(ColorizeDepth(im.target_depth_m, lo, hi), "target", h);
  char top[32], bottom[32];
  std::snprintf(top, sizeof top, "%.2f m", hi);
  std::snprintf(bottom, sizeof bottom, "%.2f m", lo);
  // About 3:4 so that, in its narrow column, the bar is as tall as the depth tiles.
  html << ImageCell(ColorBar(h, std::max(12, h / 12), cv::COLORMAP_TURBO, top, bottom,
                             std::max(48, 3 * h / 4 - std::max(12, h / 12) - 6)),
                    "depth", h, "bar");
  html << "</tr>\n<tr>";
  cv::Mat masked = im.lq_color.clone();
  if (!im.mask.empty()) {
    cv::Mat dim = masked * 0.35;
    dim.copyTo(masked, im.mask == 0);
  }
  html << ImageCell(masked, "mask", h);
  for (size_t m = 0; m < result.methods.size(); ++m) {
    html << ErrorCell(v.predictions_m[m], im, result.methods[m].name, h, error_max_mm,
                      result.metrics_options.gross_relative);
  }
  html << ImageCell(im.target_color, "target colour", h);
  html << "<td class=\"bar\"></td></tr></table>\n";
  return html.str();
}

// The frames kept for pictures: what the tiles show, then one grid per frame; the grid
// takes the page's width. Empty without visual samples.
std::string FramesHtml(const EvaluationResult& result, const ReportOptions& options) {
  if (result.visuals.empty()) return "";
  const double error_max_mm = ErrorScaleMm(result, options);
  bool regional = false;
  for (const MethodEvaluation& m : result.methods) regional |= m.info.contains("region");
  std::ostringstream html;
  html << "<h2>Frames</h2>\n<p>Top row: LQ colour, each method's depth and the target "
          "(one colour range per frame: the target's 2nd–98th percentile, its bar at the "
          "end; black = no depth"
       << (regional ? "; the filters run on the scored pixels' box grown by a few kernel radii "
                      "only, black outside it"
                    : "")
       << "). Bottom row: the mask (darkened outside), each method's "
          "|depth − target| on the scored pixels (grey: not scored) on one shared scale of 0–"
       << FormatDouble(error_max_mm) << " mm, gross errors (off by more than "
       << FormatDouble(100 * result.metrics_options.gross_relative)
       << " % of the target depth) in magenta, and the target colour.</p>\n";
  for (const VisualSample& v : result.visuals) {
    html << FrameGridHtml(v, result, options.tile_height, error_max_mm);
  }
  return html.str();
}

// The loss curves of every model folder (ModelDirs); empty when there is none.
std::string TrainingCurvesHtml(const EvaluationResult& result, const ReportOptions& options) {
  std::ostringstream html;
  bool curves_header = false;
  for (const fs::path& dir : ModelDirs(result, options)) {
    if (!curves_header) {
      html << "<h2>Training curves</h2>\n";
      curves_header = true;
    }
    const fs::path csv = dir / kTrainingLogName;
    if (!fs::is_regular_file(csv)) {
      html << "<p>" << HtmlEscape(dir.string()) << ": no " << kTrainingLogName << ".</p>\n";
      continue;
    }
    const TrainingLog log = ReadTrainingLog(csv);
    html << "<p><img style=\"max-width:100%;height:auto\" alt=\"training curves\" src=\""
         << PngDataUri(PlotTrainingLog(log, dir.filename().string())) << "\"></p>\n";
  }
  return html.str();
}

// The details, collapsed: the run's settings, the methods' tuned parameters, the terms.
std::string DetailsHtml(const EvaluationResult& result, const ReportOptions& options) {
  std::ostringstream html;
  html << "<h2>Details</h2>\n<details><summary>Run settings</summary>\n<table class=\"kv\">"
       << "<tr><th>split</th><td>" << HtmlEscape(FoldsText(result.folds)) << "</td></tr>"
       << "<tr><th>samples</th><td>" << result.samples.size() << " evaluated of "
       << result.split_samples << " in the split; " << result.consecutive_pairs
       << " consecutive pairs for flicker</td></tr>";
  for (const auto& [key, value] : options.run.items()) {
    html << "<tr><th>" << HtmlEscape(key) << "</th><td>";
    html << JsonAsHtml(value);
    html << "</td></tr>";
  }
  html << "</table></details>\n<details><summary>Methods: tuned parameters and "
          "details</summary>\n<table><tr><th>method</th><th>details</th><th>predict time</th>"
          "</tr>\n";
  for (const MethodEvaluation& m : result.methods) {
    html << "<tr><td>" << HtmlEscape(m.name) << "</td><td>";
    html << JsonAsHtml(m.info);
    html << "</td><td>" << Fixed(m.predict_s, 2) << " s</td></tr>\n";
  }
  html << "</table></details>\n<details><summary>Definitions</summary>\n<dl>\n";
  for (const auto& [term, text] : MetricDefinitions(result.metrics_options)) {
    html << "<dt>" << HtmlEscape(term) << "</dt><dd>" << HtmlEscape(text) << "</dd>\n";
  }
  html << "</dl></details>\n";
  return html.str();
}

}  // namespace

std::string ReportHtml(const EvaluationResult& result, const ReportOptions& options) {
  return kHtmlHead + SummaryHtml(result) + FramesHtml(result, options) +
         TrainingCurvesHtml(result, options) + kReportSectionMarker + "\n" +
         DetailsHtml(result, options) + "</body></html>\n";
}

void AddReportSection(const fs::path& report_dir, const std::string& section_html) {
  const fs::path path = report_dir / "report.html";
  std::string html = ReadTextFile(path);
  const size_t at = html.find(kReportSectionMarker);
  if (at == std::string::npos) {
    THROW_INPUT_ERROR << path.string()
                      << ": no place for another section (a report of an older pairdepth; "
                         "rerun pairdepth eval)";
  }
  html.insert(at, section_html);
  WriteFileAtomic(path, html, true);
}

void WriteReport(const EvaluationResult& result, const ReportOptions& options,
                 const fs::path& report_dir, bool force) {
  options.Check();
  StagedDirectory staged(report_dir, force);
  const fs::path& dir = staged.path();
  WriteJsonFile(dir / "report.json", ReportToJson(result, options), false);

  std::string md = "# Depth evaluation\n\nSplit " + FoldsText(result.folds) + ": " +
                   std::to_string(result.samples.size()) + " samples evaluated of " +
                   std::to_string(result.split_samples) + ".\n\n" + MarkdownTables(result) +
                   "\n## Definitions\n\n";
  for (const auto& [term, text] : MetricDefinitions(result.metrics_options)) {
    md += "- **" + term + "**: " + text + "\n";
  }
  md += "\nPictures of frames and training curves: report.html.\n";
  WriteFileAtomic(dir / "report.md", md, false);
  WriteFileAtomic(dir / "report.html", ReportHtml(result, options), false);

  std::string csv =
      "sequence,lq_index,lq_frame,method,reference_pixels,pixels,coverage,rmse_mm,"
      "mae_mm,median_mm\n";
  for (const MethodEvaluation& m : result.methods) {
    for (size_t i = 0; i < result.samples.size(); ++i) {
      const DatasetSample& s = result.samples[i];
      const FrameMetrics& f = m.frames[i];
      csv += s.sequence + "," + std::to_string(s.lq_index) + "," + std::to_string(s.lq_frame) +
             "," + m.name + "," + std::to_string(f.reference_pixels) + "," +
             std::to_string(f.pixels) + "," + Fixed(f.coverage, 4) + "," +
             (f.rmse_m ? Fixed(*f.rmse_m * 1e3, 3) : "") + "," +
             (f.pixels ? Fixed(f.mae_m * 1e3, 3) : "") + "," +
             (f.pixels ? Fixed(f.median_m * 1e3, 3) : "") + "\n";
    }
  }
  WriteFileAtomic(dir / "per_frame.csv", csv, false);
  staged.Commit();
}

}  // namespace pairdepth
