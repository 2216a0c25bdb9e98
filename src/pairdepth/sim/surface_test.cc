#include "pairdepth/sim/surface.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "pairdepth/sim/scene_internal.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/sim/testing.h"

namespace pairdepth {
namespace {

using testing_mesh::Median;
using testing_mesh::MeshDistance;

SceneOptions ChairTurnOptions(double arc_deg = 90.0) {
  SceneOptions options;
  options.texture_size = 256;
  options.chair_turn_arc_deg = arc_deg;
  options.turn_start_s = 0.2;
  options.turn_end_s = 3.8;
  return options;
}

const Scene& CachedChairTurn(uint64_t seed) {
  static std::map<uint64_t, Scene> cache;
  auto it = cache.find(seed);
  if (it == cache.end()) it = cache.emplace(seed, Scene::Random(seed, ChairTurnOptions())).first;
  return it->second;
}

// Signed volume of a closed mesh (> 0 when its triangles turn counter-clockwise seen from
// outside).
double SignedVolume(const TriangleMesh& mesh) {
  double v = 0.0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    v += mesh.vertices[t[0]].dot(mesh.vertices[t[1]].cross(mesh.vertices[t[2]])) / 6.0;
  }
  return v;
}

// Back-projected figure pixels of the clean depth (every `stride`th pixel), in the camera
// frame.
std::vector<Eigen::Vector3d> FigurePoints(const Scene& scene, double t, const PinholeCamera& camera,
                                          const Rigid3d& pose, int stride = 1) {
  RenderBuffers b;
  scene.Render(t, camera, pose, &b, kRenderDepth | kRenderObjectId);
  std::vector<Eigen::Vector3d> points;
  for (int v = 0; v < camera.height; v += stride) {
    for (int u = 0; u < camera.width; u += stride) {
      if (b.object_id.at<uint8_t>(v, u) != kObjectFigure) continue;
      points.push_back(camera.Unproject(Eigen::Vector2d(u, v), b.depth_m.at<float>(v, u)));
    }
  }
  return points;
}

// ---- One primitive ------------------------------------------------------------------------

TEST(TessellatePrimitiveTest, ClosedOutwardAndWithinTheChordError) {
  for (const double h : {0.0, 2.5}) {
    for (const double e : {0.001, 0.004}) {
      FigurePrimitive q;
      q.a = Eigen::Vector3d(0.3, -0.2, 1.5);
      q.rotation = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
      q.radii = Eigen::Vector3d::Constant(0.12);
      q.h = h;
      const TriangleMesh mesh = TessellatePrimitive(q, e);
      mesh.Check();
      // Closed: every directed edge once, and its reverse once.
      std::map<std::pair<int, int>, int> edges;
      for (const Eigen::Vector3i& t : mesh.triangles) {
        for (int c = 0; c < 3; ++c) ++edges[{t[c], t[(c + 1) % 3]}];
      }
      for (const auto& [edge, count] : edges) {
        EXPECT_EQ(count, 1);
        EXPECT_EQ(edges.count({edge.second, edge.first}), 1u);
      }
      // Outward, with the volume of the shape less the chords' slivers.
      const double r = 0.12, length = h * r;
      const double volume = 4.0 / 3.0 * M_PI * r * r * r + M_PI * r * r * length;
      const double area = 4.0 * M_PI * r * r + 2.0 * M_PI * r * length;
      EXPECT_GT(SignedVolume(mesh), volume - area * e);
      EXPECT_LT(SignedVolume(mesh), volume);
      // Vertices on the surface, triangles within e of it (the shape is round here, so the
      // distance to the surface is r times the canonical depth), and no coarser than needed:
      // the worst centroid is more than a quarter of e inside.
      double worst = 0.0;
      for (const Eigen::Vector3d& v : mesh.vertices) EXPECT_NEAR(q.CanonicalDepth(v), 0.0, 1e-9);
      for (const Eigen::Vector3i& t : mesh.triangles) {
        for (const double w : {1.0 / 3.0, 0.5}) {
          const Eigen::Vector3d p =
              w * mesh.vertices[t[0]] + w * mesh.vertices[t[1]] + (1 - 2 * w) * mesh.vertices[t[2]];
          worst = std::max(worst, -q.CanonicalDepth(p) * r);
        }
      }
      EXPECT_LE(worst, e);
      EXPECT_GT(worst, 0.25 * e);
    }
  }
}

// ---- The figure's surface against the ray caster -----------------------------------------

// (a) Every figure pixel of the clean depth back-projects onto the mesh: within 1.5 mm,
// median within 0.5 mm (the chord error is 1 mm), for the seated chair-turn figure and the
// walking figure of the default scene, with the LQ camera's lens distortion.
TEST(FigureSurfaceTest, RenderedFigureDepthLiesOnTheMesh) {
  SceneOptions walking;
  walking.texture_size = 256;
  const Scene walking_scene = Scene::Random(3, walking);
  const PinholeCamera camera = PresetCameras("default").lq;
  struct Case {
    const Scene* scene;
    double t;
  };
  for (const Case& c : {Case{&CachedChairTurn(2), 1.3}, Case{&walking_scene, 9.0}}) {
    const Rigid3d pose = c.scene->SuggestedWorldFromCamera();
    const TriangleMesh mesh = FigureSurface(*c.scene, c.t, pose);
    mesh.Check();
    const std::vector<Eigen::Vector3d> points = FigurePoints(*c.scene, c.t, camera, pose, 2);
    ASSERT_GT(points.size(), 5000u);
    const MeshDistance distance(mesh);
    std::vector<double> d;
    for (const Eigen::Vector3d& p : points) d.push_back(distance(p));
    EXPECT_LE(*std::max_element(d.begin(), d.end()), 0.0015);
    EXPECT_LE(Median(d), 0.0005);
  }
}

// The triangles inside other parts are gone: the merged surface is smaller than the parts'
// closed surfaces together, and no kept triangle's centroid is more than the chord error
// inside another part.
TEST(FigureSurfaceTest, InnerTrianglesAreRemoved) {
  const Scene& scene = CachedChairTurn(2);
  const std::vector<FigurePrimitive> parts = scene.FigurePrimitivesAt(1.0);
  double closed_area = 0.0;
  for (const FigurePrimitive& q : parts) closed_area += TessellatePrimitive(q, 0.001).Area();
  const TriangleMesh mesh = FigureSurface(scene, 1.0, Rigid3d::Identity());
  EXPECT_LT(mesh.Area(), 0.95 * closed_area);
  EXPECT_GT(mesh.Area(), 0.6 * closed_area);
  int deep = 0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d c = (mesh.vertices[t[0]] + mesh.vertices[t[1]] + mesh.vertices[t[2]]) / 3;
    int inside = 0;
    for (const FigurePrimitive& q : parts) inside += q.CanonicalDepth(c) < -0.05 ? 1 : 0;
    deep += inside > 0 ? 1 : 0;
  }
  EXPECT_EQ(deep, 0);
}

TEST(FigureSurfaceTest, IsInTheCameraFrame) {
  const Scene& scene = CachedChairTurn(2);
  const Rigid3d pose = scene.SuggestedWorldFromCamera();
  const TriangleMesh world = FigureSurface(scene, 1.0, Rigid3d::Identity());
  const TriangleMesh camera = FigureSurface(scene, 1.0, pose);
  ASSERT_EQ(world.vertices.size(), camera.vertices.size());
  for (size_t i = 0; i < world.vertices.size(); i += 97) {
    EXPECT_LT((pose * camera.vertices[i] - world.vertices[i]).norm(), 1e-9);
  }
  // In front of the camera, 1-2 m away.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& v : camera.vertices) mean += v;
  mean /= static_cast<double>(camera.vertices.size());
  EXPECT_GT(mean.z(), 1.0);
  EXPECT_LT(mean.z(), 2.0);
}

// ---- The chair-turn take --------------------------------------------------------------------

// (b) The figure turns rigidly: the clean depth of any instant, moved back by the figure's
// motion, lands on the surface of the first instant; the yaw sweeps the arc, centred on
// facing the camera.
TEST(ChairTurnTest, TheFigureTurnsRigidly) {
  const Scene& scene = CachedChairTurn(2);
  const PinholeCamera camera = PresetCameras("default").lq.Rescaled(320, 240);
  const Rigid3d world_from_camera = scene.SuggestedWorldFromCamera();
  const Rigid3d camera_from_world = world_from_camera.Inverse();
  const double t0 = 0.2;
  const MeshDistance distance(FigureSurface(scene, t0, world_from_camera));
  for (const double t : {0.8, 2.0, 3.8}) {
    const Rigid3d pose = camera_from_world * scene.FigureMotionBetween(t, t0) * world_from_camera;
    std::vector<double> d;
    for (const Eigen::Vector3d& p : FigurePoints(scene, t, camera, world_from_camera)) {
      d.push_back(distance(pose * p));
    }
    ASSERT_GT(d.size(), 2000u);
    EXPECT_LE(*std::max_element(d.begin(), d.end()), 0.0015) << "t = " << t;
    EXPECT_LE(Median(d), 0.0005) << "t = " << t;
  }
  EXPECT_NEAR((scene.FigureYawAt(3.8) - scene.FigureYawAt(0.2)) * 180.0 / M_PI, 90.0, 1e-9);
  EXPECT_NEAR(scene.FigureYawAt(0.0), scene.FigureYawAt(0.2), 1e-12);  // still before
  EXPECT_NEAR(scene.FigureYawAt(4.0), scene.FigureYawAt(3.8), 1e-12);  // and after
  // At the middle the figure faces the camera.
  const double yaw = scene.FigureYawAt(2.0);
  const Eigen::Vector3d facing(std::sin(yaw), 0.0, std::cos(yaw));
  Eigen::Vector3d to_camera = world_from_camera.translation - scene.FigureRootAt(2.0);
  to_camera.y() = 0.0;
  EXPECT_GT(facing.dot(to_camera.normalized()), std::cos(1e-6));
}

// The seated figure on its chair: 1.35-1.55 m in front of the camera, hips at seat height,
// three more parts than a standing figure (seat, column, base), all in the figure's mask;
// the joints do not move.
TEST(ChairTurnTest, SeatedOnAChairInFrontOfTheCamera) {
  for (const uint64_t seed : {2, 7, 11}) {
    const scene_internal::SceneLayout layout =
        scene_internal::RandomLayout(seed, ChairTurnOptions());
    SceneOptions standing_options;
    standing_options.texture_size = 256;
    const scene_internal::SceneLayout standing =
        scene_internal::RandomLayout(seed, standing_options);
    EXPECT_EQ(layout.figure.parts.size(), standing.figure.parts.size() + 3);
    const scene_internal::FigurePose a = layout.FigurePoseAt(0.5), b = layout.FigurePoseAt(3.0);
    EXPECT_NEAR((a.root - b.root).norm(), 0.0, 1e-12);
    EXPECT_GT(a.root.y(), 0.4);
    EXPECT_LT(a.root.y(), 0.65);
    const Eigen::Vector3d c = layout.world_from_camera.translation;
    const double d = Eigen::Vector2d(a.root.x() - c.x(), a.root.z() - c.z()).norm();
    EXPECT_GE(d, 1.35);
    EXPECT_LE(d, 1.55);
    // Relative to the pelvis, every bone is the same at both instants up to the turn.
    const Eigen::Matrix3d turn = b.bones[scene_internal::kPelvis].rotation *
                                 a.bones[scene_internal::kPelvis].rotation.transpose();
    for (int k = 0; k < scene_internal::kBoneCount; ++k) {
      EXPECT_LT((turn * a.bones[k].rotation - b.bones[k].rotation).norm(), 1e-12);
      EXPECT_LT((a.root + turn * (a.bones[k].origin - a.root) - b.bones[k].origin).norm(), 1e-12);
    }
  }
  // The seat and the column are seen, as the figure, by a wide-angle camera in the LQ
  // camera's place (whose close-up ends at the knees): the figure's pixels reach down the
  // column.
  const Scene& scene = CachedChairTurn(2);
  const PinholeCamera camera = PinholeCamera::FromIntrinsics(320, 240, 110, 110, 159.5, 119.5);
  const Rigid3d pose = scene.SuggestedWorldFromCamera();
  const Eigen::Vector3d root = scene.FigureRootAt(1.0);
  int below_hips = 0;
  const double seat_bottom = root.y() - 0.2;
  for (const Eigen::Vector3d& p : FigurePoints(scene, 1.0, camera, pose)) {
    const Eigen::Vector3d w = pose * p;
    if (w.y() < seat_bottom && w.y() > 0.05 &&
        std::hypot(w.x() - root.x(), w.z() - root.z()) < 0.1) {
      ++below_hips;
    }
  }
  EXPECT_GT(below_hips, 0) << "the column is not seen";
}

TEST(ChairTurnTest, OptionsAreChecked) {
  SceneOptions options = ChairTurnOptions(5.0);
  EXPECT_THROW(options.Check(), CheckError);
  options = ChairTurnOptions(400.0);
  EXPECT_THROW(options.Check(), CheckError);
  options = ChairTurnOptions();
  options.turn_end_s = options.turn_start_s;
  EXPECT_THROW(options.Check(), CheckError);
  EXPECT_NO_THROW(ChairTurnOptions(360.0).Check());
  const Scene walking = Scene::Plane(2.0);
  EXPECT_FALSE(walking.IsChairTurn());
  EXPECT_THROW(walking.FigureYawAt(0.0), CheckError);
}

}  // namespace
}  // namespace pairdepth
