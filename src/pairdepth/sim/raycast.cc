// The renderer: an analytic ray caster over the room box, furniture boxes and the
// figure's capsules and ellipsoids, with Lambertian shading of trilinearly filtered
// textures.
//
// Cost structure. Rays come from a per-camera table (normalised undistorted coordinates,
// computed once with PinholeCamera::Unproject and cached, stored tile by tile), or,
// without distortion, from per-column and per-row values. The image is cut into 16x16 tiles; each
// tile has a cone that holds all of its rays, and only the primitives whose bounding spheres meet
// the cone are tested for its pixels. All per-frame work (the figure's pose, part
// transforms, box bounds relative to the camera) is done once per Render call; the pixel
// loop has no allocation, no virtual call and no lock. Every pixel depends only on its own
// ray, so the output is the same for any number of threads.
//
// Each row of a tile is done in two passes. The first intersects and shades four pixels at
// a time (SSE2; a scalar version of the same pass is used where SSE2 is missing) and only
// computes the addresses of the texels it needs, prefetching them; the second reads the
// texels and writes the outputs. Texture reads, the most expensive part of a pixel, thus
// overlap instead of stalling one after the other. Where all four pixels of a group lie
// on one box face or one part of the figure (about nine groups in ten), the shading and
// the texture set-up run four lanes at once too (UniformFace, UniformPart), with the
// arithmetic of the per-pixel code in the same order, so the images are the same to the
// bit either way. Only the buffers asked for are written, and without colour or albedo
// no texture is touched (the HQ depth camera needs depth and incidence only).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "pairdepth/sim/scene_internal.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {
namespace scene_internal {
namespace {

constexpr int kTile = 16;
constexpr int kMaxBoxes = 512;  // 16 pieces of furniture have at most about 300
constexpr int kMaxParts = 32;
constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kTwoPiInv = 0.15915494309189535f;

typedef float V4 __attribute__((vector_size(16)));

// ---- Camera rays -----------------------------------------------------------------------

struct Cone {
  float axis[3];  // unit, camera frame
  float cos_half, sin_half;
};

struct CameraRays {
  PinholeCamera camera;
  bool has_table = false;
  // With distortion: x_n and y_n of every pixel, tile by tile (the order the renderer
  // reads them; a row-major table made every tile row a cache miss at 1080p). Each tile
  // has kTile rows of kTile x_n then kTile y_n; columns and rows beyond the image repeat
  // the last ones. TileRays gives a tile's block.
  std::vector<float> table;
  std::vector<float> xs, ys;  // x_n per column and y_n per row, without
  int tiles_x = 0, tiles_y = 0;
  std::vector<Cone> cones;  // per tile, row-major
  float inv_focal = 1.0f;   // 1 / mean focal length, for texture filtering

  static constexpr size_t kTileFloats = 2 * kTile * kTile;
  const float* TileRays(int tx, int ty) const {
    return &table[(static_cast<size_t>(ty) * tiles_x + tx) * kTileFloats];
  }
  float* TileRays(int tx, int ty) {
    return &table[(static_cast<size_t>(ty) * tiles_x + tx) * kTileFloats];
  }
};

std::shared_ptr<const CameraRays> BuildCameraRays(const PinholeCamera& camera) {
  auto rays = std::make_shared<CameraRays>();
  rays->camera = camera;
  const int w = camera.width, h = camera.height;
  rays->has_table = camera.HasDistortion();
  rays->inv_focal = static_cast<float>(2.0 / (camera.fx + camera.fy));
  rays->tiles_x = (w + kTile - 1) / kTile;
  rays->tiles_y = (h + kTile - 1) / kTile;
  if (rays->has_table) {
    rays->table.resize(static_cast<size_t>(rays->tiles_x) * rays->tiles_y *
                       CameraRays::kTileFloats);
    ParallelFor(0, static_cast<size_t>(h), [&](size_t v) {
      const int ty = static_cast<int>(v) / kTile, r = static_cast<int>(v) % kTile;
      for (int u = 0; u < w; ++u) {
        const Eigen::Vector3d p = camera.Unproject(Eigen::Vector2d(u, static_cast<double>(v)), 1.0);
        const int tx = u / kTile, i = u % kTile;
        float* row = rays->TileRays(tx, ty) + 2 * kTile * r;
        row[i] = static_cast<float>(p.x());
        row[kTile + i] = static_cast<float>(p.y());
      }
    });
    // Pad the partial tiles at the right and bottom edges with copies of their last
    // column and row.
    for (int ty = 0; ty < rays->tiles_y; ++ty) {
      for (int tx = 0; tx < rays->tiles_x; ++tx) {
        float* tile = rays->TileRays(tx, ty);
        const int cols = std::min(kTile, w - tx * kTile), rows = std::min(kTile, h - ty * kTile);
        for (int r = 0; r < kTile; ++r) {
          float* row = tile + 2 * kTile * r;
          if (r >= rows) std::memcpy(row, tile + 2 * kTile * (rows - 1), 2 * kTile * sizeof(float));
          for (int i = cols; i < kTile; ++i) {
            row[i] = row[cols - 1];
            row[kTile + i] = row[kTile + cols - 1];
          }
        }
      }
    }
  } else {
    rays->xs.resize(w + 4);  // padded for 4-wide loads at the right edge
    rays->ys.resize(h);
    for (int u = 0; u < w + 4; ++u) {
      rays->xs[u] = static_cast<float>((std::min(u, w - 1) - camera.cx) / camera.fx);
    }
    for (int v = 0; v < h; ++v) rays->ys[v] = static_cast<float>((v - camera.cy) / camera.fy);
  }
  rays->cones.resize(static_cast<size_t>(rays->tiles_x) * rays->tiles_y);
  auto ray = [&](int u, int v, double* x, double* y) {
    if (rays->has_table) {
      const float* row = rays->TileRays(u / kTile, v / kTile) + 2 * kTile * (v % kTile);
      *x = row[u % kTile];
      *y = row[kTile + u % kTile];
    } else {
      *x = rays->xs[u];
      *y = rays->ys[v];
    }
  };
  ParallelFor(0, static_cast<size_t>(rays->tiles_y), [&](size_t ty) {
    for (int tx = 0; tx < rays->tiles_x; ++tx) {
      const int u0 = tx * kTile, v0 = static_cast<int>(ty) * kTile;
      const int u1 = std::min(w, u0 + kTile), v1 = std::min(h, v0 + kTile);
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (int v = v0; v < v1; ++v) {
        for (int u = u0; u < u1; ++u) {
          double x, y;
          ray(u, v, &x, &y);
          sum += Eigen::Vector3d(x, y, 1.0).normalized();
        }
      }
      const Eigen::Vector3d axis = sum.normalized();
      double min_cos = 1.0;
      for (int v = v0; v < v1; ++v) {
        for (int u = u0; u < u1; ++u) {
          double x, y;
          ray(u, v, &x, &y);
          min_cos = std::min(min_cos, Eigen::Vector3d(x, y, 1.0).normalized().dot(axis));
        }
      }
      // A small margin for the float arithmetic of the test.
      const double half = std::acos(std::clamp(min_cos, -1.0, 1.0)) + 1e-4;
      Cone& c = rays->cones[ty * rays->tiles_x + tx];
      for (int k = 0; k < 3; ++k) c.axis[k] = static_cast<float>(axis[k]);
      c.cos_half = static_cast<float>(std::cos(half));
      c.sin_half = static_cast<float>(std::sin(half));
    }
  });
  return rays;
}

// The rays of the last few cameras, shared by all scenes (they depend on the camera only).
std::shared_ptr<const CameraRays> GetCameraRays(const PinholeCamera& camera) {
  static std::mutex mutex;
  static std::vector<std::shared_ptr<const CameraRays>> cache;
  constexpr size_t kCapacity = 6;
  {
    std::lock_guard<std::mutex> lock(mutex);
    for (size_t i = 0; i < cache.size(); ++i) {
      if (cache[i]->camera == camera) {
        std::shared_ptr<const CameraRays> hit = cache[i];
        cache.erase(cache.begin() + static_cast<std::ptrdiff_t>(i));
        cache.insert(cache.begin(), hit);
        return hit;
      }
    }
  }
  std::shared_ptr<const CameraRays> rays = BuildCameraRays(camera);
  std::lock_guard<std::mutex> lock(mutex);
  cache.insert(cache.begin(), rays);
  if (cache.size() > kCapacity) cache.resize(kCapacity);
  return rays;
}

// ---- Per-frame data ------------------------------------------------------------------------

// A bounding sphere seen from the camera: direction to the centre and angular radius.
struct SphereView {
  float dir[3] = {0, 0, 1};
  float sin_r = 0, cos_r = 1;
  bool contains_camera = true;
};

SphereView ViewSphere(const Eigen::Vector3d& center, double radius, const Eigen::Vector3d& o) {
  SphereView s;
  const Eigen::Vector3d v = center - o;
  const double d = v.norm();
  if (d <= radius * 1.0001 + 1e-9) return s;
  s.contains_camera = false;
  for (int k = 0; k < 3; ++k) s.dir[k] = static_cast<float>(v[k] / d);
  const double sr = radius / d;
  s.sin_r = static_cast<float>(sr);
  s.cos_r = static_cast<float>(std::sqrt(std::max(0.0, 1.0 - sr * sr)));
  return s;
}

// Whether a sphere may meet a cone (axis a, half angle with cos ct and sin st): the angle
// between the axis and the centre is at most the sum of the two half angles.
inline bool Meets(const SphereView& s, const float a[3], float ct, float st) {
  if (s.contains_camera) return true;
  const float c = s.dir[0] * a[0] + s.dir[1] * a[1] + s.dir[2] * a[2];
  return c >= s.cos_r * ct - s.sin_r * st - 1e-5f;
}

struct FrameBox {
  V4 lo, hi;  // relative to the camera centre; lane 3 is -/+ 1e30 (never limits the slabs)
};

struct FramePart {
  const Texture* texture;  // or null
  float inv_texel2;        // 1 / texel size^2
  float m[9];              // canonical_from_world (row-major), scale included
  float oc[3];             // camera centre in the canonical frame
  float h;                 // canonical capsule length (0: ellipsoid)
  float c_cyl;             // oc.x^2 + oc.z^2 - 1
  float c_sph;             // |oc|^2 - 1 (ellipsoids)
  int def;                 // index into FigureModel::parts
  float v_scale;           // texture v per canonical unit along the axis
};

// A face's material, resolved for the frame.
struct FaceRuntime {
  const Texture* texture = nullptr;
  float su = 0, ou = 0, sv = 0, ov = 0;
  float inv_texel2 = 1.0f;  // 1 / texel size^2
};

struct Frame {
  std::vector<FaceRuntime> faces;  // 6 per box
  float o[3];
  float r[9];  // world_from_camera, row-major
  std::vector<FrameBox> boxes;
  bool inside_first = false;  // the camera is inside boxes[0] (the room)
  std::vector<SphereView> box_spheres, group_spheres;
  bool figure = false;
  SphereView figure_sphere;
  std::vector<FramePart> parts;
  std::vector<SphereView> part_spheres;
  float light[3];
  float ambient = 0.3f, light_ref = 3.0f;
  float shadow_x = 0, shadow_z = 0, shadow_inv2s2 = 0;  // blob shadow of the figure
};

}  // namespace

Eigen::Matrix3d PartFrame(const PartDef& p) {
  const Eigen::Vector3d ab = p.b - p.a;
  if (ab.norm() < 1e-12) return Eigen::Matrix3d::Identity();
  const Eigen::Vector3d y = ab.normalized();
  Eigen::Vector3d ref(0, 0, 1);
  if (std::abs(y.dot(ref)) > 0.9) ref = Eigen::Vector3d(0, -1, 0);
  const Eigen::Vector3d z = (ref - ref.dot(y) * y).normalized();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  return r;
}

namespace {

Frame PrepareFrame(const SceneLayout& layout, const std::vector<Texture>& textures, double t,
                   const Rigid3d& world_from_camera) {
  Frame f;
  for (const StaticBox& b : layout.boxes) {
    for (const FaceMaterial& m : b.faces) {
      FaceRuntime r;
      r.texture = m.texture >= 0 ? &textures[m.texture] : nullptr;
      r.su = m.su;
      r.ou = m.ou;
      r.sv = m.sv;
      r.ov = m.ov;
      r.inv_texel2 = 1.0f / (m.texel_m * m.texel_m);
      f.faces.push_back(r);
    }
  }
  const Eigen::Vector3d o = world_from_camera.translation;
  const Eigen::Matrix3d r = world_from_camera.rotation.toRotationMatrix();
  for (int k = 0; k < 3; ++k) {
    f.o[k] = static_cast<float>(o[k]);
    for (int c = 0; c < 3; ++c) f.r[3 * k + c] = static_cast<float>(r(k, c));
  }
  f.boxes.resize(layout.boxes.size());
  f.box_spheres.resize(layout.boxes.size());
  for (size_t i = 0; i < layout.boxes.size(); ++i) {
    const StaticBox& b = layout.boxes[i];
    f.boxes[i].lo = V4{b.lo[0] - f.o[0], b.lo[1] - f.o[1], b.lo[2] - f.o[2], -1e30f};
    f.boxes[i].hi = V4{b.hi[0] - f.o[0], b.hi[1] - f.o[1], b.hi[2] - f.o[2], 1e30f};
    const Eigen::Vector3d lo = b.lo.cast<double>(), hi = b.hi.cast<double>();
    f.box_spheres[i] = ViewSphere((lo + hi) / 2, (hi - lo).norm() / 2, o);
  }
  if (!layout.boxes.empty()) {
    const StaticBox& b = layout.boxes[0];
    f.inside_first = (o.cast<float>().array() > b.lo.array()).all() &&
                     (o.cast<float>().array() < b.hi.array()).all();
  }
  for (const BoxGroup& g : layout.groups) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = Eigen::Vector3d::Constant(-1e30);
    for (int i = g.first; i < g.first + g.count; ++i) {
      lo = lo.cwiseMin(layout.boxes[i].lo.cast<double>());
      hi = hi.cwiseMax(layout.boxes[i].hi.cast<double>());
    }
    f.group_spheres.push_back(ViewSphere((lo + hi) / 2, (hi - lo).norm() / 2, o));
  }
  for (int k = 0; k < 3; ++k) f.light[k] = static_cast<float>(layout.light[k]);
  f.ambient = static_cast<float>(layout.ambient);
  f.light_ref = static_cast<float>(layout.light_range_m);
  if (layout.has_figure) {
    const FigurePose pose = layout.FigurePoseAt(t);
    f.figure = true;
    const std::vector<PartDef>& defs = layout.figure.parts;
    THROW_CHECK_LE(defs.size(), static_cast<size_t>(kMaxParts));
    std::vector<Eigen::Vector3d> centers;
    std::vector<double> radii;
    for (size_t i = 0; i < defs.size(); ++i) {
      const PartDef& p = defs[i];
      const BoneFrame& bone = pose.bones[p.bone];
      const Eigen::Matrix3d rw = bone.rotation * PartFrame(p);
      const Eigen::Vector3d a = bone.origin + bone.rotation * p.a;
      const Eigen::Vector3d b = bone.origin + bone.rotation * p.b;
      const Eigen::Matrix3d m = p.radii.cwiseInverse().asDiagonal() * rw.transpose();
      const Eigen::Vector3d oc = m * (o - a);
      FramePart fp;
      for (int k = 0; k < 3; ++k) {
        fp.oc[k] = static_cast<float>(oc[k]);
        for (int c = 0; c < 3; ++c) fp.m[3 * k + c] = static_cast<float>(m(k, c));
      }
      fp.h = static_cast<float>((p.b - p.a).norm() / p.radii.y());
      fp.c_cyl = static_cast<float>(oc.x() * oc.x() + oc.z() * oc.z() - 1.0);
      fp.c_sph = static_cast<float>(oc.squaredNorm() - 1.0);
      fp.def = static_cast<int>(i);
      fp.texture = p.texture >= 0 ? &textures[p.texture] : nullptr;
      fp.inv_texel2 = 1.0f / (p.texel_m * p.texel_m);
      fp.v_scale = static_cast<float>(p.v_per_m * p.radii.y());
      f.parts.push_back(fp);
      const double radius = (b - a).norm() / 2 + p.radii.maxCoeff();
      centers.push_back((a + b) / 2);
      radii.push_back(radius);
      f.part_spheres.push_back(ViewSphere((a + b) / 2, radius, o));
    }
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& p : centers) c += p;
    c /= static_cast<double>(centers.size());
    double radius = 0.0;
    for (size_t i = 0; i < centers.size(); ++i) {
      radius = std::max(radius, (centers[i] - c).norm() + radii[i]);
    }
    f.figure_sphere = ViewSphere(c, radius, o);
    f.shadow_x = static_cast<float>(pose.root.x());
    f.shadow_z = static_cast<float>(pose.root.z());
    f.shadow_inv2s2 = 1.0f / (2.0f * 0.28f * 0.28f);
  }
  return f;
}

// ---- Pixel kernels -------------------------------------------------------------------------

inline V4 Splat(float x) { return V4{x, x, x, x}; }

inline V4 VMin(V4 a, V4 b) {
#if defined(__SSE__)
  return _mm_min_ps(a, b);
#else
  return a < b ? a : b;
#endif
}
inline V4 VMax(V4 a, V4 b) {
#if defined(__SSE__)
  return _mm_max_ps(a, b);
#else
  return a > b ? a : b;
#endif
}
inline V4 VSqrt(V4 a) {
#if defined(__SSE__)
  return _mm_sqrt_ps(a);
#else
  return V4{std::sqrt(a[0]), std::sqrt(a[1]), std::sqrt(a[2]), std::sqrt(a[3])};
#endif
}
inline float HMax(V4 a) { return std::max(std::max(a[0], a[1]), std::max(a[2], a[3])); }
inline float HMin(V4 a) { return std::min(std::min(a[0], a[1]), std::min(a[2], a[3])); }

// log2 to about 0.01, for the mip level (any positive x, inf included).
inline float FastLog2(float x) {
  uint32_t bits;
  std::memcpy(&bits, &x, 4);
  const float e = static_cast<float>(static_cast<int>((bits >> 23) & 255) - 127);
  bits = (bits & 0x007FFFFFu) | 0x3F800000u;
  float m;
  std::memcpy(&m, &bits, 4);
  return e + (m - 1.0f) * (1.3465552f - 0.34655523f * (m - 1.0f));
}

inline float FastAtan2(float y, float x) {
  const float ax = std::fabs(x), ay = std::fabs(y);
  const float mx = std::max(ax, ay), mn = std::min(ax, ay);
  if (mx == 0.0f) return 0.0f;
  const float a = mn / mx;
  const float s = a * a;
  float r = ((-0.0464964749f * s + 0.15931422f) * s - 0.327622764f) * s * a + a;
  if (ay > ax) r = 1.57079637f - r;
  if (x < 0) r = 3.14159274f - r;
  if (y < 0) r = -r;
  return r;
}

inline float FastAcos(float x) {
  x = std::clamp(x, -1.0f, 1.0f);
  const float ax = std::fabs(x);
  float r = ((-0.0187293f * ax + 0.0742610f) * ax - 0.2121144f) * ax + 1.5707288f;
  r *= std::sqrt(1.0f - ax);
  return x < 0 ? 3.14159265f - r : r;
}

// Texture sampling in 16-bit integer lanes (B, G, R, A in lanes 0-3, values 0-255) with
// 7-bit weights: the products of differences (|d| <= 255) and weights (<= 128) fit int16.
// Texture sampling is split in two: SetupSample computes the texel addresses and weights
// (and prefetches the texels), FetchSample loads and blends them. The renderer sets up a
// whole row of a tile before fetching, so that the texture reads of the row overlap.
//
// Texels are blended in 16-bit integer lanes (B, G, R, A in lanes 0-3, values 0-255) with
// 7-bit weights: the products of differences (|d| <= 255) and weights (<= 128) fit int16.
struct Tap {            // one bilinear sample of one level
  const uint8_t* row0;  // texel (x, y); texel x + 1 follows it in memory
  const uint8_t* row1;  // texel (x, y + 1)
  int wx, wy;           // 0-128
};

struct TexSample {
  Tap a, b;
  int taps = 0;   // 0: no texture, 1: a only, 2: a and b blended
  int blend = 0;  // weight of b, 0-128
};

// One float-to-int conversion per axis gives both the texel and its 7-bit weight:
// 128 * (u * width - 0.5), plus 2^22, a whole number of turns at every level, to stay
// positive. Exact for |u|, |v| < 32 (enough for every mapping of the scene); beyond, still
// a valid texel.
constexpr float kWrapOffset = 4194304.0f - 64.0f;

inline Tap SetupTap(const Texture::Level& level, float u, float v) {
  const int x = static_cast<int>(u * level.width128 + kWrapOffset);
  const int y = static_cast<int>(v * level.height128 + kWrapOffset);
  const size_t column = static_cast<size_t>((x >> 7) & level.mask_x) * 4;
  Tap t;
  t.row0 = level.data + static_cast<size_t>((y >> 7) & level.mask_y) * level.step + column;
  t.row1 = level.data + static_cast<size_t>(((y >> 7) + 1) & level.mask_y) * level.step + column;
  t.wx = x & 127;
  t.wy = y & 127;
  __builtin_prefetch(t.row0);
  __builtin_prefetch(t.row1);
  return t;
}

// footprint2 is the square of the pixel's size in level-0 texels. Between mip levels the
// blend is narrowed to the middle third of each octave (a second level is sampled for a
// third of the pixels only, and the result is still continuous in the footprint).
inline void SetupSample(const Texture& tex, float u, float v, float footprint2, TexSample* s) {
  const int levels = static_cast<int>(tex.views.size());
  s->taps = 1;
  if (!(footprint2 > 1.0f) || levels == 1) {
    s->a = SetupTap(tex.views[0], u, v);
    return;
  }
  const float lod = std::min(0.5f * FastLog2(footprint2), static_cast<float>(levels - 1));
  const int l0 = static_cast<int>(lod);
  const float blend = std::clamp(3.0f * (lod - static_cast<float>(l0)) - 1.0f, 0.0f, 1.0f);
  if (l0 >= levels - 1 || blend <= 0.0f) {
    s->a = SetupTap(tex.views[l0], u, v);
  } else if (blend >= 1.0f) {
    s->a = SetupTap(tex.views[l0 + 1], u, v);
  } else {
    s->a = SetupTap(tex.views[l0], u, v);
    s->b = SetupTap(tex.views[l0 + 1], u, v);
    s->blend = static_cast<int>(blend * 128.0f + 0.5f);
    s->taps = 2;
  }
}

#if defined(__SSE2__)
using Texel = __m128i;

inline Texel Lerp16(Texel a, Texel b, int w) {
  const __m128i d = _mm_mullo_epi16(_mm_sub_epi16(b, a), _mm_set1_epi16(static_cast<int16_t>(w)));
  return _mm_add_epi16(a, _mm_srai_epi16(_mm_add_epi16(d, _mm_set1_epi16(64)), 7));
}

inline Texel FetchTap(const Tap& t) {
  const __m128i zero = _mm_setzero_si128();
  const Texel top =
      _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(t.row0)), zero);
  const Texel bottom =
      _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(t.row1)), zero);
  const Texel vertical = Lerp16(top, bottom, t.wy);  // lanes 0-3: texel x, 4-7: x + 1
  return Lerp16(vertical, _mm_srli_si128(vertical, 8), t.wx);
}

inline V4 TexelToFloat(Texel t) {
  return _mm_cvtepi32_ps(_mm_unpacklo_epi16(t, _mm_setzero_si128()));
}
#else
struct Texel {
  int c[4];
};

inline Texel Lerp16(const Texel& a, const Texel& b, int w) {
  Texel r;
  for (int k = 0; k < 4; ++k) r.c[k] = a.c[k] + (((b.c[k] - a.c[k]) * w + 64) >> 7);
  return r;
}

inline Texel FetchTap(const Tap& t) {
  Texel a, b, c, d;
  for (int k = 0; k < 4; ++k) {
    a.c[k] = t.row0[k];
    b.c[k] = t.row0[4 + k];
    c.c[k] = t.row1[k];
    d.c[k] = t.row1[4 + k];
  }
  return Lerp16(Lerp16(a, c, t.wy), Lerp16(b, d, t.wy), t.wx);
}

inline V4 TexelToFloat(const Texel& t) {
  return V4{static_cast<float>(t.c[0]), static_cast<float>(t.c[1]), static_cast<float>(t.c[2]),
            static_cast<float>(t.c[3])};
}
#endif

// -> linear BGR albedo (mid grey without a texture).
inline V4 FetchSample(const TexSample& s) {
  if (s.taps == 0) return V4{0.2f, 0.2f, 0.2f, 0.0f};
  Texel t = FetchTap(s.a);
  if (s.taps == 2) t = Lerp16(t, FetchTap(s.b), s.blend);
  // sRGB -> linear (a cubic fit, within 0.5% of the exact curve).
  const V4 x = TexelToFloat(t) * (1.0f / 255.0f);
  return x * (x * (x * 0.305306011f + 0.682171111f) + 0.012522878f);
}

// Entry distance along d (not normalised) of a canonical capsule (radius 1, axis y from 0
// to h) or unit sphere (h == 0); kInf when missed or behind.
inline float IntersectPart(const FramePart& p, float dx, float dy, float dz) {
  const float cx = p.m[0] * dx + p.m[1] * dy + p.m[2] * dz;
  const float cy = p.m[3] * dx + p.m[4] * dy + p.m[5] * dz;
  const float cz = p.m[6] * dx + p.m[7] * dy + p.m[8] * dz;
  const float ox = p.oc[0], oy = p.oc[1], oz = p.oc[2];
  float yc;
  if (p.h > 0.0f) {
    const float a = cx * cx + cz * cz;
    const float b = ox * cx + oz * cz;
    const float disc = b * b - a * p.c_cyl;
    if (disc < 0.0f) return kInf;  // the infinite cylinder holds the capsule
    if (a > 1e-12f) {
      const float t = (-b - std::sqrt(disc)) / a;
      const float y = oy + t * cy;
      if (y >= 0.0f && y <= p.h) return t > 0.0f ? t : kInf;
      yc = y < 0.0f ? 0.0f : p.h;
    } else {
      yc = cy > 0.0f ? 0.0f : p.h;
    }
  } else {
    const float a = cx * cx + cy * cy + cz * cz;
    const float b = ox * cx + oy * cy + oz * cz;
    const float disc = b * b - a * p.c_sph;
    if (disc < 0.0f) return kInf;
    const float t = (-b - std::sqrt(disc)) / a;
    return t > 0.0f ? t : kInf;
  }
  const float oyc = oy - yc;
  const float a = cx * cx + cy * cy + cz * cz;
  const float b = ox * cx + oyc * cy + oz * cz;
  const float c = ox * ox + oyc * oyc + oz * oz - 1.0f;
  const float disc = b * b - a * c;
  if (disc < 0.0f) return kInf;
  const float t = (-b - std::sqrt(disc)) / a;
  return t > 0.0f ? t : kInf;
}

struct Outputs {
  cv::Mat* depth;
  cv::Mat* color;
  cv::Mat* albedo;
  cv::Mat* cos_incidence;
  cv::Mat* object_id;
};

struct TileContext {
  const SceneLayout* layout;
  const std::vector<Texture>* textures;
  const Frame* frame;
  const CameraRays* rays;
  Outputs out;
};

// One pixel between the two passes over a tile row.
struct Pending {
  TexSample tex;
  float depth, shade, cos_inc;
  uint8_t id;
};

// The primitives that may be seen in one tile.
struct TileScene {
  const Frame* fr;
  const SceneLayout* layout;
  float inv_f;
  bool textured;     // colour or albedo wanted: set up texture samples (else taps = 0)
  bool room_inside;  // boxes[0] is the room and the camera is inside: only its far side
  int first_box;     // the loop over boxes starts here (1 when room_inside)
  int n_boxes = 0, n_parts = 0;
  alignas(16) std::array<FrameBox, kMaxBoxes> boxes;
  std::array<int, kMaxBoxes> box_index;
  std::array<const FramePart*, kMaxParts> parts;
};

// The common end of the shading of one pixel: incidence, mip level, texture addresses,
// light. n is the (not necessarily unit) normal on the side of the camera.
inline void FinishPixel(const TileScene& ts, float best, float xn, float yn, float dx, float dy,
                        float dz, float px, float py, float pz, float nx, float ny, float nz,
                        const Texture* texture, float tu, float tv, float inv_texel2, float shadow,
                        Pending* out) {
  const Frame& fr = *ts.fr;
  const float lx = fr.light[0] - px, ly = fr.light[1] - py, lz = fr.light[2] - pz;
  // One square root and one division for the lengths of the ray, the light vector and
  // the normal, and for the incidence.
  const float nd = std::fabs(nx * dx + ny * dy + nz * dz);
  const V4 lengths = VSqrt(
      V4{xn * xn + yn * yn + 1.0f, lx * lx + ly * ly + lz * lz, nx * nx + ny * ny + nz * nz, 1.0f});
  const V4 invs = Splat(1.0f) / V4{lengths[0], lengths[1], lengths[2], nd};
  out->cos_inc = std::min(1.0f, nd * invs[2] * invs[0]);
  // Squared footprint in texels: (depth / f / texel)^2 / cos.
  const float scale = best * ts.inv_f;
  const float footprint2 = scale * scale * inv_texel2 * lengths[2] * lengths[0] * invs[3];
  out->tex.taps = 0;
  if (texture != nullptr && ts.textured) SetupSample(*texture, tu, tv, footprint2, &out->tex);
  // Lambertian: one point light with a soft (1 / distance) falloff beyond light_ref, plus
  // ambient.
  const float ndl = std::max(0.0f, (nx * lx + ny * ly + nz * lz) * invs[1] * invs[2]);
  const float falloff = std::min(1.0f, fr.light_ref * invs[1]);
  out->shade = std::min(1.0f, (fr.ambient + (1.0f - fr.ambient) * ndl * falloff) * shadow);
  out->depth = best;
}

// The soft contact shadow of the figure on the floor (1 = none).
inline float FloorShadow(const Frame& fr, float px, float pz) {
  const float sx = px - fr.shadow_x, sz = pz - fr.shadow_z;
  const float r2 = sx * sx + sz * sz;
  return r2 < 1.0f ? 1.0f - 0.45f * std::exp(-r2 * fr.shadow_inv2s2) : 1.0f;
}

// Shading of a figure pixel (hit at `best` on part k of the tile).
inline void ShadeFigure(const TileScene& ts, float best, int k, float xn, float yn, float dx,
                        float dy, float dz, Pending* out) {
  const Frame& fr = *ts.fr;
  const FramePart& p = *ts.parts[k];
  const PartDef& def = ts.layout->figure.parts[p.def];
  out->id = kObjectFigure;
  const float cx = p.m[0] * dx + p.m[1] * dy + p.m[2] * dz;
  const float cy = p.m[3] * dx + p.m[4] * dy + p.m[5] * dz;
  const float cz = p.m[6] * dx + p.m[7] * dy + p.m[8] * dz;
  const float qx = p.oc[0] + best * cx, qy = p.oc[1] + best * cy, qz = p.oc[2] + best * cz;
  // Canonical normal; to world by the transpose of m (R * S^-1).
  const float my = qy - std::clamp(qy, 0.0f, p.h);
  const float nx = p.m[0] * qx + p.m[3] * my + p.m[6] * qz;
  const float ny = p.m[1] * qx + p.m[4] * my + p.m[7] * qz;
  const float nz = p.m[2] * qx + p.m[5] * my + p.m[8] * qz;
  const float lon = FastAtan2(qx, qz) * kTwoPiInv + 0.5f;
  float tu, tv;
  if (def.uv == UvMapping::kSpherical) {
    tu = lon;
    tv = FastAcos(qy / std::sqrt(qx * qx + qy * qy + qz * qz)) * (1.0f / 3.14159265f);
  } else {
    tu = lon * def.u_repeat;
    tv = qy * p.v_scale + def.v_offset;
  }
  FinishPixel(ts, best, xn, yn, dx, dy, dz, fr.o[0] + best * dx, fr.o[1] + best * dy,
              fr.o[2] + best * dz, nx, ny, nz, p.texture, tu, tv, p.inv_texel2, 1.0f, out);
}

// Shading of a box pixel: box k of the tile, face on `axis`, on the box's hi side or not.
inline void ShadeBox(const TileScene& ts, float best, int k, int axis, bool hi_side, float xn,
                     float yn, float dx, float dy, float dz, Pending* out) {
  const Frame& fr = *ts.fr;
  out->id = kObjectStatic;
  const float px = fr.o[0] + best * dx, py = fr.o[1] + best * dy, pz = fr.o[2] + best * dz;
  const float d_axis = axis == 0 ? dx : (axis == 1 ? dy : dz);
  const float sign = d_axis > 0.0f ? -1.0f : 1.0f;
  const float nx = axis == 0 ? sign : 0.0f, ny = axis == 1 ? sign : 0.0f,
              nz = axis == 2 ? sign : 0.0f;
  const float a = axis == 0 ? pz : px;
  const float c = axis == 1 ? pz : py;
  const int index = ts.box_index[k];
  const FaceRuntime& face = fr.faces[index * 6 + 2 * axis + (hi_side ? 1 : 0)];
  const float shadow =
      (fr.figure && index == 0 && axis == 1 && !hi_side) ? FloorShadow(fr, px, pz) : 1.0f;
  FinishPixel(ts, best, xn, yn, dx, dy, dz, px, py, pz, nx, ny, nz, face.texture,
              face.su * a + face.ou, face.sv * c + face.ov, face.inv_texel2, shadow, out);
}

// Pass 1 for one pixel, scalar (used where SSE2 is not available).
inline void TracePixel(const TileScene& ts, float xn, float yn, Pending* out) {
  const Frame& fr = *ts.fr;
  const float* R = fr.r;
  const float dx = R[0] * xn + R[1] * yn + R[2];
  const float dy = R[3] * xn + R[4] * yn + R[5];
  const float dz = R[6] * xn + R[7] * yn + R[8];
  // Reciprocal direction for the slabs; a zero component becomes a tiny one of the same
  // sign (no 0 * inf).
  const V4 d = V4{std::fabs(dx) > 1e-20f ? dx : std::copysign(1e-20f, dx),
                  std::fabs(dy) > 1e-20f ? dy : std::copysign(1e-20f, dy),
                  std::fabs(dz) > 1e-20f ? dz : std::copysign(1e-20f, dz), 1.0f};
  const V4 inv = Splat(1.0f) / d;
  float best = kInf;
  int best_box = -1, best_part = -1;
  bool best_inside = false;
  if (ts.room_inside) {
    best = HMin(VMax(ts.boxes[0].lo * inv, ts.boxes[0].hi * inv));
    best_box = 0;
    best_inside = true;
  }
  for (int k = ts.first_box; k < ts.n_boxes; ++k) {
    const V4 t0 = ts.boxes[k].lo * inv, t1 = ts.boxes[k].hi * inv;
    const float tn = HMax(VMin(t0, t1));
    const float tf = HMin(VMax(t0, t1));
    if (tn <= tf && tf > 0.0f) {
      const bool inside = !(tn > 0.0f);
      const float th = inside ? tf : tn;
      if (th < best) {
        best = th;
        best_box = k;
        best_inside = inside;
      }
    }
  }
  for (int k = 0; k < ts.n_parts; ++k) {
    const float t = IntersectPart(*ts.parts[k], dx, dy, dz);
    if (t < best) {
      best = t;
      best_part = k;
      best_box = -1;
    }
  }
  if (!(best < kInf)) {
    out->id = kObjectNone;
    return;
  }
  if (best_box < 0) {
    ShadeFigure(ts, best, best_part, xn, yn, dx, dy, dz, out);
    return;
  }
  // The face: where the ray enters the box (seen from outside) or leaves it (from inside,
  // the room).
  const V4 t0 = ts.boxes[best_box].lo * inv, t1 = ts.boxes[best_box].hi * inv;
  int axis = 0;
  bool hi_side;
  if (!best_inside) {
    const V4 tn = VMin(t0, t1);
    axis = tn[1] > tn[axis] ? 1 : axis;
    axis = tn[2] > tn[axis] ? 2 : axis;
    hi_side = d[axis] < 0.0f;
  } else {
    const V4 tf = VMax(t0, t1);
    axis = tf[1] < tf[axis] ? 1 : axis;
    axis = tf[2] < tf[axis] ? 2 : axis;
    hi_side = d[axis] > 0.0f;
  }
  ShadeBox(ts, best, best_box, axis, hi_side, xn, yn, dx, dy, dz, out);
}

#if defined(__SSE2__)
// ---- Pass 1 for four pixels at once ---------------------------------------------------

inline V4 Select(V4 mask, V4 a, V4 b) {
  return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b));
}
inline __m128i SelectI(V4 mask, __m128i a, __m128i b) {
  const __m128i m = _mm_castps_si128(mask);
  return _mm_or_si128(_mm_and_si128(m, a), _mm_andnot_si128(m, b));
}
inline V4 Abs4(V4 a) { return _mm_andnot_ps(_mm_set1_ps(-0.0f), a); }
// std::clamp(v, lo, hi) for four lanes (the same for -0.0 too).
inline V4 Clamp4(V4 v, V4 lo, V4 hi) {
  return Select(_mm_cmplt_ps(v, lo), lo, Select(_mm_cmplt_ps(hi, v), hi, v));
}

// FastLog2 for four values, the same arithmetic.
inline V4 FastLog2x4(V4 x) {
  const __m128i bits = _mm_castps_si128(x);
  const V4 e = _mm_cvtepi32_ps(_mm_sub_epi32(
      _mm_and_si128(_mm_srli_epi32(bits, 23), _mm_set1_epi32(255)), _mm_set1_epi32(127)));
  const V4 m = _mm_castsi128_ps(
      _mm_or_si128(_mm_and_si128(bits, _mm_set1_epi32(0x007FFFFF)), _mm_set1_epi32(0x3F800000)));
  const V4 one = Splat(1.0f);
  return e + (m - one) * (Splat(1.3465552f) - Splat(0.34655523f) * (m - one));
}

// IntersectPart for four rays.
inline V4 IntersectPart4(const FramePart& p, V4 dx, V4 dy, V4 dz) {
  const V4 inf = Splat(kInf);
  const V4 cx = Splat(p.m[0]) * dx + Splat(p.m[1]) * dy + Splat(p.m[2]) * dz;
  const V4 cy = Splat(p.m[3]) * dx + Splat(p.m[4]) * dy + Splat(p.m[5]) * dz;
  const V4 cz = Splat(p.m[6]) * dx + Splat(p.m[7]) * dy + Splat(p.m[8]) * dz;
  const V4 ox = Splat(p.oc[0]), oy = Splat(p.oc[1]), oz = Splat(p.oc[2]);
  const V4 zero = _mm_setzero_ps();
  if (p.h > 0.0f) {
    const V4 a = cx * cx + cz * cz;
    const V4 b = ox * cx + oz * cz;
    const V4 disc = b * b - a * Splat(p.c_cyl);
    const V4 any = _mm_cmpge_ps(disc, zero);
    if (_mm_movemask_ps(any) == 0) return inf;
    const V4 h = Splat(p.h);
    const V4 side = _mm_cmpgt_ps(a, Splat(1e-12f));
    const V4 t_cyl = (zero - b - VSqrt(VMax(disc, zero))) / Select(side, a, Splat(1.0f));
    const V4 y = oy + t_cyl * cy;
    const V4 body = _mm_and_ps(side, _mm_and_ps(_mm_cmpge_ps(y, zero), _mm_cmple_ps(y, h)));
    const V4 yc = Select(side, Select(_mm_cmplt_ps(y, zero), zero, h),
                         Select(_mm_cmpgt_ps(cy, zero), zero, h));
    const V4 oyc = oy - yc;
    const V4 ca = a + cy * cy;
    const V4 cb = b + oyc * cy;
    const V4 cc = Splat(p.c_cyl) + oyc * oyc;
    const V4 disc2 = cb * cb - ca * cc;
    const V4 t_cap = (zero - cb - VSqrt(VMax(disc2, zero))) / ca;
    const V4 t = Select(body, t_cyl, Select(_mm_cmpge_ps(disc2, zero), t_cap, inf));
    return Select(_mm_and_ps(any, _mm_cmpgt_ps(t, zero)), t, inf);
  }
  const V4 a = cx * cx + cy * cy + cz * cz;
  const V4 b = ox * cx + oy * cy + oz * cz;
  const V4 disc = b * b - a * Splat(p.c_sph);
  const V4 ok = _mm_cmpge_ps(disc, zero);
  if (_mm_movemask_ps(ok) == 0) return inf;
  const V4 t = (zero - b - VSqrt(VMax(disc, zero))) / a;
  return Select(_mm_and_ps(ok, _mm_cmpgt_ps(t, zero)), t, inf);
}

// SetupTap for four lanes at one level, into tap `which` (a or b) of out[0..3].
inline void SetupTaps4(const Texture::Level& view, V4 tu, V4 tv, Tap TexSample::*which,
                       Pending* out) {
  const __m128i x = _mm_cvttps_epi32(tu * Splat(view.width128) + Splat(kWrapOffset));
  const __m128i y = _mm_cvttps_epi32(tv * Splat(view.height128) + Splat(kWrapOffset));
  const __m128i low7 = _mm_set1_epi32(127), mask_y = _mm_set1_epi32(view.mask_y);
  const __m128i column =
      _mm_slli_epi32(_mm_and_si128(_mm_srli_epi32(x, 7), _mm_set1_epi32(view.mask_x)), 2);
  const __m128i row0 = _mm_and_si128(_mm_srli_epi32(y, 7), mask_y);
  const __m128i row1 =
      _mm_and_si128(_mm_add_epi32(_mm_srli_epi32(y, 7), _mm_set1_epi32(1)), mask_y);
  alignas(16) int column_l[4], row0_l[4], row1_l[4], wx_l[4], wy_l[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(column_l), column);
  _mm_store_si128(reinterpret_cast<__m128i*>(row0_l), row0);
  _mm_store_si128(reinterpret_cast<__m128i*>(row1_l), row1);
  _mm_store_si128(reinterpret_cast<__m128i*>(wx_l), _mm_and_si128(x, low7));
  _mm_store_si128(reinterpret_cast<__m128i*>(wy_l), _mm_and_si128(y, low7));
  for (int i = 0; i < 4; ++i) {
    Tap& t = out[i].tex.*which;
    t.row0 = view.data + static_cast<size_t>(row0_l[i]) * view.step + column_l[i];
    t.row1 = view.data + static_cast<size_t>(row1_l[i]) * view.step + column_l[i];
    t.wx = wx_l[i];
    t.wy = wy_l[i];
    __builtin_prefetch(t.row0);
    __builtin_prefetch(t.row1);
  }
}

// SetupSample for four lanes on one texture, with the same arithmetic (so the same texels
// and weights): four lanes at once where they take the same mip level (or pair of levels,
// nearly always), else lane by lane.
inline void SetupSamples4(const Texture& tex, V4 tu, V4 tv, V4 footprint2, Pending* out) {
  const V4 one = Splat(1.0f), zero = _mm_setzero_ps();
  const int levels = static_cast<int>(tex.views.size());
  int level = 0;
  bool two = false;
  V4 blend = zero;
  const int minified = _mm_movemask_ps(_mm_cmpgt_ps(footprint2, one));
  bool uniform = true;
  if (levels > 1 && minified != 0) {
    uniform = minified == 15;
    const V4 lod =
        VMin(Splat(0.5f) * FastLog2x4(footprint2), Splat(static_cast<float>(levels - 1)));
    const __m128i l0 = _mm_cvttps_epi32(lod);
    uniform = uniform && _mm_movemask_epi8(_mm_cmpeq_epi32(l0, _mm_shuffle_epi32(l0, 0))) == 0xFFFF;
    level = _mm_cvtsi128_si32(l0);
    if (uniform && level < levels - 1) {
      blend = VMin(VMax(Splat(3.0f) * (lod - _mm_cvtepi32_ps(l0)) - one, zero), one);
      const int upper = _mm_movemask_ps(_mm_cmpge_ps(blend, one));
      const int lower = _mm_movemask_ps(_mm_cmple_ps(blend, zero));
      if (upper == 15) {
        ++level;
      } else if (lower == 0 && upper == 0) {
        two = true;
      } else {
        uniform = lower == 15;
      }
    }
  }
  if (!uniform) {
    for (int i = 0; i < 4; ++i) SetupSample(tex, tu[i], tv[i], footprint2[i], &out[i].tex);
    return;
  }
  SetupTaps4(tex.views[level], tu, tv, &TexSample::a, out);
  if (two) {
    SetupTaps4(tex.views[level + 1], tu, tv, &TexSample::b, out);
    alignas(16) int weight[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(weight),
                    _mm_cvttps_epi32(blend * Splat(128.0f) + Splat(0.5f)));
    for (int i = 0; i < 4; ++i) out[i].tex.blend = weight[i];
  }
  for (int i = 0; i < 4; ++i) out[i].tex.taps = two ? 2 : 1;
}

// The end of pass 1 for four box pixels on one textured face, the common case (walls,
// floor, large furniture faces): ShadeBox's arithmetic for four lanes at once, so the
// same results. False, with nothing written, for an untextured face.
inline bool UniformFace(const TileScene& ts, int k, int axis, bool hi, V4 px, V4 pz, V4 face_a,
                        V4 face_c, V4 footprint2, V4 shade, V4 cos_inc, V4 best, Pending* out) {
  const Frame& fr = *ts.fr;
  const int index = ts.box_index[k];
  const FaceRuntime& face = fr.faces[index * 6 + 2 * axis + (hi ? 1 : 0)];
  if (face.texture == nullptr || !ts.textured) return false;
  const V4 one = Splat(1.0f);
  V4 shadow = one;
  if (fr.figure && index == 0 && axis == 1 && !hi) {  // the floor
    const V4 sx = px - Splat(fr.shadow_x), sz = pz - Splat(fr.shadow_z);
    if (_mm_movemask_ps(_mm_cmplt_ps(sx * sx + sz * sz, one)) != 0) {
      shadow = V4{FloorShadow(fr, px[0], pz[0]), FloorShadow(fr, px[1], pz[1]),
                  FloorShadow(fr, px[2], pz[2]), FloorShadow(fr, px[3], pz[3])};
    }
  }
  const V4 lit = VMin(shade * shadow, one);  // std::min(1.0f, shade * shadow)
  for (int i = 0; i < 4; ++i) {
    Pending& o = out[i];
    o.id = kObjectStatic;
    o.cos_inc = cos_inc[i];
    o.depth = best[i];
    o.shade = lit[i];
  }
  SetupSamples4(*face.texture, Splat(face.su) * face_a + Splat(face.ou),
                Splat(face.sv) * face_c + Splat(face.ov), footprint2 * Splat(face.inv_texel2), out);
  return true;
}

inline V4 Negate4(V4 a) { return _mm_xor_ps(a, _mm_set1_ps(-0.0f)); }

// FastAtan2 for four lanes, the same arithmetic, with selects for its branches.
inline V4 FastAtan2x4(V4 y, V4 x) {
  const V4 ax = Abs4(x), ay = Abs4(y);
  const V4 mx = VMax(ax, ay), mn = VMin(ax, ay);
  const V4 a = mn / mx;
  const V4 s = a * a;
  V4 r = ((Splat(-0.0464964749f) * s + Splat(0.15931422f)) * s - Splat(0.327622764f)) * s * a + a;
  const V4 zero = _mm_setzero_ps();
  r = Select(_mm_cmpgt_ps(ay, ax), Splat(1.57079637f) - r, r);
  r = Select(_mm_cmplt_ps(x, zero), Splat(3.14159274f) - r, r);
  r = Select(_mm_cmplt_ps(y, zero), Negate4(r), r);
  return Select(_mm_cmpeq_ps(mx, zero), zero, r);
}

// FastAcos for four lanes, the same arithmetic.
inline V4 FastAcos4(V4 x) {
  const V4 one = Splat(1.0f), zero = _mm_setzero_ps();
  x = Clamp4(x, Splat(-1.0f), one);
  const V4 ax = Abs4(x);
  V4 r = ((Splat(-0.0187293f) * ax + Splat(0.0742610f)) * ax - Splat(0.2121144f)) * ax +
         Splat(1.5707288f);
  r = r * VSqrt(one - ax);
  return Select(_mm_cmplt_ps(x, zero), Splat(3.14159265f) - r, r);
}

// The end of pass 1 for four pixels on one part of the figure: ShadeFigure's and
// FinishPixel's arithmetic for four lanes at once, so the same results.
inline void UniformPart(const TileScene& ts, V4 best, int k, V4 xn, V4 yn, V4 dx, V4 dy, V4 dz,
                        Pending* out) {
  const Frame& fr = *ts.fr;
  const FramePart& p = *ts.parts[k];
  const PartDef& def = ts.layout->figure.parts[p.def];
  const float* m = p.m;
  const V4 cx = Splat(m[0]) * dx + Splat(m[1]) * dy + Splat(m[2]) * dz;
  const V4 cy = Splat(m[3]) * dx + Splat(m[4]) * dy + Splat(m[5]) * dz;
  const V4 cz = Splat(m[6]) * dx + Splat(m[7]) * dy + Splat(m[8]) * dz;
  const V4 qx = Splat(p.oc[0]) + best * cx, qy = Splat(p.oc[1]) + best * cy,
           qz = Splat(p.oc[2]) + best * cz;
  const V4 my = qy - Clamp4(qy, _mm_setzero_ps(), Splat(p.h));
  const V4 nx = Splat(m[0]) * qx + Splat(m[3]) * my + Splat(m[6]) * qz;
  const V4 ny = Splat(m[1]) * qx + Splat(m[4]) * my + Splat(m[7]) * qz;
  const V4 nz = Splat(m[2]) * qx + Splat(m[5]) * my + Splat(m[8]) * qz;
  const V4 lon = FastAtan2x4(qx, qz) * Splat(kTwoPiInv) + Splat(0.5f);
  V4 tu, tv;
  if (def.uv == UvMapping::kSpherical) {
    tu = lon;
    tv = FastAcos4(qy / VSqrt(qx * qx + qy * qy + qz * qz)) * Splat(1.0f / 3.14159265f);
  } else {
    tu = lon * Splat(def.u_repeat);
    tv = qy * Splat(p.v_scale) + Splat(def.v_offset);
  }
  // FinishPixel.
  const V4 one = Splat(1.0f);
  const V4 px = Splat(fr.o[0]) + best * dx, py = Splat(fr.o[1]) + best * dy,
           pz = Splat(fr.o[2]) + best * dz;
  const V4 lx = Splat(fr.light[0]) - px, ly = Splat(fr.light[1]) - py, lz = Splat(fr.light[2]) - pz;
  const V4 nd = Abs4(nx * dx + ny * dy + nz * dz);
  const V4 len_d = VSqrt(xn * xn + yn * yn + one);
  const V4 len_l = VSqrt(lx * lx + ly * ly + lz * lz);
  const V4 len_n = VSqrt(nx * nx + ny * ny + nz * nz);
  const V4 inv_d = one / len_d, inv_l = one / len_l, inv_n = one / len_n, inv_nd = one / nd;
  const V4 cos_inc = VMin(one, nd * inv_n * inv_d);
  const V4 scale = best * Splat(ts.inv_f);
  const V4 footprint2 = scale * scale * Splat(p.inv_texel2) * len_n * len_d * inv_nd;
  const V4 ndl = VMax(_mm_setzero_ps(), (nx * lx + ny * ly + nz * lz) * inv_l * inv_n);
  const V4 falloff = VMin(one, Splat(fr.light_ref) * inv_l);
  // (FinishPixel's shadow factor is 1 for the figure, and x * 1 is x.)
  const V4 shade = VMin(one, Splat(fr.ambient) + Splat(1.0f - fr.ambient) * ndl * falloff);
  for (int i = 0; i < 4; ++i) {
    Pending& o = out[i];
    o.id = kObjectFigure;
    o.cos_inc = cos_inc[i];
    o.shade = shade[i];
    o.depth = best[i];
    o.tex.taps = 0;
  }
  if (p.texture != nullptr && ts.textured) SetupSamples4(*p.texture, tu, tv, footprint2, out);
}

// Pass 1 for the pixels u .. u + lanes - 1 (lanes <= 4) of a row; xn4, yn4 their rays.
inline void TraceGroup(const TileScene& ts, V4 xn4, V4 yn4, int lanes, Pending* out) {
  const Frame& fr = *ts.fr;
  const float* R = fr.r;
  const V4 one = Splat(1.0f), zero = _mm_setzero_ps(), inf = Splat(kInf);
  const V4 dx = Splat(R[0]) * xn4 + Splat(R[1]) * yn4 + Splat(R[2]);
  const V4 dy = Splat(R[3]) * xn4 + Splat(R[4]) * yn4 + Splat(R[5]);
  const V4 dz = Splat(R[6]) * xn4 + Splat(R[7]) * yn4 + Splat(R[8]);
  auto guard = [](V4 d) {
    const V4 tiny = _mm_or_ps(_mm_and_ps(d, _mm_set1_ps(-0.0f)), _mm_set1_ps(1e-20f));
    return Select(_mm_cmpgt_ps(Abs4(d), _mm_set1_ps(1e-20f)), d, tiny);
  };
  const V4 ix = one / guard(dx), iy = one / guard(dy), iz = one / guard(dz);
  V4 best = inf;
  V4 inside = zero;                    // mask
  __m128i box = _mm_set1_epi32(-1);    // tile box index, or -1
  __m128i part = _mm_set1_epi32(-1);   // tile part index, or -1
  __m128i axis = _mm_setzero_si128();  // face axis of the box hit
  const __m128i one_i = _mm_set1_epi32(1), two_i = _mm_set1_epi32(2);
  if (ts.room_inside) {
    const FrameBox& b = ts.boxes[0];
    const V4 fx = VMax(Splat(b.lo[0]) * ix, Splat(b.hi[0]) * ix);
    const V4 fy = VMax(Splat(b.lo[1]) * iy, Splat(b.hi[1]) * iy);
    const V4 fz = VMax(Splat(b.lo[2]) * iz, Splat(b.hi[2]) * iz);
    const V4 m1 = _mm_cmplt_ps(fy, fx);
    const V4 fxy = VMin(fx, fy);
    const V4 m2 = _mm_cmplt_ps(fz, fxy);
    best = VMin(fxy, fz);
    axis = SelectI(m2, two_i, SelectI(m1, one_i, _mm_setzero_si128()));
    box = _mm_setzero_si128();
    inside = _mm_castsi128_ps(_mm_set1_epi32(-1));
  }
  for (int k = ts.first_box; k < ts.n_boxes; ++k) {
    const FrameBox& b = ts.boxes[k];
    const V4 t0x = Splat(b.lo[0]) * ix, t1x = Splat(b.hi[0]) * ix;
    const V4 t0y = Splat(b.lo[1]) * iy, t1y = Splat(b.hi[1]) * iy;
    const V4 t0z = Splat(b.lo[2]) * iz, t1z = Splat(b.hi[2]) * iz;
    const V4 nx = VMin(t0x, t1x), ny = VMin(t0y, t1y), nz = VMin(t0z, t1z);
    const V4 fx = VMax(t0x, t1x), fy = VMax(t0y, t1y), fz = VMax(t0z, t1z);
    const V4 nxy = VMax(nx, ny), fxy = VMin(fx, fy);
    const V4 tn = VMax(nxy, nz), tf = VMin(fxy, fz);
    const V4 hit = _mm_and_ps(_mm_cmple_ps(tn, tf), _mm_cmpgt_ps(tf, zero));
    const V4 ins = _mm_cmpngt_ps(tn, zero);
    const V4 th = Select(ins, tf, tn);
    const V4 closer = _mm_and_ps(hit, _mm_cmplt_ps(th, best));
    if (_mm_movemask_ps(closer) == 0) continue;
    const __m128i axis_near = SelectI(_mm_cmpgt_ps(nz, nxy), two_i,
                                      SelectI(_mm_cmpgt_ps(ny, nx), one_i, _mm_setzero_si128()));
    const __m128i axis_far = SelectI(_mm_cmplt_ps(fz, fxy), two_i,
                                     SelectI(_mm_cmplt_ps(fy, fx), one_i, _mm_setzero_si128()));
    best = Select(closer, th, best);
    box = SelectI(closer, _mm_set1_epi32(k), box);
    inside = Select(closer, ins, inside);
    axis = SelectI(closer, SelectI(ins, axis_far, axis_near), axis);
  }
  for (int k = 0; k < ts.n_parts; ++k) {
    const V4 t = IntersectPart4(*ts.parts[k], dx, dy, dz);
    const V4 closer = _mm_cmplt_ps(t, best);
    if (_mm_movemask_ps(closer) == 0) continue;
    best = Select(closer, t, best);
    part = SelectI(closer, _mm_set1_epi32(k), part);
    box = SelectI(closer, _mm_set1_epi32(-1), box);
  }

  // Box pixels, vectorised (lanes that hit the figure or nothing are recomputed or skipped
  // below).
  const V4 px = Splat(fr.o[0]) + best * dx, py = Splat(fr.o[1]) + best * dy,
           pz = Splat(fr.o[2]) + best * dz;
  const V4 lx = Splat(fr.light[0]) - px, ly = Splat(fr.light[1]) - py, lz = Splat(fr.light[2]) - pz;
  const V4 a0 = _mm_castsi128_ps(_mm_cmpeq_epi32(axis, _mm_setzero_si128()));
  const V4 a1 = _mm_castsi128_ps(_mm_cmpeq_epi32(axis, one_i));
  const V4 d_axis = Select(a0, dx, Select(a1, dy, dz));
  const V4 l_axis = Select(a0, lx, Select(a1, ly, lz));
  const V4 positive = _mm_cmpgt_ps(d_axis, zero);
  const V4 hi_side = Select(inside, positive, _mm_cmplt_ps(d_axis, zero));
  const V4 face_a = Select(a0, pz, px);
  const V4 face_c = Select(a1, pz, py);
  const V4 nd = Abs4(d_axis);
  const V4 d2 = xn4 * xn4 + yn4 * yn4 + one;
  const V4 len_d = VSqrt(d2);
  const V4 len_l = VSqrt(lx * lx + ly * ly + lz * lz);
  const V4 inv_d = one / len_d, inv_l = one / len_l, inv_nd = one / nd;
  const V4 cos_inc = VMin(one, nd * inv_d);
  const V4 scale = best * Splat(ts.inv_f);
  const V4 footprint2 = scale * scale * len_d * inv_nd;  // times 1 / texel^2 per lane
  // n . l with n = -sign(d_axis) e_axis.
  const V4 ndl = VMax(zero, Select(positive, zero - l_axis, l_axis) * inv_l);
  const V4 falloff = VMin(one, Splat(fr.light_ref) * inv_l);
  const V4 shade = Splat(fr.ambient) + Splat(1.0f - fr.ambient) * ndl * falloff;

  alignas(16) int box_l[4], part_l[4], axis_l[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(box_l), box);
  _mm_store_si128(reinterpret_cast<__m128i*>(part_l), part);
  _mm_store_si128(reinterpret_cast<__m128i*>(axis_l), axis);
  const int hi_bits = _mm_movemask_ps(hi_side);
  const int hit_bits = _mm_movemask_ps(_mm_cmplt_ps(best, inf));
  if (lanes == 4 && hit_bits == 15 && part_l[0] >= 0 &&
      _mm_movemask_epi8(_mm_cmpeq_epi32(part, _mm_set1_epi32(part_l[0]))) == 0xFFFF) {
    UniformPart(ts, best, part_l[0], xn4, yn4, dx, dy, dz, out);
    return;
  }
  if (lanes == 4 && hit_bits == 15 && box_l[0] >= 0 &&
      _mm_movemask_epi8(_mm_and_si128(_mm_cmpeq_epi32(box, _mm_set1_epi32(box_l[0])),
                                      _mm_cmpeq_epi32(axis, _mm_set1_epi32(axis_l[0])))) ==
          0xFFFF &&
      (hi_bits == 0 || hi_bits == 15) &&
      UniformFace(ts, box_l[0], axis_l[0], hi_bits != 0, px, pz, face_a, face_c, footprint2, shade,
                  cos_inc, best, out)) {
    return;
  }
  for (int i = 0; i < lanes; ++i) {
    Pending& o = out[i];
    if (!((hit_bits >> i) & 1)) {
      o.id = kObjectNone;
      continue;
    }
    if (part_l[i] >= 0) {
      ShadeFigure(ts, best[i], part_l[i], xn4[i], yn4[i], dx[i], dy[i], dz[i], &o);
      continue;
    }
    const int index = ts.box_index[box_l[i]];
    const int ax = axis_l[i];
    const bool hi = (hi_bits >> i) & 1;
    const FaceRuntime& face = fr.faces[index * 6 + 2 * ax + (hi ? 1 : 0)];
    o.id = kObjectStatic;
    o.cos_inc = cos_inc[i];
    o.depth = best[i];
    const float shadow =
        (fr.figure && index == 0 && ax == 1 && !hi) ? FloorShadow(fr, px[i], pz[i]) : 1.0f;
    o.shade = std::min(1.0f, shade[i] * shadow);
    o.tex.taps = 0;
    if (face.texture != nullptr && ts.textured) {
      SetupSample(*face.texture, face.su * face_a[i] + face.ou, face.sv * face_c[i] + face.ov,
                  footprint2[i] * face.inv_texel2, &o.tex);
    }
  }
}
#endif

// Outputs that are null are skipped. kColorOnly: the colour alone (the HQ colour camera,
// the largest image of all), in a leaner loop.
template <bool kTable, bool kColorOnly>
void RenderTile(const TileContext& ctx, int tx, int ty) {
  const Frame& fr = *ctx.frame;
  const CameraRays& rays = *ctx.rays;
  const SceneLayout& layout = *ctx.layout;
  const int w = rays.camera.width, h = rays.camera.height;
  const int u0 = tx * kTile, v0 = ty * kTile;
  const int u1 = std::min(w, u0 + kTile), v1 = std::min(h, v0 + kTile);
  const float* R = fr.r;

  // Cull against the tile's cone (in world).
  const Cone& cone = rays.cones[static_cast<size_t>(ty) * rays.tiles_x + tx];
  const float axis[3] = {R[0] * cone.axis[0] + R[1] * cone.axis[1] + R[2] * cone.axis[2],
                         R[3] * cone.axis[0] + R[4] * cone.axis[1] + R[5] * cone.axis[2],
                         R[6] * cone.axis[0] + R[7] * cone.axis[1] + R[8] * cone.axis[2]};
  const float ct = cone.cos_half, st = cone.sin_half;
  TileScene ts;
  ts.fr = &fr;
  ts.layout = &layout;
  ts.inv_f = rays.inv_focal;
  ts.textured = ctx.out.color != nullptr || ctx.out.albedo != nullptr;
  ts.room_inside = fr.inside_first;
  ts.first_box = 0;
  if (!fr.boxes.empty()) {
    ts.boxes[0] = fr.boxes[0];
    ts.box_index[0] = 0;
    ts.n_boxes = 1;
    ts.first_box = ts.room_inside ? 1 : 0;
  }
  for (size_t g = 0; g < layout.groups.size(); ++g) {
    if (!Meets(fr.group_spheres[g], axis, ct, st)) continue;
    const BoxGroup& group = layout.groups[g];
    for (int i = group.first; i < group.first + group.count && ts.n_boxes < kMaxBoxes; ++i) {
      if (!Meets(fr.box_spheres[i], axis, ct, st)) continue;
      ts.boxes[ts.n_boxes] = fr.boxes[i];
      ts.box_index[ts.n_boxes] = i;
      ++ts.n_boxes;
    }
  }
  if (fr.figure && Meets(fr.figure_sphere, axis, ct, st)) {
    for (size_t i = 0; i < fr.parts.size(); ++i) {
      if (Meets(fr.part_spheres[i], axis, ct, st)) ts.parts[ts.n_parts++] = &fr.parts[i];
    }
  }

  const V4 one = Splat(1.0f);
  std::array<Pending, kTile> pending;
  const float* tile_rays = kTable ? rays.TileRays(tx, ty) : nullptr;
  for (int v = v0; v < v1; ++v) {
    // Pass 1: intersection, surface, lighting, texture addresses (prefetched).
    const float* row_x = kTable ? tile_rays + 2 * kTile * (v - v0) : nullptr;
    const float* row_y = kTable ? row_x + kTile : nullptr;
#if defined(__SSE2__)
    for (int u = u0; u < u1; u += 4) {
      const int lanes = std::min(4, u1 - u);
      V4 xn4, yn4;
      if constexpr (kTable) {
        // (kTile is a multiple of 4; lanes beyond the image read the padding.)
        xn4 = _mm_loadu_ps(row_x + (u - u0));
        yn4 = _mm_loadu_ps(row_y + (u - u0));
      } else {
        xn4 = _mm_loadu_ps(&rays.xs[u]);  // xs is padded by 4 at the end
        yn4 = Splat(rays.ys[v]);
      }
      TraceGroup(ts, xn4, yn4, lanes, &pending[u - u0]);
    }
#else
    for (int u = u0; u < u1; ++u) {
      float xn, yn;
      if constexpr (kTable) {
        xn = row_x[u - u0];
        yn = row_y[u - u0];
      } else {
        xn = rays.xs[u];
        yn = rays.ys[v];
      }
      TracePixel(ts, xn, yn, &pending[u - u0]);
    }
#endif
    // Pass 2: texture reads and the outputs.
    if constexpr (kColorOnly) {
      float* color_row = ctx.out.color->ptr<float>(v);
      // Four-float stores, each spilling into the next pixel's first channel, which that
      // pixel then overwrites (the next tile of the row is done next, by the same thread);
      // not at the end of the image row.
      const int last = u1 == w ? u1 - 1 : u1;
      for (int u = u0; u < last; ++u) {
        const Pending& in = pending[u - u0];
        V4 color = Splat(0.0f);
        if (in.id != kObjectNone) color = VMin(FetchSample(in.tex) * in.shade, one);
        std::memcpy(color_row + 3 * u, &color, sizeof(color));
      }
      for (int u = last; u < u1; ++u) {
        const Pending& in = pending[u - u0];
        V4 color = Splat(0.0f);
        if (in.id != kObjectNone) color = VMin(FetchSample(in.tex) * in.shade, one);
        color_row[3 * u] = color[0];
        color_row[3 * u + 1] = color[1];
        color_row[3 * u + 2] = color[2];
      }
      continue;
    }
    float* depth_row = ctx.out.depth != nullptr ? ctx.out.depth->ptr<float>(v) : nullptr;
    float* color_row = ctx.out.color != nullptr ? ctx.out.color->ptr<float>(v) : nullptr;
    float* albedo_row = ctx.out.albedo != nullptr ? ctx.out.albedo->ptr<float>(v) : nullptr;
    float* cos_row =
        ctx.out.cos_incidence != nullptr ? ctx.out.cos_incidence->ptr<float>(v) : nullptr;
    uint8_t* id_row = ctx.out.object_id != nullptr ? ctx.out.object_id->ptr<uint8_t>(v) : nullptr;
    for (int u = u0; u < u1; ++u) {
      const Pending& in = pending[u - u0];
      if (id_row != nullptr) id_row[u] = in.id;
      if (in.id == kObjectNone) {
        if (depth_row != nullptr) depth_row[u] = 0.0f;
        if (color_row != nullptr)
          color_row[3 * u] = color_row[3 * u + 1] = color_row[3 * u + 2] = 0.0f;
        if (albedo_row != nullptr) albedo_row[u] = 0.0f;
        if (cos_row != nullptr) cos_row[u] = 0.0f;
        continue;
      }
      if (depth_row != nullptr) depth_row[u] = in.depth;
      if (cos_row != nullptr) cos_row[u] = in.cos_inc;
      if (!ts.textured) continue;
      const V4 albedo = FetchSample(in.tex);
      if (color_row != nullptr) {
        const V4 color = VMin(albedo * in.shade, one);
        color_row[3 * u] = color[0];
        color_row[3 * u + 1] = color[1];
        color_row[3 * u + 2] = color[2];
      }
      if (albedo_row != nullptr) {
        albedo_row[u] =
            std::min(1.0f, 0.0722f * albedo[0] + 0.7152f * albedo[1] + 0.2126f * albedo[2]);
      }
    }
  }
}

// Allocates like cv::Mat::create, but never writes into memory the caller still shares
// (a shallow copy of a previous frame's buffer stays intact).
void PrepareBuffer(cv::Mat* m, int rows, int cols, int type) {
  if (m->u != nullptr && m->u->refcount > 1) m->release();
  m->create(rows, cols, type);
}

}  // namespace
}  // namespace scene_internal

void Scene::PrepareCamera(const PinholeCamera& camera) {
  camera.Check();
  scene_internal::GetCameraRays(camera);
}

void Scene::Impl::Render(double t_s, const PinholeCamera& camera, const Rigid3d& world_from_camera,
                         RenderBuffers* out, unsigned outputs) const {
  using namespace scene_internal;
  THROW_CHECK_NOTNULL(out);
  THROW_CHECK_MSG(outputs != 0 && (outputs & ~kRenderAll) == 0,
                  "Render: outputs must name some of the buffers, got " << outputs);
  camera.Check();
  THROW_CHECK_MSG(std::isfinite(t_s), "render time must be finite, got " << t_s);
  THROW_CHECK_MSG(world_from_camera.translation.allFinite(), "camera position must be finite");
  const std::shared_ptr<const CameraRays> rays = GetCameraRays(camera);
  const int w = camera.width, h = camera.height;
  auto want = [&](unsigned output, cv::Mat* m, int type) -> cv::Mat* {
    if ((outputs & output) == 0) return nullptr;
    PrepareBuffer(m, h, w, type);
    return m;
  };
  const Outputs buffers{want(kRenderDepth, &out->depth_m, CV_32FC1),
                        want(kRenderColor, &out->color, CV_32FC3),
                        want(kRenderAlbedo, &out->albedo, CV_32FC1),
                        want(kRenderCosIncidence, &out->cos_incidence, CV_32FC1),
                        want(kRenderObjectId, &out->object_id, CV_8UC1)};
  const bool color_only = outputs == kRenderColor;
  const Frame frame = PrepareFrame(layout, textures, t_s, world_from_camera);
  THROW_CHECK_LE(frame.boxes.size(), static_cast<size_t>(kMaxBoxes));
  const TileContext ctx{&layout, &textures, &frame, rays.get(), buffers};
  ParallelFor(0, static_cast<size_t>(rays->tiles_y), [&](size_t ty) {
    for (int tx = 0; tx < rays->tiles_x; ++tx) {
      const int y = static_cast<int>(ty);
      if (rays->has_table) {
        color_only ? RenderTile<true, true>(ctx, tx, y) : RenderTile<true, false>(ctx, tx, y);
      } else {
        color_only ? RenderTile<false, true>(ctx, tx, y) : RenderTile<false, false>(ctx, tx, y);
      }
    }
  });
}

}  // namespace pairdepth
