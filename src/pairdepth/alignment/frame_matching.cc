#include "pairdepth/alignment/frame_matching.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "pairdepth/util/check.h"
#include "pairdepth/util/strings.h"

namespace pairdepth {

std::string CheckTimeline(const std::vector<double>& times_s) {
  if (times_s.empty()) return "the recording has no frames";
  for (size_t i = 0; i < times_s.size(); ++i) {
    std::ostringstream message;
    if (!std::isfinite(times_s[i])) {
      message << "frame " << i << ": timestamp is not finite";
      return message.str();
    }
    if (i > 0 && !(times_s[i] > times_s[i - 1])) {
      message << "frame " << i << ": timestamp " << FormatDouble(times_s[i])
              << " s does not increase (previous " << FormatDouble(times_s[i - 1]) << " s)";
      return message.str();
    }
  }
  return "";
}

std::vector<FrameMatch> MatchFrames(const std::vector<double>& lq_times_s,
                                    const std::vector<double>& hq_times_s, double time_offset_s) {
  THROW_CHECK_MSG(CheckTimeline(hq_times_s).empty(), CheckTimeline(hq_times_s));
  THROW_CHECK_MSG(lq_times_s.empty() || CheckTimeline(lq_times_s).empty(),
                  CheckTimeline(lq_times_s));
  std::vector<FrameMatch> matches;
  matches.reserve(lq_times_s.size());
  size_t j = 0;  // both timelines increase, so the nearest HQ frame only moves forward
  for (size_t i = 0; i < lq_times_s.size(); ++i) {
    const double t = lq_times_s[i] - time_offset_s;  // in the HQ clock
    while (j + 1 < hq_times_s.size() &&
           std::abs(hq_times_s[j + 1] - t) < std::abs(hq_times_s[j] - t)) {
      ++j;
    }
    matches.push_back({i, j, t - hq_times_s[j]});
  }
  return matches;
}

bool BracketFrame(const std::vector<double>& hq_times_s, double lq_time_s, double time_offset_s,
                  FrameBracket* bracket) {
  const double t = lq_time_s - time_offset_s;
  if (hq_times_s.size() < 2 || t < hq_times_s.front() || t >= hq_times_s.back()) return false;
  const size_t j1 = static_cast<size_t>(std::upper_bound(hq_times_s.begin(), hq_times_s.end(), t) -
                                        hq_times_s.begin());
  bracket->hq0 = j1 - 1;
  bracket->hq1 = j1;
  bracket->alpha = (t - hq_times_s[j1 - 1]) / (hq_times_s[j1] - hq_times_s[j1 - 1]);
  return true;
}

double TimeOverlapS(const std::vector<double>& lq_times_s, const std::vector<double>& hq_times_s,
                    double time_offset_s) {
  if (lq_times_s.empty() || hq_times_s.empty()) return 0.0;
  const double begin = std::max(lq_times_s.front(), hq_times_s.front() + time_offset_s);
  const double end = std::min(lq_times_s.back(), hq_times_s.back() + time_offset_s);
  return std::max(0.0, end - begin);
}

}  // namespace pairdepth
