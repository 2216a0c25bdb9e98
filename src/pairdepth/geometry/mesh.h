#pragma once
// A triangle mesh as pairdepth passes it between libraries (the simulator's true surfaces,
// recon/'s fused meshes, the distance heat-maps), and its binary PLY writer. Open3D stays
// inside recon/ (docs/design.md); this struct is what its functions take and return, so
// no caller needs Open3D's headers. Reading meshes of any format (PLY, OBJ, STL, OFF, GLTF)
// is recon/'s ReadMesh, with Open3D.
//
// Coordinates are metres in the frame the producer states (a camera's frame for fused
// meshes: x right, y down, z forward).

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

namespace pairdepth {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;  // indices into vertices, counter-clockwise seen
                                           // from outside (the normal points outwards)
  std::vector<Eigen::Vector3d> colors;     // empty, or one RGB in [0, 1] per vertex

  bool HasColors() const { return !colors.empty(); }
  // Throws CheckError when an index is out of range, a colour count differs from the
  // vertex count, or a value is not finite.
  void Check() const;
  // Total surface area, square metres.
  double Area() const;
};

// Writes `mesh` as binary little-endian PLY ("vertex" x y z as float, red green blue as
// uchar when the mesh has colours; "face" vertex_indices as uchar count + int indices),
// atomically (a temporary file renamed over `path`). `comment` lines go into the header.
// Throws InputError naming the path when it cannot be written.
void WritePlyMesh(const std::filesystem::path& path, const TriangleMesh& mesh,
                  const std::vector<std::string>& comments = {});

}  // namespace pairdepth
