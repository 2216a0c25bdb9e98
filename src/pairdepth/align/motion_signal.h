#pragma once
// The motion of a recording over time and the cross-correlation of two such signals: the
// aligner's pre-search (step 1 of aligner.h), which finds the clock offset Δ to a few
// frames when the allowed offset exceeds the feature search window, so that clocks
// seconds apart still align.

#include <string>
#include <utility>
#include <vector>

#include "pairdepth/io/recording.h"

namespace pairdepth {

// Mean absolute difference of consecutive frames (grey, 80 × 60, 8-bit levels), at the
// midpoint times (seconds on the recording's clock).
struct MotionSignal {
  std::vector<double> times_s;
  std::vector<double> values;
};

// The motion signal of every frame of `recording` (decoded reduced, in parallel, with a
// progress bar named `progress_label`).
MotionSignal ComputeMotionSignal(const Recording& recording, const std::string& progress_label);

// Normalised cross-correlation of the two signals over lags, the Δ candidates in
// centre ± half_range (a 5 ms grid; t_lq = t_hq + Δ); a lag leaving under 0.5 s of
// overlap is skipped. Returns the best lag and its correlation (−2 when no lag counts).
std::pair<double, double> CrossCorrelateMotion(const MotionSignal& lq, const MotionSignal& hq,
                                               double centre_s, double half_range_s);

}  // namespace pairdepth
