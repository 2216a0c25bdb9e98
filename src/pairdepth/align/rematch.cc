#include "pairdepth/align/rematch.h"

#include <map>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <set>

#include "pairdepth/io/visualize.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/progress.h"

namespace pairdepth {

namespace {

// HQ colour of frame j reprojected into the LQ view with the current extrinsic, its
// keypoints (in LQ colour pixels) and their 3D points in the HQ depth frame.
struct WarpedView {
  Features features;   // keypoints in LQ colour pixels, points in the HQ depth frame
  cv::Mat gray;        // HQ colour in the LQ (feature-resolution) view
  cv::Mat depth_m;     // HQ depth in that view
  cv::Mat normalized;  // gray, ContrastNormalized (views matched against, when refining)
};

// Without `with_features` only the grey view and its depth (a view tracked into, never
// matched against).
WarpedView WarpedHqFeatures(const AlignContext& ctx, const RematchWarpers& warpers, size_t j,
                            const Rigid3d& lq_from_hq, bool with_features) {
  const HqFrameData& data = ctx.hq_data.at(j);
  const RecordingMetadata& hq_meta = ctx.hq->metadata();
  const Rigid3d lqcolor_from_hq = ctx.projection.color_from_depth * lq_from_hq;
  const cv::Mat depth = warpers.hq_depth_to_lq.Warp(data.depth_m, lqcolor_from_hq);
  const Rigid3d hqcolor_from_lqcolor = hq_meta.color_from_depth * lqcolor_from_hq.Inverse();
  const cv::Mat gray = warpers.lq_to_hq_color.SampleColor(depth, data.gray, hqcolor_from_lqcolor,
                                                          &data.color_view_depth_m);
  if (!with_features) return {Features{}, gray, depth, cv::Mat()};
  const cv::Mat seen = (depth > 0.0f) & (gray > 0);
  cv::Mat mask;
  cv::erode(seen, mask, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(7, 7)));
  Features features = ExtractFeatures(gray, ctx.lq_scale, ctx.options.features, mask);
  std::vector<bool> keep(features.size(), false);
  features.points.resize(features.size());
  const Rigid3d hq_from_lqcolor = lqcolor_from_hq.Inverse();
  for (size_t k = 0; k < features.size(); ++k) {
    const Eigen::Vector2d reduced = (features.pixels[k].array() + 0.5) * ctx.lq_scale - 0.5;
    keep[k] =
        LiftPixel(depth, ctx.lq_feature_camera, reduced, hq_from_lqcolor, &features.points[k]);
  }
  features.Select(keep);
  cv::Mat normalized;
  if (ctx.options.refine_keypoints) normalized = ContrastNormalized(gray, seen);
  return {std::move(features), gray, depth, normalized};
}

// The HQ points of keypoints seen in one warped HQ view, found in the other by pyramidal
// Lucas–Kanade (same sensor on both sides, so plain intensity tracking is reliable), with
// a forward–backward check. `reduced` are pixels of the views (the feature camera's).
// ok[k] says whether points[k] was found.
void TrackReduced(const AlignContext& ctx, const WarpedView& from, const WarpedView& to,
                  const std::vector<cv::Point2f>& reduced, const Rigid3d& hq_from_lqcolor,
                  std::vector<Eigen::Vector3d>* points, std::vector<bool>* ok) {
  points->assign(reduced.size(), Eigen::Vector3d::Zero());
  ok->assign(reduced.size(), false);
  if (reduced.empty()) return;
  std::vector<cv::Point2f> p1, back;
  std::vector<uint8_t> status, status_back;
  std::vector<float> error;
  const cv::Size window(21, 21);
  cv::calcOpticalFlowPyrLK(from.gray, to.gray, reduced, p1, status, error, window, 2);
  cv::calcOpticalFlowPyrLK(to.gray, from.gray, p1, back, status_back, error, window, 2);
  for (size_t k = 0; k < reduced.size(); ++k) {
    if (!status[k] || !status_back[k] || cv::norm(back[k] - reduced[k]) > 0.3) continue;
    (*ok)[k] = LiftPixel(to.depth_m, ctx.lq_feature_camera, Eigen::Vector2d(p1[k].x, p1[k].y),
                         hq_from_lqcolor, &(*points)[k]);
  }
}

// An LQ colour pixel in the feature-resolution views (pixel edges kept in place), and back.
cv::Point2f ToViewPixel(const AlignContext& ctx, const Eigen::Vector2d& lq_pixel) {
  const Eigen::Vector2d r = (lq_pixel.array() + 0.5) * ctx.lq_scale - 0.5;
  return {static_cast<float>(r.x()), static_cast<float>(r.y())};
}
Eigen::Vector2d FromViewPixel(const AlignContext& ctx, const cv::Point2f& view_pixel) {
  return (Eigen::Vector2d(view_pixel.x, view_pixel.y).array() + 0.5) / ctx.lq_scale - 0.5;
}

// TrackReduced for keypoints in LQ colour pixels.
void TrackPoints(const AlignContext& ctx, const WarpedView& from, const WarpedView& to,
                 const std::vector<Eigen::Vector2d>& pixels, const Rigid3d& hq_from_lqcolor,
                 std::vector<Eigen::Vector3d>* points, std::vector<bool>* ok) {
  std::vector<cv::Point2f> reduced;
  for (const Eigen::Vector2d& p : pixels) reduced.push_back(ToViewPixel(ctx, p));
  TrackReduced(ctx, from, to, reduced, hq_from_lqcolor, points, ok);
}

// The HQ frame that completes bracket b to three for the quadratic path: the neighbour on
// the side nearer the LQ instant (the other side at the ends of the take), or -1 when
// neither neighbour was read.
int ThirdFrame(const AlignContext& ctx, const FrameBracket& b) {
  const int before = static_cast<int>(b.hq0) - 1, after = static_cast<int>(b.hq1) + 1;
  const bool has_before = before >= 0 && ctx.hq_data.count(static_cast<size_t>(before)) > 0;
  const bool has_after = ctx.hq_data.count(static_cast<size_t>(after)) > 0;
  if (has_before && (b.alpha < 0.5 || !has_after)) return before;
  return has_after ? after : -1;
}

// A point whose three observations imply a larger acceleration than this is mistracked
// in one of them (a fast punch peaks near 100 m/s²; arms swinging stay under 30), and
// keeps the chord.
constexpr double kMaxPointAccelerationMs2 = 60.0;

// The third observation of each (bracketed) correspondence: its point in the frame next
// to the bracket, tracked from the adjacent bracket frame's view into the third's (the
// point projected into the adjacent view with the estimate gives the pixel to track
// from). A found point within the motion and acceleration bounds makes the
// correspondence quadratic; the others keep the chord.
void AddThirdObservations(const AlignContext& ctx, size_t j2, const WarpedView& adjacent,
                          const WarpedView& third, const Rigid3d& lq_from_hq,
                          std::vector<Correspondence>* cs) {
  if (cs->empty()) return;
  const Rigid3d lqcolor_from_hq = ctx.projection.color_from_depth * lq_from_hq;
  const double h2 = ctx.hq_times[j2];
  const bool before = h2 < cs->front().hq_time0_s;
  std::vector<cv::Point2f> reduced;
  std::vector<size_t> which;
  for (size_t k = 0; k < cs->size(); ++k) {
    const Eigen::Vector3d& pa = before ? (*cs)[k].hq_point0 : (*cs)[k].hq_point1;
    Eigen::Vector2d pixel;
    if (!ctx.lq_feature_camera.Project(lqcolor_from_hq * pa, &pixel)) continue;
    reduced.emplace_back(static_cast<float>(pixel.x()), static_cast<float>(pixel.y()));
    which.push_back(k);
  }
  std::vector<Eigen::Vector3d> points;
  std::vector<bool> ok;
  TrackReduced(ctx, adjacent, third, reduced, lqcolor_from_hq.Inverse(), &points, &ok);
  for (size_t u = 0; u < which.size(); ++u) {
    if (!ok[u]) continue;
    Correspondence& c = (*cs)[which[u]];
    const Eigen::Vector3d& pa = before ? c.hq_point0 : c.hq_point1;
    if ((points[u] - pa).norm() > kMaxPointMotionM) continue;
    // Twice the second divided difference: the parabola's acceleration.
    const double h0 = c.hq_time0_s, h1 = c.hq_time1_s;
    const Eigen::Vector3d d01 = (c.hq_point1 - c.hq_point0) / (h1 - h0);
    const Eigen::Vector3d d12 =
        before ? (c.hq_point0 - points[u]) / (h0 - h2) : (points[u] - c.hq_point1) / (h2 - h1);
    const Eigen::Vector3d acceleration =
        2.0 * (before ? (d01 - d12) / (h1 - h2) : (d12 - d01) / (h2 - h0));
    if (acceleration.norm() > kMaxPointAccelerationMs2) continue;
    c.quadratic = true;
    c.hq_point2 = points[u];
    c.hq_time2_s = h2;
    c.hq_frame2 = static_cast<int>(j2);
  }
}

// A re-matched LQ keypoint and where its match lies in the HQ view it was matched in.
struct MatchedFrom {
  size_t correspondence;  // index into the frame's correspondences
  Eigen::Vector2d pixel;  // the view's keypoint, LQ colour pixels
};

// Descriptor matching pairs two detections of the same surface feature, in the LQ image
// and in the HQ colour reprojected into its view, but each detector lands up to a pixel
// off where the other does (the sensors differ in resolution, blur and noise). Each LQ
// keypoint is moved to where the view's patch around its match lies in the LQ image:
// Lucas–Kanade (OpenCV) on both contrast-normalised, from the descriptor position, on the
// finest level only (the start is within a pixel or two), 15×15 windows. A move beyond
// kMaxRefineShiftPx or a failed track keeps the descriptor position. The view is
// normalised over the pixels HQ saw, its holes flat (ContrastNormalized with a mask), so
// that only those pixels weigh: at a silhouette the LQ image shows the real background
// where the view has none. On the 2 s test take the median residual falls from 0.16 to
// 0.08 px; on 30 s seed 6, a far shallow take, the extrinsic error from 0.146° to 0.067°.
constexpr double kMaxRefineShiftPx = 1.5;  // feature-resolution pixels

void RefineLqPixels(const AlignContext& ctx, size_t i, const WarpedView& view,
                    const std::vector<MatchedFrom>& from, std::vector<Correspondence>* cs) {
  if (from.empty() || !ctx.options.refine_keypoints) return;
  const cv::Mat& lq = ctx.lq_normalized.at(i);
  std::vector<cv::Point2f> in_view, in_lq;
  for (const MatchedFrom& m : from) {
    in_view.push_back(ToViewPixel(ctx, m.pixel));
    in_lq.push_back(ToViewPixel(ctx, (*cs)[m.correspondence].lq_pixel));
  }
  const std::vector<cv::Point2f> start = in_lq;
  std::vector<uint8_t> status;
  std::vector<float> error;
  cv::calcOpticalFlowPyrLK(
      view.normalized, lq, in_view, in_lq, status, error, cv::Size(15, 15), 0,
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01),
      cv::OPTFLOW_USE_INITIAL_FLOW);
  for (size_t k = 0; k < from.size(); ++k) {
    if (!status[k] || cv::norm(in_lq[k] - start[k]) > kMaxRefineShiftPx) continue;
    (*cs)[from[k].correspondence].lq_pixel = FromViewPixel(ctx, in_lq[k]);
  }
}

// The reprojected views of the HQ frames the used LQ frames pair with at Δ (keyed by HQ
// frame, still empty), and of the frames that complete their brackets to three for the
// quadratic path: a view depends only on the estimate, and consecutive LQ frames share
// bracketing HQ frames, so each is built once. *matched: the frames matched against (the
// brackets'); the others are only tracked into.
std::map<size_t, WarpedView> PairedHqViews(const AlignContext& ctx, double time_offset_s,
                                           std::set<size_t>* matched) {
  std::map<size_t, WarpedView> views;
  for (size_t i : ctx.lq_used) {
    FrameBracket b;
    if (PairAt(ctx, i, time_offset_s, &b) && ctx.hq_data.count(b.hq0) && ctx.hq_data.count(b.hq1)) {
      views[b.hq0];
      views[b.hq1];
      matched->insert(b.hq0);
      matched->insert(b.hq1);
      if (ctx.options.quadratic_motion && b.hq0 != b.hq1) {
        const int j2 = ThirdFrame(ctx, b);
        if (j2 >= 0) views[static_cast<size_t>(j2)];
      }
    }
  }
  return views;
}

// Guided matches of LQ frame i with the one HQ view it pairs with (a still pair): the
// view's point at both ends.
std::vector<Correspondence> RematchWithOneView(const AlignContext& ctx, size_t i, size_t j,
                                               const WarpedView& v, double radius_px) {
  std::vector<Correspondence> out;
  std::vector<MatchedFrom> from;
  const Features& f_lq = ctx.lq_features.at(i);
  for (const auto& [a, k] : MatchFeaturesNear(f_lq, v.features, radius_px, ctx.options.features)) {
    from.push_back({out.size(), v.features.pixels[k]});
    out.push_back(
        MakeTriple(ctx, i, j, j, f_lq.pixels[a], v.features.points[k], v.features.points[k]));
  }
  RefineLqPixels(ctx, i, v, from, &out);
  return out;
}

// Each LQ keypoint matched in one or both views: LQ keypoint -> (keypoint in view 0, in
// view 1), -1 where unmatched.
std::map<int, std::pair<int, int>> MergeMatches(const std::vector<std::pair<int, int>>& m0,
                                                const std::vector<std::pair<int, int>>& m1) {
  std::map<int, std::pair<int, int>> matched;
  for (const auto& [a, k] : m0) matched[a] = {k, -1};
  for (const auto& [a, k] : m1) {
    auto it = matched.find(a);
    if (it == matched.end()) {
      matched[a] = {-1, k};
    } else {
      it->second.second = k;
    }
  }
  return matched;
}

// The HQ point, in the view where it was not matched, of every LQ keypoint matched in one
// view only: tracked from the other, in one batch per direction. LQ keypoint -> point.
std::map<int, Eigen::Vector3d> TrackOneSided(const AlignContext& ctx,
                                             const std::map<int, std::pair<int, int>>& matched,
                                             const WarpedView& v0, const WarpedView& v1,
                                             const Rigid3d& hq_from_lqcolor) {
  std::vector<int> only0, only1;
  std::vector<Eigen::Vector2d> from0, from1;
  for (const auto& [a, ks] : matched) {
    if (ks.second < 0) {
      only0.push_back(a);
      from0.push_back(v0.features.pixels[ks.first]);
    } else if (ks.first < 0) {
      only1.push_back(a);
      from1.push_back(v1.features.pixels[ks.second]);
    }
  }
  std::vector<Eigen::Vector3d> tracked0, tracked1;
  std::vector<bool> ok0, ok1;
  TrackPoints(ctx, v0, v1, from0, hq_from_lqcolor, &tracked1, &ok0);
  TrackPoints(ctx, v1, v0, from1, hq_from_lqcolor, &tracked0, &ok1);
  std::map<int, Eigen::Vector3d> found;
  for (size_t k = 0; k < only0.size(); ++k) {
    if (ok0[k]) found[only0[k]] = tracked1[k];
  }
  for (size_t k = 0; k < only1.size(); ++k) {
    if (ok1[k]) found[only1[k]] = tracked0[k];
  }
  return found;
}

// Guided matches of LQ frame i with the two HQ views of its bracket b: matched in both,
// the two matches give the surface point at both instants; in one, tracking finds it in
// the other view.
std::vector<Correspondence> RematchWithBracket(const AlignContext& ctx, size_t i,
                                               const FrameBracket& b, const WarpedView& v0,
                                               const WarpedView& v1, const Rigid3d& lq_from_hq,
                                               double radius_px) {
  const Features& f_lq = ctx.lq_features.at(i);
  const auto m0 = MatchFeaturesNear(f_lq, v0.features, radius_px, ctx.options.features);
  const auto m1 = MatchFeaturesNear(f_lq, v1.features, radius_px, ctx.options.features);
  const Rigid3d hq_from_lqcolor = (ctx.projection.color_from_depth * lq_from_hq).Inverse();
  const std::map<int, std::pair<int, int>> matched = MergeMatches(m0, m1);
  const std::map<int, Eigen::Vector3d> found = TrackOneSided(ctx, matched, v0, v1, hq_from_lqcolor);
  std::vector<Correspondence> out;
  std::vector<MatchedFrom> from0, from1;  // by the view the keypoint was matched in
  for (const auto& [a, ks] : matched) {
    Eigen::Vector3d p0, p1;
    if (ks.first >= 0 && ks.second >= 0) {
      p0 = v0.features.points[ks.first];
      p1 = v1.features.points[ks.second];
    } else {
      const auto it = found.find(a);
      if (it == found.end()) continue;
      p0 = ks.first >= 0 ? v0.features.points[ks.first] : it->second;
      p1 = ks.second >= 0 ? v1.features.points[ks.second] : it->second;
    }
    if ((p1 - p0).norm() > kMaxPointMotionM) continue;
    // Refined against the view nearer the LQ instant where it was matched in both (a
    // moving surface's patch changes least there).
    if (ks.first >= 0 && (ks.second < 0 || b.alpha < 0.5)) {
      from0.push_back({out.size(), v0.features.pixels[ks.first]});
    } else {
      from1.push_back({out.size(), v1.features.pixels[ks.second]});
    }
    out.push_back(MakeTriple(ctx, i, b.hq0, b.hq1, f_lq.pixels[a], p0, p1));
  }
  RefineLqPixels(ctx, i, v0, from0, &out);
  RefineLqPixels(ctx, i, v1, from1, &out);
  return out;
}

}  // namespace

RematchWarpers::RematchWarpers(const AlignContext& ctx)
    : hq_depth_to_lq(ctx.hq->metadata().depth_camera, ctx.lq_feature_camera, SplatOptions()),
      lq_to_hq_color(ctx.lq_feature_camera, ctx.hq_feature_camera) {}

std::vector<Correspondence> RematchedTriples(const AlignContext& ctx, const RematchWarpers& warpers,
                                             const Rigid3d& lq_from_hq, double time_offset_s,
                                             double radius_px) {
  std::set<size_t> matched;
  std::map<size_t, WarpedView> views = PairedHqViews(ctx, time_offset_s, &matched);
  std::vector<size_t> view_frames;
  for (const auto& entry : views) view_frames.push_back(entry.first);
  ProgressBar progress("re-matching", view_frames.size() + ctx.lq_used.size(), "steps");
  std::mutex mutex;
  ParallelFor(0, view_frames.size(), [&](size_t k) {
    views.at(view_frames[k]) = WarpedHqFeatures(ctx, warpers, view_frames[k], lq_from_hq,
                                                matched.count(view_frames[k]) > 0);
    std::lock_guard<std::mutex> lock(mutex);
    progress.Advance();
  });
  std::vector<std::vector<Correspondence>> per_frame(ctx.lq_used.size());
  ParallelFor(0, ctx.lq_used.size(), [&](size_t u) {
    const size_t i = ctx.lq_used[u];
    FrameBracket b;
    const bool paired =
        PairAt(ctx, i, time_offset_s, &b) && views.count(b.hq0) && views.count(b.hq1);
    if (paired && b.hq0 == b.hq1) {
      per_frame[u] = RematchWithOneView(ctx, i, b.hq0, views.at(b.hq0), radius_px);
    } else if (paired) {
      per_frame[u] =
          RematchWithBracket(ctx, i, b, views.at(b.hq0), views.at(b.hq1), lq_from_hq, radius_px);
      const int j2 = ctx.options.quadratic_motion ? ThirdFrame(ctx, b) : -1;
      if (j2 >= 0 && views.count(static_cast<size_t>(j2))) {
        const size_t adjacent = static_cast<size_t>(j2) < b.hq0 ? b.hq0 : b.hq1;
        AddThirdObservations(ctx, static_cast<size_t>(j2), views.at(adjacent),
                             views.at(static_cast<size_t>(j2)), lq_from_hq, &per_frame[u]);
      }
    }
    std::lock_guard<std::mutex> lock(mutex);
    progress.Advance();
  });
  std::vector<Correspondence> all;
  for (auto& v : per_frame) all.insert(all.end(), v.begin(), v.end());
  return all;
}

}  // namespace pairdepth
