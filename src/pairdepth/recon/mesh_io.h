#pragma once
// Reading meshes for the reconstruction commands: any format Open3D reads (PLY, OBJ, STL,
// OFF, GLTF), so meshes from other tools (InfiniTAM, Open3D, MeshLab, a scanner) can be
// compared with pairdepth's. Writing is geometry/mesh.h's WritePlyMesh.

#include <filesystem>

#include "pairdepth/geometry/mesh.h"

namespace pairdepth {

// Throws InputError naming the path when the file is missing, not a mesh Open3D can read,
// or has no triangles.
TriangleMesh ReadMesh(const std::filesystem::path& path);

}  // namespace pairdepth
