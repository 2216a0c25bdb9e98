#include "pairdepth/recon/mesh_io.h"

#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/TriangleMeshIO.h>

#include <system_error>

#include "pairdepth/util/check.h"

namespace pairdepth {

TriangleMesh ReadMesh(const std::filesystem::path& path) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) {
    THROW_INPUT_ERROR << path.string() << ": no such mesh file";
  }
  open3d::geometry::TriangleMesh loaded;
  open3d::io::ReadTriangleMeshOptions options;
  options.print_progress = false;
  if (!open3d::io::ReadTriangleMesh(path.string(), loaded, options)) {
    THROW_INPUT_ERROR << path.string()
                      << ": not a mesh file Open3D can read (PLY, OBJ, STL, OFF, GLTF)";
  }
  if (loaded.triangles_.empty()) {
    THROW_INPUT_ERROR << path.string() << ": the mesh has no triangles";
  }
  TriangleMesh mesh;
  mesh.vertices = loaded.vertices_;
  mesh.triangles = loaded.triangles_;
  if (loaded.HasVertexColors()) mesh.colors = loaded.vertex_colors_;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    if (!v.allFinite()) THROW_INPUT_ERROR << path.string() << ": a vertex is not finite";
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || t[k] >= static_cast<int>(mesh.vertices.size())) {
        THROW_INPUT_ERROR << path.string() << ": a triangle indexes vertex " << t[k] << " of "
                          << mesh.vertices.size();
      }
    }
  }
  return mesh;
}

}  // namespace pairdepth
