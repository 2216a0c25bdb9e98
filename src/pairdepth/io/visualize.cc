#include "pairdepth/io/visualize.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "pairdepth/util/check.h"

namespace pairdepth {

cv::Mat ColorizeDepth(const cv::Mat& depth_m, double min_m, double max_m) {
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  THROW_CHECK_LT(min_m, max_m);
  cv::Mat scaled;
  depth_m.convertTo(scaled, CV_8U, 255.0 / (max_m - min_m), -255.0 * min_m / (max_m - min_m));
  cv::Mat colored;
  cv::applyColorMap(scaled, colored, cv::COLORMAP_TURBO);
  colored.setTo(cv::Scalar::all(0), depth_m <= 0.0f);
  return colored;
}

cv::Mat ColorizeError(const cv::Mat& error, const cv::Mat& valid, double max_value,
                      double label_scale, const std::string& unit) {
  THROW_CHECK_EQ(error.type(), CV_32FC1);
  THROW_CHECK_EQ(valid.type(), CV_8UC1);
  THROW_CHECK(valid.size() == error.size());
  THROW_CHECK_GT(max_value, 0.0);
  cv::Mat scaled;
  error.convertTo(scaled, CV_8U, 255.0 / max_value);  // saturates above max_value
  cv::Mat map;
  cv::applyColorMap(scaled, map, cv::COLORMAP_INFERNO);
  map.setTo(cv::Scalar::all(128), valid == 0);
  char top[64], bottom[64];
  std::snprintf(top, sizeof top, "%g %s", max_value * label_scale, unit.c_str());
  std::snprintf(bottom, sizeof bottom, "0 %s", unit.c_str());
  const cv::Mat panel = ColorBar(error.rows, std::max(12, error.cols / 40), cv::COLORMAP_INFERNO,
                                 top, bottom, std::max(48, error.cols / 9));
  cv::Mat out;
  cv::hconcat(map, panel, out);
  return out;
}

cv::Mat ColorBar(int height, int bar_width, int colormap, const std::string& top_label,
                 const std::string& bottom_label, int label_width) {
  THROW_CHECK_GT(height, 1);
  THROW_CHECK_GT(bar_width, 0);
  // A vertical ramp (max at the top) with the two end labels.
  cv::Mat ramp(height, 1, CV_8UC1);
  for (int y = 0; y < height; ++y) {
    ramp.at<uint8_t>(y, 0) =
        static_cast<uint8_t>(std::lround(255.0 * (height - 1 - y) / std::max(1, height - 1)));
  }
  cv::Mat bar;
  cv::applyColorMap(cv::repeat(ramp, 1, bar_width), bar, colormap);
  const double font = std::max(0.35, height / 900.0);
  // The panel is at least as wide as the labels at this font (tall bars have large labels).
  for (const std::string& label : {top_label, bottom_label}) {
    int baseline = 0;
    const cv::Size text = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, font, 1, &baseline);
    label_width = std::max(label_width, text.width + 6);
  }
  cv::Mat panel(height, bar_width + label_width + 6, CV_8UC3, cv::Scalar(32, 32, 32));
  bar.copyTo(panel(cv::Rect(4, 0, bar_width, height)));
  const int text_x = bar_width + 8;
  cv::putText(panel, top_label, cv::Point(text_x, static_cast<int>(14 * font / 0.35)),
              cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(240, 240, 240), 1, cv::LINE_AA);
  cv::putText(panel, bottom_label, cv::Point(text_x, height - 4), cv::FONT_HERSHEY_SIMPLEX, font,
              cv::Scalar(240, 240, 240), 1, cv::LINE_AA);
  return panel;
}

cv::Mat MakeContactSheet(const std::vector<Tile>& tiles, int columns, int tile_height) {
  THROW_CHECK(!tiles.empty());
  THROW_CHECK_GT(columns, 0);
  THROW_CHECK_GT(tile_height, 0);
  const int caption_height = std::max(18, tile_height / 12);
  const double font_scale = caption_height / 30.0;
  std::vector<cv::Mat> rendered;
  for (const Tile& tile : tiles) {
    THROW_CHECK(!tile.image.empty());
    cv::Mat image = tile.image;
    if (image.type() == CV_8UC1) cv::cvtColor(image, image, cv::COLOR_GRAY2BGR);
    THROW_CHECK_EQ(image.type(), CV_8UC3);
    const int width = std::max(1, image.cols * tile_height / image.rows);
    cv::Mat resized;
    cv::resize(image, resized, cv::Size(width, tile_height), 0, 0, cv::INTER_AREA);
    cv::Mat cell(tile_height + caption_height, width, CV_8UC3, cv::Scalar(32, 32, 32));
    resized.copyTo(cell(cv::Rect(0, caption_height, width, tile_height)));
    cv::putText(cell, tile.caption, cv::Point(4, caption_height - 5), cv::FONT_HERSHEY_SIMPLEX,
                font_scale, cv::Scalar(240, 240, 240), 1, cv::LINE_AA);
    rendered.push_back(cell);
  }
  // Rows of `columns` cells, padded to the widest row.
  std::vector<cv::Mat> rows;
  int sheet_width = 0;
  for (size_t i = 0; i < rendered.size(); i += columns) {
    std::vector<cv::Mat> cells(rendered.begin() + i,
                               rendered.begin() + std::min(rendered.size(), i + columns));
    cv::Mat row;
    cv::hconcat(cells, row);
    sheet_width = std::max(sheet_width, row.cols);
    rows.push_back(row);
  }
  for (cv::Mat& row : rows) {
    if (row.cols < sheet_width) {
      cv::copyMakeBorder(row, row, 0, 0, 0, sheet_width - row.cols, cv::BORDER_CONSTANT,
                         cv::Scalar(32, 32, 32));
    }
  }
  cv::Mat sheet;
  cv::vconcat(rows, sheet);
  return sheet;
}

namespace {

// "Nice" tick spacing (1, 2 or 5 times a power of ten) giving about `count` ticks.
double TickStep(double range, int count) {
  if (!(range > 0)) return 1.0;
  const double raw = range / count;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (raw <= m * magnitude) return m * magnitude;
  }
  return 10.0 * magnitude;
}

std::string TickLabel(double value, double step) {
  char buffer[32];
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals,
                std::abs(value) < step * 1e-6 ? 0.0 : value);
  return buffer;
}

// The plot's area on the image and the data range it shows.
struct PlotAxes {
  cv::Rect area;
  bool log_y = false;
  double x_min = 0.0, x_max = 1.0;
  double y_min = 0.0, y_max = 1.0;  // in plotted units: log10(y) when log_y

  // y in plotted units.
  double Plotted(double y) const { return log_y ? std::log10(std::max(y, 1e-12)) : y; }
  int Px(double x) const {
    return area.x + static_cast<int>(std::lround((x - x_min) / (x_max - x_min) * area.width));
  }
  // The row of a value in plotted units.
  int RowOfPlotted(double plotted) const {
    return area.y + area.height -
           static_cast<int>(std::lround((plotted - y_min) / (y_max - y_min) * area.height));
  }
  int Py(double y) const { return RowOfPlotted(Plotted(y)); }
};

const cv::Scalar kGrid(225, 225, 225), kInk(40, 40, 40), kMarker(40, 40, 220);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

// A point is drawn when both coordinates are finite (and y positive on a log axis).
bool Plottable(double x, double y, bool log_y) {
  return std::isfinite(x) && std::isfinite(y) && !(log_y && y <= 0);
}

// The range of the plottable points (0..1 when there are none), widened when flat and
// padded by 5% in y.
PlotAxes FitAxes(const std::vector<PlotSeries>& series, const cv::Rect& area, bool log_y) {
  PlotAxes axes;
  axes.area = area;
  axes.log_y = log_y;
  double x_min = std::numeric_limits<double>::max(), x_max = -x_min;
  double y_min = x_min, y_max = -x_min;
  for (const PlotSeries& s : series) {
    THROW_CHECK_EQ(s.x.size(), s.y.size());
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!Plottable(s.x[i], s.y[i], log_y)) continue;
      x_min = std::min(x_min, s.x[i]);
      x_max = std::max(x_max, s.x[i]);
      y_min = std::min(y_min, axes.Plotted(s.y[i]));
      y_max = std::max(y_max, axes.Plotted(s.y[i]));
    }
  }
  if (x_min > x_max) x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  if (x_max - x_min < 1e-12) x_min -= 0.5, x_max += 0.5;
  if (y_max - y_min < 1e-12) y_min -= 0.5, y_max += 0.5;
  const double y_pad = 0.05 * (y_max - y_min);
  axes.x_min = x_min;
  axes.x_max = x_max;
  axes.y_min = y_min - y_pad;
  axes.y_max = y_max + y_pad;
  return axes;
}

// Grid lines at "nice" ticks with their labels (powers of ten on a log axis), and the frame.
void DrawGrid(const PlotAxes& axes, cv::Mat* image) {
  const cv::Rect& area = axes.area;
  const double xs = TickStep(axes.x_max - axes.x_min, 8);
  for (double x = std::ceil(axes.x_min / xs) * xs; x <= axes.x_max + 1e-9 * xs; x += xs) {
    const int u = axes.Px(x);
    cv::line(*image, {u, area.y}, {u, area.y + area.height}, kGrid, 1);
    const std::string label = TickLabel(x, xs);
    const int w = cv::getTextSize(label, kFont, 0.4, 1, nullptr).width;
    cv::putText(*image, label, {u - w / 2, area.y + area.height + 16}, kFont, 0.4, kInk, 1,
                cv::LINE_AA);
  }
  const double ys = TickStep(axes.y_max - axes.y_min, 6);
  for (double y = std::ceil(axes.y_min / ys) * ys; y <= axes.y_max + 1e-9 * ys; y += ys) {
    const int v = axes.RowOfPlotted(y);
    cv::line(*image, {area.x, v}, {area.x + area.width, v}, kGrid, 1);
    const std::string label =
        axes.log_y ? TickLabel(std::pow(10.0, y), std::pow(10.0, y) / 10) : TickLabel(y, ys);
    const int w = cv::getTextSize(label, kFont, 0.4, 1, nullptr).width;
    cv::putText(*image, label, {area.x - w - 6, v + 4}, kFont, 0.4, kInk, 1, cv::LINE_AA);
  }
  cv::rectangle(*image, area, kInk, 1);
}

// Dashed vertical lines at options.markers_x, the first labelled with options.marker_label.
void DrawMarkers(const PlotAxes& axes, const PlotOptions& options, cv::Mat* image) {
  const cv::Rect& area = axes.area;
  for (size_t m = 0; m < options.markers_x.size(); ++m) {
    const double x = options.markers_x[m];
    if (!(x >= axes.x_min && x <= axes.x_max)) continue;
    const int u = axes.Px(x);
    for (int v = area.y; v < area.y + area.height; v += 8) {
      cv::line(*image, {u, v}, {u, std::min(v + 4, area.y + area.height)}, kMarker, 1);
    }
    if (m == 0 && !options.marker_label.empty()) {
      // Beside the line, on the side with room.
      const int w = cv::getTextSize(options.marker_label, kFont, 0.45, 1, nullptr).width;
      const int x0 = u + 5 + w <= area.x + area.width ? u + 5 : std::max(area.x + 2, u - 5 - w);
      cv::putText(*image, options.marker_label, {x0, area.y + 14}, kFont, 0.45, kMarker, 1,
                  cv::LINE_AA);
    }
  }
}

// Each series as a polyline (a dot when it has one point), with a legend entry when
// labelled.
void DrawSeries(const PlotAxes& axes, const std::vector<PlotSeries>& series, cv::Mat* image) {
  const cv::Rect& area = axes.area;
  int legend_y = area.y + 34;
  for (const PlotSeries& s : series) {
    std::vector<cv::Point> points;
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!Plottable(s.x[i], s.y[i], axes.log_y)) continue;
      points.emplace_back(axes.Px(s.x[i]), axes.Py(s.y[i]));
    }
    if (points.size() == 1) cv::circle(*image, points[0], 2, s.color, cv::FILLED, cv::LINE_AA);
    if (points.size() > 1) cv::polylines(*image, points, false, s.color, 2, cv::LINE_AA);
    if (!s.label.empty()) {
      cv::line(*image, {area.x + area.width - 170, legend_y - 4},
               {area.x + area.width - 145, legend_y - 4}, s.color, 2, cv::LINE_AA);
      cv::putText(*image, s.label, {area.x + area.width - 140, legend_y}, kFont, 0.45, kInk, 1,
                  cv::LINE_AA);
      legend_y += 18;
    }
  }
}

// The title above the plot, the x label below it and the y label rotated on its left.
void DrawLabels(const PlotAxes& axes, const PlotOptions& options, cv::Mat* image) {
  const cv::Rect& area = axes.area;
  if (!options.title.empty()) {
    cv::putText(*image, options.title, {area.x, 26}, kFont, 0.6, kInk, 1, cv::LINE_AA);
  }
  if (!options.x_label.empty()) {
    const int w = cv::getTextSize(options.x_label, kFont, 0.5, 1, nullptr).width;
    cv::putText(*image, options.x_label, {area.x + area.width / 2 - w / 2, options.height - 12},
                kFont, 0.5, kInk, 1, cv::LINE_AA);
  }
  if (!options.y_label.empty()) {
    cv::Mat label(24, area.height, CV_8UC3, cv::Scalar(255, 255, 255));
    const int w = cv::getTextSize(options.y_label, kFont, 0.5, 1, nullptr).width;
    cv::putText(label, options.y_label, {area.height / 2 - w / 2, 17}, kFont, 0.5, kInk, 1,
                cv::LINE_AA);
    cv::Mat rotated;
    cv::rotate(label, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    rotated.copyTo((*image)(cv::Rect(4, area.y, rotated.cols, rotated.rows)));
  }
}

}  // namespace

cv::Mat PlotLines(const std::vector<PlotSeries>& series, const PlotOptions& options) {
  THROW_CHECK_GE(options.width, 200);
  THROW_CHECK_GE(options.height, 150);
  cv::Mat image(options.height, options.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 80, right = 20, top = options.title.empty() ? 20 : 40, bottom = 55;
  const cv::Rect area(left, top, options.width - left - right, options.height - top - bottom);
  const PlotAxes axes = FitAxes(series, area, options.log_y);
  DrawGrid(axes, &image);
  DrawMarkers(axes, options, &image);
  DrawSeries(axes, series, &image);
  DrawLabels(axes, options, &image);
  return image;
}

}  // namespace pairdepth
