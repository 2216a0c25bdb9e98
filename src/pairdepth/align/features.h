#pragma once
// Keypoints and descriptors of colour frames, and their matching (SIFT by default, ORB
// and AKAZE as options, all from OpenCV). Features are computed once per frame; the
// aligner caches the matches of every (LQ frame, HQ frame) pair it tries.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

namespace pairdepth {

struct FeatureOptions {
  std::string type = "sift";  // "sift", "orb" or "akaze"
  int max_features = 4000;    // per frame (the strongest are kept); 0 = no limit
  double ratio = 0.8;         // Lowe's ratio test: best / second-best distance
  bool mutual = true;         // keep a match only if it is also the best the other way
  void Check() const;         // InputError naming the bad field
};

struct Features {
  std::vector<Eigen::Vector2d> pixels;  // keypoints, in full-resolution pixels of the frame
  cv::Mat descriptors;                  // one row per keypoint
  std::vector<Eigen::Vector3d> points;  // optional: a 3D point per keypoint
  bool binary = false;                  // Hamming (ORB, AKAZE) or L2 (SIFT) descriptors
  size_t size() const { return pixels.size(); }
  // Keeps the keypoints whose keep[i] is true (in order), with their rows and points.
  void Select(const std::vector<bool>& keep);
};

// The JPEG decode reduction (1, 2, 4 or 8) that keeps a frame `width` pixels wide at least
// `min_width` wide (a reduced decode is nearly free; features and motion need few pixels).
int DecodeReduction(int width, int min_width);

// Detects and describes keypoints of an 8-bit grey image that is the frame reduced by
// `scale` (= reduced width / full width; 1 for full resolution); keypoints are returned in
// full-resolution pixel coordinates (pixel-centre convention). `mask` (CV_8UC1, same size
// as `gray`, non-zero = usable) is optional.
Features ExtractFeatures(const cv::Mat& gray, double scale, const FeatureOptions& options,
                         const cv::Mat& mask = cv::Mat());

// Descriptor matches (index in a, index in b) passing the ratio test (and the mutual
// check when options.mutual).
std::vector<std::pair<int, int>> MatchFeatures(const Features& a, const Features& b,
                                               const FeatureOptions& options);

// Guided matching: the same, but a feature of `a` may only match features of `b` whose
// pixels lie within `radius_px` of its own (a and b in the same image frame, e.g. LQ colour
// and HQ colour reprojected into the LQ view). The ratio test compares against the
// second-best candidate inside the radius.
std::vector<std::pair<int, int>> MatchFeaturesNear(const Features& a, const Features& b,
                                                   double radius_px, const FeatureOptions& options);

}  // namespace pairdepth
