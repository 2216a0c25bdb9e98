#pragma once
// Temporal frame matching Φ (paper section 4.2): with the clocks related by a constant
// offset Δ (t_lq = t_hq + Δ), LQ frame i is paired with the HQ frame whose shifted
// timestamp t_hq[j] + Δ is nearest to t_lq[i]. Frame rates may differ and drift, frames
// may be dropped: only the timestamps matter, and the time gap of every match is kept so
// that later stages (the ground-truth builder's 15 ms filter) can reject poor pairs.

#include <cstddef>
#include <string>
#include <vector>

namespace pairdepth {

struct FrameMatch {
  size_t lq = 0;      // LQ frame (position in the recording)
  size_t hq = 0;      // HQ frame Φ(lq; Δ)
  double dt_s = 0.0;  // t_lq − (t_hq + Δ): signed time gap of the pair
};

// Φ for every LQ frame. Both lists must be strictly increasing (CheckError otherwise);
// `hq_times_s` must not be empty. Ties go to the earlier HQ frame. O(N + M).
std::vector<FrameMatch> MatchFrames(const std::vector<double>& lq_times_s,
                                    const std::vector<double>& hq_times_s, double time_offset_s);

// The HQ frames j0 = j1 − 1 and j1 whose shifted timestamps bracket t (t_hq[j0] + Δ <= t <
// t_hq[j1] + Δ), and the interpolation weight α = (t − Δ − t_hq[j0]) / (t_hq[j1] − t_hq[j0])
// in [0, 1). Returns false when t − Δ lies outside the HQ recording.
struct FrameBracket {
  size_t hq0 = 0, hq1 = 0;
  double alpha = 0.0;
};
bool BracketFrame(const std::vector<double>& hq_times_s, double lq_time_s, double time_offset_s,
                  FrameBracket* bracket);

// Empty when `times_s` is usable as a recording's timeline (non-empty, finite, strictly
// increasing), else a message naming the first problem and its frame ("frame 12: timestamp
// 3.2 s does not increase (previous 3.2 s)").
std::string CheckTimeline(const std::vector<double>& times_s);

// Length of the time interval both recordings cover when the HQ timeline is shifted by Δ
// (0 when they do not overlap).
double TimeOverlapS(const std::vector<double>& lq_times_s, const std::vector<double>& hq_times_s,
                    double time_offset_s);

}  // namespace pairdepth
