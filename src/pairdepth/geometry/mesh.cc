#include "pairdepth/geometry/mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace pairdepth {

void TriangleMesh::Check() const {
  THROW_CHECK_MSG(colors.empty() || colors.size() == vertices.size(),
                  colors.size() << " colours for " << vertices.size() << " vertices");
  for (size_t i = 0; i < vertices.size(); ++i) {
    THROW_CHECK_MSG(vertices[i].allFinite(), "vertex " << i << " is not finite");
  }
  const int n = static_cast<int>(vertices.size());
  for (size_t t = 0; t < triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      THROW_CHECK_MSG(triangles[t][k] >= 0 && triangles[t][k] < n,
                      "triangle " << t << " indexes vertex " << triangles[t][k] << " of " << n);
    }
  }
}

double TriangleMesh::Area() const {
  double area = 0.0;
  for (const Eigen::Vector3i& t : triangles) {
    area += 0.5 * (vertices[t[1]] - vertices[t[0]]).cross(vertices[t[2]] - vertices[t[0]]).norm();
  }
  return area;
}

namespace {

template <typename T>
void Append(std::string* out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));  // x86-64 and ARM are little-endian, as the header says
  out->append(bytes, sizeof(T));
}

uint8_t ColorByte(double c) {
  return static_cast<uint8_t>(std::lround(std::clamp(c, 0.0, 1.0) * 255.0));
}

}  // namespace

// PLY is written here rather than with Open3D so that libraries below recon/ (the
// simulator's true surfaces) can write meshes without linking it; the format is a header
// and two packed arrays.
void WritePlyMesh(const std::filesystem::path& path, const TriangleMesh& mesh,
                  const std::vector<std::string>& comments) {
  mesh.Check();
  std::string out = "ply\nformat binary_little_endian 1.0\n";
  for (const std::string& comment : comments) out += "comment " + comment + "\n";
  out += "element vertex " + std::to_string(mesh.vertices.size()) + "\n";
  out += "property float x\nproperty float y\nproperty float z\n";
  if (mesh.HasColors()) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += "element face " + std::to_string(mesh.triangles.size()) + "\n";
  out += "property list uchar int vertex_indices\nend_header\n";
  out.reserve(out.size() + mesh.vertices.size() * 15 + mesh.triangles.size() * 13);
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    for (int k = 0; k < 3; ++k) Append(&out, static_cast<float>(mesh.vertices[i][k]));
    if (mesh.HasColors()) {
      for (int k = 0; k < 3; ++k) Append(&out, ColorByte(mesh.colors[i][k]));
    }
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    Append(&out, static_cast<uint8_t>(3));
    for (int k = 0; k < 3; ++k) Append(&out, static_cast<int32_t>(t[k]));
  }
  WriteFileAtomic(path, out, /*overwrite=*/true);
}

}  // namespace pairdepth
