#pragma once
// Foreground masks: which pixels of an LQ frame a sample is about. The paper masks the
// person with a segmentation network; pairdepth takes masks from a user folder (any
// segmenter's output), computes one from the LQ depth alone (so that inference can make
// the same mask from the same input), or uses the whole frame.

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

namespace pairdepth {

enum class MaskSource {
  kNone,    // every pixel is foreground
  kRange,   // LQ depth within [min_m, max_m], closed, largest connected region, holes filled
  kFolder,  // one PNG per LQ frame from a user folder
};
MaskSource ParseMaskSource(const std::string& name);  // "none", "range", "folder"
std::string MaskSourceName(MaskSource source);

struct DepthRangeMaskOptions {
  double min_m = 0.3;
  double max_m = 2.5;
  // Gaps in the region narrower than this are closed (LQ holes at edges, shadows) and
  // holes enclosed by it are filled, so missing LQ depth inside the figure is masked in.
  int close_radius_px = 3;
  void Check() const;  // InputError naming the bad option
};

// CV_8UC1 255/0 of the depth's size: the pixels with depth in [min_m, max_m],
// morphologically closed, then their largest 8-connected region with its enclosed holes
// filled. All 0 when no pixel is in range.
cv::Mat DepthRangeMask(const cv::Mat& depth_m, const DepthRangeMaskOptions& options);

// Reads a user mask: a PNG or JPEG of `size` (grey, or colour converted to grey); pixels
// > 127 are foreground. Returns CV_8UC1 255/0. InputError naming the file if it is
// missing, unreadable or of another size.
cv::Mat ReadMaskImage(const std::filesystem::path& path, const cv::Size& size);

// The mask file for an LQ frame in a user folder: the file with the same name as the
// frame's depth image (depth/000123.png -> FOLDER/000123.png), or with the same stem and
// .png/.jpg. Empty path when none exists.
std::filesystem::path FindMaskFile(const std::filesystem::path& folder,
                                   const std::filesystem::path& depth_file);

// Share of pixels set in a CV_8UC1 mask.
double MaskShare(const cv::Mat& mask);

}  // namespace pairdepth
