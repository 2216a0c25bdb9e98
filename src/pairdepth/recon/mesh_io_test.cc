#include "pairdepth/recon/mesh_io.h"

#include <gtest/gtest.h>

#include "pairdepth/util/files.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

TEST(ReadMeshTest, ReadsBackWhatWritePlyMeshWrote) {
  ScopedTempDir dir;
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 1}, {0.5, 0, 1.25}, {0, 0.5, 1.5}};
  mesh.triangles = {{0, 1, 2}};
  mesh.colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  WritePlyMesh(dir / "m.ply", mesh);
  const TriangleMesh read = ReadMesh(dir / "m.ply");
  ASSERT_EQ(read.vertices.size(), 3u);
  ASSERT_EQ(read.triangles.size(), 1u);
  ASSERT_TRUE(read.HasColors());
  EXPECT_NEAR((read.vertices[1] - mesh.vertices[1]).norm(), 0.0, 1e-7);
  EXPECT_EQ(read.triangles[0], mesh.triangles[0]);
  EXPECT_NEAR(read.colors[2].z(), 1.0, 1e-9);
}

TEST(ReadMeshTest, RefusesMissingAndDamagedFilesByName) {
  ScopedTempDir dir;
  try {
    ReadMesh(dir / "none.ply");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("none.ply: no such mesh file"), std::string::npos);
  }
  WriteFileAtomic(dir / "bad.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 9\n",
                  true);
  try {
    ReadMesh(dir / "bad.ply");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.ply"), std::string::npos);
  }
}

TEST(ReadMeshTest, PutsTheReadersReasonIntoOneMessage) {
  ScopedTempDir dir;
  // A header that promises 4 vertices and gives 1: RPly's complaint (on stderr) becomes part
  // of the message.
  WriteFileAtomic(dir / "short.ply",
                  "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float "
                  "y\nproperty float z\nelement face 1\nproperty list uchar int "
                  "vertex_indices\nend_header\n0 0 0\n",
                  true);
  testing::internal::CaptureStderr();
  testing::internal::CaptureStdout();
  const std::string message = InputErrorMessage([&] { ReadMesh(dir / "short.ply"); });
  EXPECT_EQ(testing::internal::GetCapturedStdout(), "");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_TRUE(Contains(message, "short.ply: not a mesh file Open3D can read")) << message;
  EXPECT_TRUE(Contains(message, "RPly: ")) << message;
  // Vertices only: a point cloud, not a mesh.
  WriteFileAtomic(dir / "points.ply",
                  "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float "
                  "y\nproperty float z\nend_header\n0 0 0\n",
                  true);
  testing::internal::CaptureStdout();
  EXPECT_TRUE(Contains(InputErrorMessage([&] { ReadMesh(dir / "points.ply"); }),
                       "points.ply: the mesh has no triangles"));
  EXPECT_EQ(testing::internal::GetCapturedStdout(), "");
}

}  // namespace
}  // namespace pairdepth
