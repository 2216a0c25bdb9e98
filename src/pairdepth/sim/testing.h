#pragma once
// Test helpers of sim/'s tests, header-only: for meshes (no Open3D here): point-to-mesh distances
// by a uniform grid of triangle buckets, and a reader of the binary PLY that WritePlyMesh writes.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include "pairdepth/geometry/mesh.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace testing_mesh {

// The closest point of triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5).
inline Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                              const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  }
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Distances from points to a mesh, exact within `search_m` of the mesh (farther points get
// infinity).
class MeshDistance {
 public:
  MeshDistance(const TriangleMesh& mesh, double cell_m = 0.02, double search_m = 0.01)
      : mesh_(mesh), cell_(cell_m), search_(search_m) {
    for (size_t t = 0; t < mesh_.triangles.size(); ++t) {
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
      for (int c = 0; c < 3; ++c) {
        lo = lo.cwiseMin(mesh_.vertices[mesh_.triangles[t][c]]);
        hi = hi.cwiseMax(mesh_.vertices[mesh_.triangles[t][c]]);
      }
      const Eigen::Vector3i l = Cell(lo), h = Cell(hi);
      for (int x = l.x(); x <= h.x(); ++x)
        for (int y = l.y(); y <= h.y(); ++y)
          for (int z = l.z(); z <= h.z(); ++z)
            buckets_[Key(x, y, z)].push_back(static_cast<int>(t));
    }
  }
  double operator()(const Eigen::Vector3d& p) const {
    const Eigen::Vector3i l = Cell(p - Eigen::Vector3d::Constant(search_));
    const Eigen::Vector3i h = Cell(p + Eigen::Vector3d::Constant(search_));
    double best = std::numeric_limits<double>::infinity();
    for (int x = l.x(); x <= h.x(); ++x)
      for (int y = l.y(); y <= h.y(); ++y)
        for (int z = l.z(); z <= h.z(); ++z) {
          const auto it = buckets_.find(Key(x, y, z));
          if (it == buckets_.end()) continue;
          for (const int t : it->second) {
            const Eigen::Vector3i& tri = mesh_.triangles[t];
            const Eigen::Vector3d q = ClosestPointOnTriangle(
                p, mesh_.vertices[tri[0]], mesh_.vertices[tri[1]], mesh_.vertices[tri[2]]);
            best = std::min(best, (q - p).norm());
          }
        }
    return best;
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3d& p) const {
    return (p / cell_).array().floor().cast<int>();
  }
  static uint64_t Key(int x, int y, int z) {
    return (static_cast<uint64_t>(x + (1 << 20)) << 42) |
           (static_cast<uint64_t>(y + (1 << 20)) << 21) | static_cast<uint64_t>(z + (1 << 20));
  }
  TriangleMesh mesh_;
  double cell_, search_;
  std::unordered_map<uint64_t, std::vector<int>> buckets_;
};

// The median of `values` (copied).
inline double Median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// Reads the binary PLY WritePlyMesh writes (float xyz, optional uchar rgb, uchar-counted
// int faces); `comments` gets the header's comment lines.
inline TriangleMesh ReadWrittenPly(const std::filesystem::path& path,
                                   std::vector<std::string>* comments = nullptr) {
  const std::string bytes = ReadFileBytes(path);
  const size_t end = bytes.find("end_header\n");
  std::istringstream header(bytes.substr(0, end));
  std::string line;
  size_t vertices = 0, faces = 0;
  bool colors = false;
  while (std::getline(header, line)) {
    std::istringstream words(line);
    std::string w;
    words >> w;
    if (w == "comment" && comments != nullptr) comments->push_back(line.substr(8));
    if (w == "element") {
      std::string kind;
      size_t n = 0;
      words >> kind >> n;
      (kind == "vertex" ? vertices : faces) = n;
    }
    if (w == "property" && line.find("red") != std::string::npos) colors = true;
  }
  TriangleMesh mesh;
  const char* p = bytes.data() + end + 11;
  for (size_t i = 0; i < vertices; ++i) {
    float xyz[3];
    std::memcpy(xyz, p, sizeof(xyz));
    p += sizeof(xyz) + (colors ? 3 : 0);
    mesh.vertices.emplace_back(xyz[0], xyz[1], xyz[2]);
  }
  for (size_t i = 0; i < faces; ++i) {
    int idx[3];
    std::memcpy(idx, p + 1, sizeof(idx));
    p += 1 + sizeof(idx);
    mesh.triangles.emplace_back(idx[0], idx[1], idx[2]);
  }
  return mesh;
}

}  // namespace testing_mesh
}  // namespace pairdepth
