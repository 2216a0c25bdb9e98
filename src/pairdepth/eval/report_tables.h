#pragma once
// The evaluation report's text, internal to eval/: its tables (every method on the same
// pixels, on its own pixels, by target depth), the one-sentence verdict, and the number
// formats they share; report.cc lays them out as Markdown and HTML. (MarkdownTables and
// MetricDefinitions, defined in report_tables.cc, are declared in report.h.)

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "pairdepth/eval/evaluate.h"
#include "pairdepth/eval/report.h"
#include "pairdepth/io/html.h"

namespace pairdepth {

// "%.*f".
std::string Fixed(double value, int decimals);
// Metres as millimetres with `decimals`, "—" when absent.
std::string Mm(const std::optional<double>& value_m, int decimals = 2);
// A share as "12.3 %".
std::string Percent(double share);
// gross / pixels as "1.23 %", "—" without pixels.
std::string GrossPercent(size_t gross, size_t pixels);

// The index of the method named "raw", if evaluated.
std::optional<size_t> RawIndex(const EvaluationResult& result);
// Method m's RMSE over raw's, on each one's own pixels / on the same pixels.
std::optional<double> RatioToRaw(const EvaluationResult& result, size_t m);
std::optional<double> CommonRatioToRaw(const EvaluationResult& result, size_t m);

// The headline: every method on the same pixels (with raw: where the LQ measured).
TextTable SamePixelTable(const EvaluationResult& result);
// Every method on all the target pixels of the mask it gave a depth for.
TextTable MethodTable(const EvaluationResult& result);
// RMSE and gross errors per bin of target depth, same-pixel or own-pixel metrics.
TextTable DistanceTable(const EvaluationResult& result, bool same_pixels);
// The titles of the same-pixel and the own-pixel tables.
std::string SamePixelTitle(const EvaluationResult& result);
extern const char* const kAllPixelsTitle;

// The verdict in one sentence of HTML, on the headline (same-pixel) scores: the best
// method, its RMSE, its ratio to raw and to the best filter, the split and the frames, and
// whether it flickers more than that filter.
std::string VerdictSentence(const EvaluationResult& result);

}  // namespace pairdepth
