#include "pairdepth/geometry/mesh.h"

#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "pairdepth/util/files.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

TriangleMesh UnitSquare() {
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  return mesh;
}

TEST(TriangleMeshTest, AreaOfTwoTrianglesIsTheSquares) {
  EXPECT_NEAR(UnitSquare().Area(), 1.0, 1e-12);
}

TEST(TriangleMeshTest, CheckRejectsBadIndicesAndColourCounts) {
  TriangleMesh mesh = UnitSquare();
  mesh.triangles.push_back({0, 1, 4});
  EXPECT_THROW(mesh.Check(), CheckError);
  mesh = UnitSquare();
  mesh.colors = {{1, 0, 0}};
  EXPECT_THROW(mesh.Check(), CheckError);
}

TEST(WritePlyMeshTest, BinaryLayoutHoldsTheValues) {
  ScopedTempDir dir;
  TriangleMesh mesh = UnitSquare();
  mesh.colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.5, 0.5, 0.5}};
  WritePlyMesh(dir / "m.ply", mesh, {"made by a test"});
  const std::string bytes = ReadTextFile(dir / "m.ply");
  const std::string end = "end_header\n";
  const size_t body = bytes.find(end) + end.size();
  const std::string header = bytes.substr(0, body);
  EXPECT_NE(header.find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(header.find("comment made by a test"), std::string::npos);
  EXPECT_NE(header.find("element vertex 4"), std::string::npos);
  EXPECT_NE(header.find("element face 2"), std::string::npos);
  // 4 vertices of 3 floats + 3 bytes, 2 faces of 1 byte + 3 ints.
  ASSERT_EQ(bytes.size() - body, 4u * 15u + 2u * 13u);
  float x2[3];
  std::memcpy(x2, bytes.data() + body + 2 * 15, sizeof(x2));
  EXPECT_EQ(x2[0], 1.0f);
  EXPECT_EQ(x2[1], 1.0f);
  EXPECT_EQ(x2[2], 1.0f);
  EXPECT_EQ(static_cast<uint8_t>(bytes[body + 3 * 15 + 12]), 128);  // grey 0.5 -> 128
  int32_t face1[3];
  std::memcpy(face1, bytes.data() + body + 4 * 15 + 13 + 1, sizeof(face1));
  EXPECT_EQ(face1[0], 0);
  EXPECT_EQ(face1[1], 2);
  EXPECT_EQ(face1[2], 3);
}

}  // namespace
}  // namespace pairdepth
