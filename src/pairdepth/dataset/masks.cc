#include "pairdepth/dataset/masks.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <system_error>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace pairdepth {

MaskSource ParseMaskSource(const std::string& name) {
  if (name == "none") return MaskSource::kNone;
  if (name == "range") return MaskSource::kRange;
  if (name == "folder") return MaskSource::kFolder;
  THROW_INPUT_ERROR << "mask source '" << name << "': expected none, range or folder";
  return MaskSource::kNone;
}

std::string MaskSourceName(MaskSource source) {
  switch (source) {
    case MaskSource::kNone:
      return "none";
    case MaskSource::kRange:
      return "range";
    case MaskSource::kFolder:
      return "folder";
  }
  return "?";
}

void DepthRangeMaskOptions::Check() const {
  if (!(min_m >= 0.0) || !(max_m > min_m)) {
    THROW_INPUT_ERROR << "mask range [" << min_m << ", " << max_m << "] m: need 0 <= min < max";
  }
  if (close_radius_px < 0 || close_radius_px > 50) {
    THROW_INPUT_ERROR << "mask close radius " << close_radius_px << " px: need 0..50";
  }
}

cv::Mat DepthRangeMask(const cv::Mat& depth_m, const DepthRangeMaskOptions& options) {
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  cv::Mat in_range;
  cv::inRange(depth_m, cv::Scalar(std::max(options.min_m, 1e-9)), cv::Scalar(options.max_m),
              in_range);
  // Closed before the regions are found: an LQ sensor loses up to half the pixels of dark
  // cloth and of oblique surfaces at random, and without the closing such a figure falls
  // apart into specks, the largest of which is no figure at all.
  if (options.close_radius_px > 0) {
    const int r = options.close_radius_px;
    const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1});
    // (The default border neither grows nor erodes the region at the image's edges.)
    cv::morphologyEx(in_range, in_range, cv::MORPH_CLOSE, kernel);
  }
  cv::Mat labels, stats, centroids;
  const int count = cv::connectedComponentsWithStats(in_range, labels, stats, centroids, 8, CV_32S);
  cv::Mat mask = cv::Mat::zeros(depth_m.size(), CV_8UC1);
  if (count <= 1) return mask;
  int best = 1;
  for (int label = 2; label < count; ++label) {
    if (stats.at<int>(label, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA))
      best = label;
  }
  mask = labels == best;
  // Fill enclosed holes: flood the background from a 1-pixel frame around the image; what
  // the flood does not reach and is not in the mask is a hole.
  cv::Mat framed;
  cv::copyMakeBorder(mask, framed, 1, 1, 1, 1, cv::BORDER_CONSTANT, 0);
  cv::floodFill(framed, cv::Point(0, 0), 128);
  const cv::Mat inner = framed(cv::Rect(1, 1, mask.cols, mask.rows));
  mask = inner != 128;
  return mask;
}

cv::Mat ReadMaskImage(const std::filesystem::path& path, const cv::Size& size) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    THROW_INPUT_ERROR << path.string() << ": mask file not found";
  const std::string bytes = ReadTextFile(path);
  const cv::Mat data(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  const cv::Mat image = cv::imdecode(data, cv::IMREAD_GRAYSCALE);
  if (image.empty()) THROW_INPUT_ERROR << path.string() << ": cannot decode the mask image";
  if (image.size() != size) {
    THROW_INPUT_ERROR << path.string() << ": mask is " << image.cols << "x" << image.rows
                      << ", the LQ depth is " << size.width << "x" << size.height;
  }
  return image > 127;
}

std::filesystem::path FindMaskFile(const std::filesystem::path& folder,
                                   const std::filesystem::path& depth_file) {
  std::error_code ec;
  const auto name = depth_file.filename();
  if (std::filesystem::is_regular_file(folder / name, ec)) return folder / name;
  for (const char* ext : {".png", ".jpg", ".jpeg"}) {
    auto candidate = folder / depth_file.stem();
    candidate += ext;
    if (std::filesystem::is_regular_file(candidate, ec)) return candidate;
  }
  return {};
}

double MaskShare(const cv::Mat& mask) {
  if (mask.empty()) return 0.0;
  return static_cast<double>(cv::countNonZero(mask)) / static_cast<double>(mask.total());
}

}  // namespace pairdepth
