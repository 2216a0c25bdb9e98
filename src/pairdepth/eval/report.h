#pragma once
// The evaluation report (paper Table 1 for our data), written to a folder:
//   report.json  every figure, the method parameters, the run's settings and timings
//   report.md    the table of methods, the RMSE by distance, the metric definitions
//   report.html  one self-contained page: the tables, the definitions, for a few frames a
//                grid (colour, each method, target; mask, each method's error heat-map on
//                one shared scale, target colour) and loss curves of any model folder
//                with a training_log.csv; images are embedded as base64 PNG and nothing
//                outside the page is referenced.
//   per_frame.csv one line per evaluated sample and method.

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "pairdepth/eval/evaluate.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/training_log.h"

namespace pairdepth {

struct ReportOptions {
  // Upper end of the error heat-maps' shared colour scale, mm; 0 = the 95th percentile of
  // the raw method's errors (or of all methods' without raw) over the shown frames, rounded
  // up to a multiple of 5 mm.
  double error_max_mm = 0.0;
  // Height of each picture in the HTML grid, pixels (images are scaled to it).
  int tile_height = 180;
  // Model folders whose MODEL/training_log.csv is plotted, besides the methods' ModelDir().
  std::vector<std::filesystem::path> model_dirs;
  // Anything about the run to record and show (dataset, split, command line, timings).
  Json run = Json::object();
  void Check() const;  // InputError naming the field
};

// The report's figures as JSON ("format": "pairdepth-eval-report").
Json ReportToJson(const EvaluationResult& result, const ReportOptions& options);

// The Markdown tables: one row per method (RMSE mm, its ratio to raw, MAE, median, the
// error bands, coverage, flicker, frames), then the RMSE by distance bin.
std::string MarkdownTables(const EvaluationResult& result);

// The metric definitions, as (term, definition) pairs, with the options' thresholds.
std::vector<std::pair<std::string, std::string>> MetricDefinitions(const MetricsOptions& options);

// The self-contained HTML page. Before its collapsed details it holds
// kReportSectionMarker, where AddReportSection puts what later stages add (the demo's
// reconstructions).
std::string ReportHtml(const EvaluationResult& result, const ReportOptions& options);
inline constexpr const char* kReportSectionMarker = "<!-- pairdepth: later sections -->";

// Inserts `section_html` (an <h2> and what follows it; self-contained: images as data
// URIs) into REPORT_DIR/report.html before its details, atomically. InputError naming the
// file when it is missing or has no marker.
void AddReportSection(const std::filesystem::path& report_dir, const std::string& section_html);

// Writes the report folder at `report_dir`, staged and moved into place when complete
// (util/files.h StagedDirectory): an existing folder is refused unless `force`.
void WriteReport(const EvaluationResult& result, const ReportOptions& options,
                 const std::filesystem::path& report_dir, bool force);

}  // namespace pairdepth
