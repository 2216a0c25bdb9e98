#pragma once
// Pictures for people: colour-mapped depth, error heat-maps and labelled contact sheets,
// for the PNGs that commands write beside their results (--preview, --check, reports).

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace pairdepth {

// Depth (CV_32FC1 metres, 0 = missing) -> CV_8UC3 BGR with the Turbo colour map over
// [min_m, max_m]; missing pixels are black.
cv::Mat ColorizeDepth(const cv::Mat& depth_m, double min_m, double max_m);

// An error map (CV_32FC1, e.g. |LQ − target| in metres) as a heat-map: the Inferno colour
// map over [0, max_value] (larger values saturate), pixels where `valid` (CV_8UC1) is 0 in
// mid grey, and a colour bar on the right labelled from 0 to max_value × label_scale
// followed by `unit` ("0 … 50 mm"). Returns CV_8UC3, wider than the map by the bar.
cv::Mat ColorizeError(const cv::Mat& error, const cv::Mat& valid, double max_value,
                      double label_scale, const std::string& unit);

// A vertical colour bar of OpenCV colour map `colormap` (cv::COLORMAP_TURBO for
// ColorizeDepth's colours, INFERNO for the errors), `height` pixels high and `bar_width`
// wide, highest value at the top, with the two labels beside it ("2.5 m" / "0.8 m") in a
// dark panel `label_width` wide, or wider where the labels need it (their font grows with
// the height). CV_8UC3.
cv::Mat ColorBar(int height, int bar_width, int colormap, const std::string& top_label,
                 const std::string& bottom_label, int label_width = 48);

// A picture with a caption strip above it.
struct Tile {
  cv::Mat image;  // CV_8UC3 (or CV_8UC1, converted)
  std::string caption;
};

// Lays tiles out in rows of `columns`, each scaled to `tile_height` pixels high (keeping
// its aspect ratio), with its caption above. Returns CV_8UC3.
cv::Mat MakeContactSheet(const std::vector<Tile>& tiles, int columns, int tile_height);

// A line plot (loss curves over Δ, training curves), as a CV_8UC3 picture with axes,
// ticks and labels.
struct PlotSeries {
  std::vector<double> x, y;                    // equal lengths; non-finite points are skipped
  std::string label;                           // shown in the legend when non-empty
  cv::Scalar color = cv::Scalar(200, 90, 30);  // BGR
};
struct PlotOptions {
  std::string title, x_label, y_label;
  int width = 900, height = 500;
  std::vector<double> markers_x;  // vertical dashed lines (e.g. the chosen Δ)
  std::string marker_label;       // caption of the first marker
  bool log_y = false;
};
cv::Mat PlotLines(const std::vector<PlotSeries>& series, const PlotOptions& options);

}  // namespace pairdepth
