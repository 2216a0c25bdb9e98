#pragma once
// The synthetic world of the simulator: a textured room with furniture and one moving,
// articulated, human-sized figure, and an exact ray caster that renders it for any
// pinhole camera with lens distortion.
//
// World frame: x right, y UP, z forward, metres; the floor is the plane y = 0. Camera
// frames follow geometry/camera.h (x right, y down, z forward). Times are seconds since
// the start of the take ("world time", before any sensor clock).
//
// Rendering is an analytic ray caster, not a rasteriser: for a pixel's ray
// o + s * d with d = R * (x_n, y_n, 1) (normalised image coordinates after undoing lens
// distortion), the hit parameter s IS the z-depth, so the clean depth of a plane is exact
// to float precision, and no tessellation error enters the test oracle.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "pairdepth/geometry/camera.h"
#include "pairdepth/geometry/rigid3d.h"

namespace pairdepth {

// What one camera sees at one instant, before any sensor model.
struct RenderBuffers {
  cv::Mat depth_m;        // CV_32FC1 z-depth in metres; 0 where the ray hits nothing
  cv::Mat color;          // CV_32FC3 linear BGR in [0, 1]: albedo times shading
  cv::Mat albedo;         // CV_32FC1 surface reflectance (luminance of the texture), [0, 1]
  cv::Mat cos_incidence;  // CV_32FC1 |cos| of the angle between surface normal and ray
  cv::Mat object_id;      // CV_8UC1: 0 nothing, 1 room and furniture, 2 the figure
};

// The buffers of RenderBuffers, for Scene::Render's `outputs` (bitwise or).
enum RenderOutput : unsigned {
  kRenderDepth = 1u << 0,
  kRenderColor = 1u << 1,
  kRenderAlbedo = 1u << 2,
  kRenderCosIncidence = 1u << 3,
  kRenderObjectId = 1u << 4,
  kRenderAll = (1u << 5) - 1,
};

inline constexpr uint8_t kObjectNone = 0;
inline constexpr uint8_t kObjectStatic = 1;
inline constexpr uint8_t kObjectFigure = 2;

struct SceneOptions {
  // Room size (x width, y height, z depth), metres; randomised by +-15% per seed.
  Eigen::Vector3d room_size_m{6.0, 2.8, 7.0};
  // Number of furniture boxes along the walls.
  int furniture_count = 4;
  // Seconds the figure spends turning around in place at the start (the paper's actors
  // "first make a turnaround in front of the camera"); then it moves freely.
  double turnaround_s = 6.0;
  // Side of the square texture images (walls, floor, clothing), pixels. Larger = finer
  // texture detail for the HQ colour camera's 1920x1080, slower to generate.
  int texture_size = 1024;
  // How the figure stands while it is not walking (pauses, gestures' rests and the
  // turnaround). kRelaxed: feet apart, arms a little out from the body. kClose: legs
  // together and arms against the torso, as people stand for a photo: gaps of a few
  // millimetres to about 2 cm between the thighs, between the shins and between each arm
  // and the torso (a few HQ pixels at 2 m), which the two cameras see through differently.
  enum class Stance : uint8_t { kRelaxed, kClose };
  Stance stance = Stance::kRelaxed;
  // > 0: the far wall at this distance (metres, +-5 % per seed) in front of the camera,
  // instead of where the room's depth puts it (5-8 m: beyond the HQ's range). At 3.9-4.5 m
  // it is inside the HQ's range and beyond the LQ's, so the HQ alone sees it past every
  // silhouette and through every gap. 0 = the room's depth; else in [3, 10].
  double back_wall_m = 0.0;
  // An office chair with a slatted back (gaps of 1-3 cm between the slats, and between
  // the seat and the back) 2.9-3.4 m in front of the camera, beside the figure's area.
  bool chair = false;
  // > 0: the chair-turn take (`pairdepth simulate --scene chair-turn`, docs/simulator.md):
  // the figure sits on a swivel chair (its seat, column and base are parts of the figure,
  // attached to the pelvis) 1.35-1.55 m in front of the camera and turns RIGIDLY with it
  // about the vertical axis through its hip joints: every joint angle stays constant, only
  // the yaw changes, from -arc/2 to +arc/2 about facing the camera,
  // yaw(t) = facing - arc/2 + arc * smoothstep((t - turn_start_s) / (turn_end_s - turn_start_s)),
  // constant before and after. The room, furniture and light are drawn as in the default
  // scene; the figure's home and the camera come from a stream of their own. In [10, 360]
  // degrees; 0 = the default motion (turnaround, then walking).
  double chair_turn_arc_deg = 0.0;
  double turn_start_s = 0.0, turn_end_s = 4.0;  // the turn's window (chair-turn takes)
  void Check() const;
};

// One primitive of the figure at an instant, exactly as the ray caster renders it: the
// points X whose canonical coordinates x_c = diag(1 / radii) * rotation^T * (X - a) lie in
// a capsule of radius 1 around the y axis from y = 0 to y = h with hemispherical caps (an
// ellipsoid, the unit sphere in canonical coordinates, when h = 0). World frame.
struct FigurePrimitive {
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // world_from_part
  Eigen::Vector3d radii = Eigen::Vector3d::Ones();
  double h = 0.0;
  Eigen::Vector3d ToCanonical(const Eigen::Vector3d& world) const;
  Eigen::Vector3d FromCanonical(const Eigen::Vector3d& canonical) const;
  // The canonical distance from the capsule's axis segment less 1: < 0 inside.
  double CanonicalDepth(const Eigen::Vector3d& world) const;
};

class Scene {
 public:
  // A random room, figure (height, build, clothing, motion) and textures, fully
  // determined by `seed`.
  static Scene Random(uint64_t seed, const SceneOptions& options = {});
  // A single textured plane z = distance in front of a camera at the world origin looking
  // along +z (world_from_camera = PlaneCameraPose()); for tests.
  static Scene Plane(double distance_m, uint64_t seed = 1);

  Scene();
  ~Scene();
  Scene(Scene&&) noexcept;
  Scene& operator=(Scene&&) noexcept;

  // Renders the scene at time t for a camera at world_from_camera. Multi-threaded over
  // rows (ParallelFor). The buffers named in `outputs` (RenderOutput bits) are
  // (re)allocated to the camera's size and filled, each with the same values whatever
  // else is asked for; the others are left as they are. Asking for less is cheaper: the
  // colour alone has less than half the memory traffic of all buffers, and without
  // colour and albedo no texture is read.
  void Render(double t_s, const PinholeCamera& camera, const Rigid3d& world_from_camera,
              RenderBuffers* out, unsigned outputs = kRenderAll) const;

  // Builds the ray table of a camera (rays after undoing lens distortion, shared by all
  // scenes), which the first Render for that camera does otherwise. Call it before
  // rendering a camera's frames in a parallel loop: there the first renders would each
  // build the table, on one core each.
  static void PrepareCamera(const PinholeCamera& camera);

  // A pose for the LQ camera of the rig: about 1.2 m high near one wall, looking at the
  // area where the figure moves, slightly downwards. Deterministic for the scene.
  Rigid3d SuggestedWorldFromCamera() const;

  // Where the figure's pelvis is at time t (world frame), and its height; for tests.
  Eigen::Vector3d FigureRootAt(double t_s) const;
  double FigureHeightM() const;

  // The figure's primitives at time t (world frame), one per part, in the order the ray
  // caster holds them; empty without a figure. sim/surface.h tessellates them.
  std::vector<FigurePrimitive> FigurePrimitivesAt(double t_s) const;

  // Chair-turn scenes (SceneOptions::chair_turn_arc_deg > 0): the figure's yaw at time t
  // (radians; world +y is its axis) and the rigid motion that carries the figure's points
  // at time t0 to where they are at time t (world frame: a rotation about the vertical
  // axis through the hip joints). The axis: through ChairTurnAxisPoint(), along world +y.
  // THROW_CHECK for other scenes.
  bool IsChairTurn() const;
  double FigureYawAt(double t_s) const;
  Rigid3d FigureMotionBetween(double t0_s, double t_s) const;
  Eigen::Vector3d ChairTurnAxisPoint() const;

  // Camera pose used with Scene::Plane: at the origin, looking along world +z, image y
  // pointing down (world -y): a half turn about z, camera (x, y, z) -> world (-x, -y, z).
  static Rigid3d PlaneCameraPose();

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace pairdepth
