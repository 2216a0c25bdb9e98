#pragma once
// Meshes for recon/'s tests: parametric grids and joined meshes.

#include <Eigen/Core>

#include "pairdepth/geometry/mesh.h"

namespace pairdepth {

// A grid of nx x ny cells over [x0, x1] x [y0, y1] at the points f(x, y) (an
// Eigen::Vector3d), two triangles a cell.
template <typename Surface>
TriangleMesh GridMesh(int nx, int ny, double x0, double x1, double y0, double y1, Surface f) {
  TriangleMesh mesh;
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) {
      mesh.vertices.push_back(f(x0 + (x1 - x0) * i / nx, y0 + (y1 - y0) * j / ny));
    }
  }
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
      mesh.triangles.emplace_back(a, b, d);
      mesh.triangles.emplace_back(a, d, c);
    }
  }
  return mesh;
}

// Both meshes' triangles in one mesh (b's indices shifted past a's vertices).
inline TriangleMesh JoinMeshes(const TriangleMesh& a, const TriangleMesh& b) {
  TriangleMesh out = a;
  const int offset = static_cast<int>(a.vertices.size());
  out.vertices.insert(out.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (const Eigen::Vector3i& t : b.triangles) {
    out.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
  }
  if (a.HasColors() && b.HasColors()) {
    out.colors.insert(out.colors.end(), b.colors.begin(), b.colors.end());
  } else {
    out.colors.clear();
  }
  return out;
}

}  // namespace pairdepth
