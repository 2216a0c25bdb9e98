#include "pairdepth/sim/surface.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "pairdepth/util/check.h"

namespace pairdepth {
namespace {

constexpr double kPi = M_PI;

// A point of a canonical capsule's surface by its parameters: theta around the axis and s
// along a meridian at unit speed, from the bottom pole (s = 0) over the bottom cap (to
// pi / 2), the cylinder (to pi / 2 + h) and the top cap to the top pole (s = pi + h).
struct Param {
  double theta = 0.0, s = 0.0;
};

Eigen::Vector3d CanonicalAt(const Param& p, double h) {
  double phi = 0.0, y = 0.0;
  if (p.s < 0.5 * kPi) {
    phi = p.s - 0.5 * kPi;
  } else if (p.s > 0.5 * kPi + h) {
    phi = p.s - 0.5 * kPi - h;
    y = h;
  } else {
    y = p.s - 0.5 * kPi;
  }
  const double c = std::cos(phi);
  return Eigen::Vector3d(c * std::cos(p.theta), y + std::sin(phi), c * std::sin(p.theta));
}

using ParamTriangle = std::array<Param, 3>;

// The parameter grid of a capsule: steps of at most `step` (canonical units) around and
// along, pole fans at both ends; counter-clockwise seen from outside.
std::vector<ParamTriangle> BaseGrid(double h, double step) {
  const int n_around = std::max(8, static_cast<int>(std::ceil(2.0 * kPi / step)));
  const int n_cap = std::max(2, static_cast<int>(std::ceil(0.5 * kPi / step)));
  const int n_length = h > 0.0 ? std::max(1, static_cast<int>(std::ceil(h / step))) : 0;
  std::vector<double> rings;  // s of the rings between the poles
  for (int k = 1; k <= n_cap; ++k) rings.push_back(0.5 * kPi * k / n_cap);
  for (int j = 1; j <= n_length; ++j) rings.push_back(0.5 * kPi + h * j / n_length);
  for (int k = 1; k < n_cap; ++k) rings.push_back(0.5 * kPi + h + 0.5 * kPi * k / n_cap);
  const double pole_top = kPi + h;
  std::vector<ParamTriangle> out;
  for (int k = 0; k < n_around; ++k) {
    const double t0 = 2.0 * kPi * k / n_around, t1 = 2.0 * kPi * (k + 1) / n_around;
    const double tm = 0.5 * (t0 + t1);
    out.push_back({Param{tm, 0.0}, Param{t0, rings.front()}, Param{t1, rings.front()}});
    for (size_t i = 0; i + 1 < rings.size(); ++i) {
      const double s0 = rings[i], s1 = rings[i + 1];
      out.push_back({Param{t0, s0}, Param{t0, s1}, Param{t1, s0}});
      out.push_back({Param{t1, s0}, Param{t0, s1}, Param{t1, s1}});
    }
    out.push_back({Param{tm, pole_top}, Param{t1, rings.back()}, Param{t0, rings.back()}});
  }
  return out;
}

// The step of the parameter grid for a chord error: a canonical triangle whose vertices
// lie on the unit sphere within an angle rho of its circumcentre is within 1 - cos(rho) of
// the sphere, and the map to the world stretches that by at most the largest radius; a
// grid cell of step `step` splits into two triangles with rho <= step / sqrt(2) (the
// cylinder's cells are within 1 - cos(step / 2)).
double GridStep(const FigurePrimitive& q, double max_chord_error_m) {
  const double ratio = std::min(1.0, max_chord_error_m / q.radii.maxCoeff());
  return std::sqrt(2.0) * std::acos(1.0 - ratio);
}

void CheckChordError(double max_chord_error_m) {
  THROW_CHECK_MSG(
      std::isfinite(max_chord_error_m) && max_chord_error_m > 0.0 && max_chord_error_m <= 0.1,
      "max_chord_error_m must be in (0, 0.1], got " << max_chord_error_m);
}

// Merges triangles into a mesh, sharing the vertices of equal parameters (the poles and
// the seam theta = 0 = 2 pi included).
class MeshBuilder {
 public:
  explicit MeshBuilder(TriangleMesh* mesh) : mesh_(mesh) {}
  void Add(const FigurePrimitive& q, const ParamTriangle& t, const Rigid3d& to_output) {
    Eigen::Vector3i tri;
    for (int c = 0; c < 3; ++c) tri[c] = Vertex(q, t[c], to_output);
    mesh_->triangles.push_back(tri);
  }
  void NextPart() { index_.clear(); }

 private:
  int Vertex(const FigurePrimitive& q, const Param& p, const Rigid3d& to_output) {
    const double pole_top = kPi + q.h;
    const bool pole = p.s <= 0.0 || p.s >= pole_top;
    double theta = pole ? 0.0 : std::fmod(p.theta, 2.0 * kPi);
    if (theta < 0.0) theta += 2.0 * kPi;
    // Parameters are sums of halves of grid values: 2^-30 resolves them.
    auto quantise = [](double x) { return static_cast<int64_t>(std::llround(x * 0x1p30)); };
    int64_t qt = quantise(theta);
    if (qt == quantise(2.0 * kPi)) qt = 0;
    const uint64_t key = (static_cast<uint64_t>(qt) << 34) ^ static_cast<uint64_t>(quantise(p.s));
    const auto it = index_.find(key);
    if (it != index_.end()) return it->second;
    const int v = static_cast<int>(mesh_->vertices.size());
    mesh_->vertices.push_back(to_output * q.FromCanonical(CanonicalAt(p, q.h)));
    index_.emplace(key, v);
    return v;
  }
  TriangleMesh* mesh_;
  std::unordered_map<uint64_t, int> index_;
};

}  // namespace

TriangleMesh TessellatePrimitive(const FigurePrimitive& q, double max_chord_error_m) {
  CheckChordError(max_chord_error_m);
  TriangleMesh mesh;
  MeshBuilder builder(&mesh);
  for (const ParamTriangle& t : BaseGrid(q.h, GridStep(q, max_chord_error_m))) {
    builder.Add(q, t, Rigid3d::Identity());
  }
  return mesh;
}

TriangleMesh FigureSurface(const Scene& scene, double t_s, const Rigid3d& world_from_camera,
                           double max_chord_error_m) {
  CheckChordError(max_chord_error_m);
  const std::vector<FigurePrimitive> parts = scene.FigurePrimitivesAt(t_s);
  // Bounding spheres, to skip the parts far from a point.
  std::vector<Eigen::Vector3d> centres;
  std::vector<double> radii;
  for (const FigurePrimitive& q : parts) {
    centres.push_back(q.FromCanonical(Eigen::Vector3d(0.0, 0.5 * q.h, 0.0)));
    radii.push_back(q.radii.maxCoeff() * (1.0 + 0.5 * q.h) * 1.001);
  }
  auto inside_other = [&](size_t self, const Eigen::Vector3d& x) {
    for (size_t j = 0; j < parts.size(); ++j) {
      if (j == self || (x - centres[j]).norm() > radii[j]) continue;
      if (parts[j].CanonicalDepth(x) < 0.0) return true;
    }
    return false;
  };
  // Triangles crossing another part's surface are split (at their parameters' midpoints,
  // so the new vertices lie on the surface) until their edges are at most half the chord
  // error; then a triangle is kept when its centroid is outside every other part. The
  // outline of a removed region is thus within half the chord error of the true one.
  const double min_edge = 0.5 * max_chord_error_m;
  const Rigid3d camera_from_world = world_from_camera.Inverse();
  TriangleMesh out;
  MeshBuilder builder(&out);
  for (size_t i = 0; i < parts.size(); ++i) {
    const FigurePrimitive& q = parts[i];
    builder.NextPart();
    std::vector<ParamTriangle> stack = BaseGrid(q.h, GridStep(q, max_chord_error_m));
    while (!stack.empty()) {
      const ParamTriangle t = stack.back();
      stack.pop_back();
      std::array<Eigen::Vector3d, 3> x;
      for (int c = 0; c < 3; ++c) x[c] = q.FromCanonical(CanonicalAt(t[c], q.h));
      const bool centroid_inside = inside_other(i, (x[0] + x[1] + x[2]) / 3.0);
      bool mixed = false;
      for (int c = 0; c < 3 && !mixed; ++c) mixed = inside_other(i, x[c]) != centroid_inside;
      const double edge =
          std::max({(x[0] - x[1]).norm(), (x[1] - x[2]).norm(), (x[2] - x[0]).norm()});
      if (mixed && edge > min_edge) {
        auto mid = [](const Param& a, const Param& b) {
          return Param{0.5 * (a.theta + b.theta), 0.5 * (a.s + b.s)};
        };
        const Param m01 = mid(t[0], t[1]), m12 = mid(t[1], t[2]), m20 = mid(t[2], t[0]);
        stack.push_back({t[0], m01, m20});
        stack.push_back({m01, t[1], m12});
        stack.push_back({m20, m12, t[2]});
        stack.push_back({m01, m12, m20});
        continue;
      }
      if (!centroid_inside) builder.Add(q, t, camera_from_world);
    }
  }
  return out;
}

}  // namespace pairdepth
