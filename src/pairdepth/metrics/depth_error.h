#pragma once
// The per-frame depth error: the one definition that the filter search minimises, the
// trainers validate with and the evaluation reports (averaged over frames, it is the
// paper's "MSE (mm)" of Table 1, there in millimetres). It lives below filters/, train/ and
// eval/ so that each uses the same arithmetic without linking the others (train/ would
// otherwise pull the filters' ximgproc for one metric).
//
// Depth is CV_32FC1 metres, 0 = no measurement.

#include <cstddef>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

namespace pairdepth {

// Root-mean-square error of one frame, in metres:
//   RMSE = sqrt( mean over P of (pred(p) − target(p))² ),
//   P = { p : target(p) > 0, mask(p) != 0, pred(p) > 0 },
// i.e. over the pixels where the target is valid, the mask is set (an empty `mask` sets
// every pixel) and the prediction is valid. Accumulated in double. Returns nullopt when
// P is empty: such a frame has no error to report and is skipped by averages.
// pred_m, target_m: CV_32FC1 of one size; mask: empty or CV_8UC1 of that size.
// `pixel_count`, when given, receives |P|.
std::optional<double> FrameRmseM(const cv::Mat& pred_m, const cv::Mat& target_m,
                                 const cv::Mat& mask = cv::Mat(), size_t* pixel_count = nullptr);

// The mean of the frames' RMSE values that are present (nullopt frames skipped);
// nullopt when none is.
std::optional<double> MeanFrameRmseM(const std::vector<std::optional<double>>& frame_rmse_m);

}  // namespace pairdepth
