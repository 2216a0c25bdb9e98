#pragma once
// Reading meshes for the reconstruction commands: any format Open3D reads (PLY, OBJ, STL,
// OFF, GLTF), so meshes from other tools (InfiniTAM, Open3D, MeshLab, a scanner) can be
// compared with pairdepth's. Writing is geometry/mesh.h's WritePlyMesh.

#include <filesystem>

#include "pairdepth/geometry/mesh.h"

namespace pairdepth {

// Throws InputError naming the path when the file is missing, not a mesh Open3D can read
// (with the reader's reason, e.g. RPly's "Error reading 'x' of 'vertex' number 5"), or has
// no triangles. Prints nothing: Open3D's warnings are silenced, and what its C readers print
// on stderr during the read is caught for the message (so do not read meshes while other
// threads write stderr).
TriangleMesh ReadMesh(const std::filesystem::path& path);

}  // namespace pairdepth
