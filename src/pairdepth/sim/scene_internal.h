#pragma once
// Internals of the scene, shared by scene.cc (construction and the public API),
// textures.cc (procedural texture images), figure.cc (the articulated figure, its
// skeleton and its motion) and raycast.cc (the renderer), and by scene_test.cc.
// Nothing here is part of the library's API.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "pairdepth/sim/scene.h"
#include "pairdepth/sim/splitmix64.h"

namespace pairdepth {
namespace scene_internal {

// Hue in degrees (any value), saturation and value in [0, 1] -> BGR 0-255 (textures.cc).
cv::Scalar Hsv(double h, double s, double v);

class Rng;
// A random colour of hue [h0, h1) degrees, saturation [s0, s1) and value [v0, v1) (Hsv),
// drawn value first, then saturation, then hue: the order GCC evaluated the arguments of
// Hsv(rng->Uniform(...), rng->Uniform(...), rng->Uniform(...)) in, which the textures and
// scenes were made with, now fixed for every compiler (textures.cc).
cv::Scalar RandomHsv(Rng* rng, double h0, double h1, double s0, double s1, double v0, double v1);

// ---------------------------------------------------------------------------------------
// Random numbers: a splitmix64 stream (sim/splitmix64.h), with the draws the scene needs.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  uint64_t Next() { return SplitMix64Mix(state_ += kSplitMix64Gamma); }
  // [0, 1)
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // [lo, hi], inclusive.
  int UniformInt(int lo, int hi) {
    return lo + static_cast<int>(Next() % static_cast<uint64_t>(hi - lo + 1));
  }
  bool Bernoulli(double p) { return Uniform() < p; }
  double Normal();
  // An independent generator for a named part of the scene (room, textures, figure, ...),
  // so that drawing more numbers in one part does not change the others.
  Rng Fork(uint64_t stream) const;

 private:
  uint64_t state_;
};

// ---------------------------------------------------------------------------------------
// Textures: 8-bit sRGB BGRA images with a mip pyramid (averaged in linear light), sampled
// trilinearly and wrapping in u and v. Sides are powers of two (wrapping by bit masks).
struct Texture {
  struct Level {
    // Row-major; each row carries kPad more texels, copies of its first ones, so that a
    // texel and its right neighbour are always adjacent in memory (and the row stride is
    // not a power of two, which would put the rows a tile of pixels reads into the same
    // cache sets).
    const uint8_t* data = nullptr;
    size_t step = 0;                          // bytes per row
    float width128 = 0.0f, height128 = 0.0f;  // 128 x the size (7-bit sub-texel weights)
    int mask_x = 0, mask_y = 0;               // size - 1
  };
  static constexpr int kPad = 16;
  std::shared_ptr<uint8_t> storage;  // all levels
  std::vector<Level> views;          // level 0 = full size
  int width = 0, height = 0;
  // From an 8-bit sRGB BGR image whose sides are powers of two; builds the pyramid.
  static Texture FromBgr(const cv::Mat& bgr);
  // Level `level` as an 8-bit BGR image (for tests and pictures).
  cv::Mat LevelImage(int level) const;
};

// The power of two nearest to n (in log scale), at least 8.
int NearestPowerOfTwo(int n);

// sRGB 8-bit -> linear [0, 1].
const float* SrgbToLinearTable();

// How a face of a box maps to texture coordinates. For a hit point with world coordinates
// (a, b) on the face (x faces: (z, y); y faces: (x, z); z faces: (x, y)):
// u = su * a + ou, v = sv * b + ov, in texture widths/heights (the texture wraps).
struct FaceMaterial {
  int texture = -1;
  float su = 1.0f, ou = 0.0f, sv = 1.0f, ov = 0.0f;
  float texel_m = 0.005f;  // size of one level-0 texel on the surface, for the mip level
};

// An axis-aligned box. Seen from outside (furniture, the test plane) or, when the camera
// is inside it, from inside (the room). Face index = 2 * axis + (1 if at hi, 0 if at lo).
struct StaticBox {
  Eigen::Vector3f lo = Eigen::Vector3f::Zero();
  Eigen::Vector3f hi = Eigen::Vector3f::Zero();
  std::array<FaceMaterial, 6> faces;
};

// A group of boxes (one piece of furniture) with a bounding sphere, for culling.
struct BoxGroup {
  int first = 0;  // indices into SceneLayout::boxes
  int count = 0;
};

// ---------------------------------------------------------------------------------------
// The figure. Bones have frames (rotation world_from_bone + origin at the joint); limb
// bones extend along their local -y from the joint, the trunk bones along +y; local z
// points to the figure's front and local x to its left.
enum Bone : int {
  kPelvis = 0,
  kSpine,  // lower back to the base of the neck
  kHead,   // from the base of the neck
  kUpperArmL,
  kForearmL,
  kUpperArmR,
  kForearmR,
  kThighL,
  kShinL,
  kFootL,
  kThighR,
  kShinR,
  kFootR,
  kBoneCount
};

struct BoneFrame {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // world_from_bone
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
};

enum class UvMapping : uint8_t {
  kCylindrical,  // u around the axis (front of the part at u = 0.5), v along it
  kSpherical,    // u longitude (front at 0.5), v colatitude from the top (0) to the bottom (1)
};

// One primitive of the figure: a capsule from a to b in the bone frame with an elliptic
// cross-section (radii.x to the bone's left, radii.z to its front; radii.y is the height
// of the end caps), or an ellipsoid with the given radii when a == b.
struct PartDef {
  int bone = kPelvis;
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  Eigen::Vector3d radii = Eigen::Vector3d::Constant(0.05);
  int texture = -1;
  UvMapping uv = UvMapping::kCylindrical;
  float u_repeat = 1.0f;  // texture repeats around the part
  float v_per_m = 1.0f;   // texture heights per metre along the axis
  float v_offset = 0.0f;
  float texel_m = 0.002f;  // size of one texel on the surface, for the mip level
};

struct FigureModel {
  double height_m = 1.75;
  double girth = 1.0;  // 1 = average build
  // Segment lengths (metres) and joint offsets, from the height and build.
  double pelvis_height = 0.0;   // hip joints above the floor, standing straight
  double hip_half_width = 0.0;  // hip joint to the body's midline
  double spine_length = 0.0;    // lower back to the base of the neck
  double shoulder_half_width = 0.0;
  double shoulder_drop = 0.0;  // shoulder joints below the base of the neck
  double upper_arm = 0.0, forearm = 0.0, hand = 0.0;
  double thigh = 0.0, shin = 0.0;
  double ankle_height = 0.0, foot_length = 0.0;
  double head_radius_y = 0.0, neck_length = 0.0;
  std::vector<PartDef> parts;
};

// Joint angles (radians) of one instant; index 0 = left, 1 = right.
struct FigureJoints {
  double spine_flex = 0.0;  // bending forward
  double spine_side = 0.0;  // bending to the figure's right (> 0)
  double spine_twist = 0.0;
  double head_flex = 0.0, head_turn = 0.0;
  std::array<double, 2> shoulder_flex{};    // arm forward
  std::array<double, 2> shoulder_abduct{};  // arm out to the side
  std::array<double, 2> shoulder_twist{};   // about the upper arm (external rotation)
  std::array<double, 2> elbow{};            // forearm bends forward / up
  std::array<double, 2> hip_flex{};         // thigh forward
  std::array<double, 2> hip_abduct{};
  std::array<double, 2> knee{};   // shin bends backward
  std::array<double, 2> ankle{};  // toes down
};

// Where the figure stands and what it does at one instant (before forward kinematics).
struct FigureState {
  Eigen::Vector2d ground = Eigen::Vector2d::Zero();  // pelvis over the floor: world (x, z)
  double yaw = 0.0;  // facing direction (sin yaw, 0, cos yaw) in world
  FigureJoints joints;
};

struct FigurePose {
  std::array<BoneFrame, kBoneCount> bones;
  Eigen::Vector3d root = Eigen::Vector3d::Zero();  // the pelvis (hip joints' midpoint)
  double yaw = 0.0;
};

// The rotation world_from_part of a part relative to its bone (its y axis along b - a; the
// identity for ellipsoids), as the ray caster and FigurePrimitivesAt use it (raycast.cc).
Eigen::Matrix3d PartFrame(const PartDef& p);

// Forward kinematics: bone frames for a state, with the pelvis lowered or raised so that
// the lower foot touches the floor.
FigurePose SolveFigurePose(const FigureModel& model, const FigureState& state);

// A random figure (height 1.55-1.95 m, build, proportions). textures[k] is the index of
// the texture of kind TextureKind::kShirt + k (shirt, chest, trousers, skin, head, shoes).
// texture_size is the side of the figure's textures (for the texel size on the body).
FigureModel RandomFigureModel(Rng* rng, const std::array<int, 6>& textures, bool short_sleeves,
                              int texture_size);

// Where the figure may walk: the floor region in front of the camera, away from walls and
// furniture.
struct WalkArea {
  Eigen::Vector2d camera = Eigen::Vector2d::Zero();    // camera over the floor (x, z)
  Eigen::Vector2d forward = Eigen::Vector2d::UnitY();  // camera's view direction on the floor
  double min_distance = 1.3, max_distance = 2.6;       // from the camera, horizontally
  double max_angle = 0.25;                             // radians off the view direction
  Eigen::Vector2d room_lo = Eigen::Vector2d::Zero(), room_hi = Eigen::Vector2d::Ones();
  std::vector<std::array<double, 4>> obstacles;  // furniture footprints: x0, z0, x1, z1
  double clearance = 0.45;                       // from furniture footprints and walls
  // Whether p is inside, with the limits relaxed by `slack` metres.
  bool Contains(const Eigen::Vector2d& p, double slack = 0.0) const;
  // Whether the straight walk from a to b stays inside (with a little slack).
  bool SegmentInside(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const;
  // A uniformly random point of the annular sector (not checked against obstacles).
  Eigen::Vector2d Sample(Rng* rng) const;
};

// The figure's motion: a turnaround in place at `home` for [0, turnaround_s], then walks
// between random waypoints with stops, waves and bends; the plan after the turnaround
// returns home and repeats with period period_s(), so it is valid for any t >= 0. Joint
// angles and the ground position are C1 in t.
class FigureMotion {
 public:
  FigureMotion() = default;
  // `stance` kClose draws its joint angles from `stance_rng` (which may then not be null),
  // so that the motion's own draws, and the default scenes, do not change.
  FigureMotion(const WalkArea& area, const Eigen::Vector2d& home, double home_yaw,
               double turnaround_s, const FigureModel& model, Rng* rng,
               SceneOptions::Stance stance = SceneOptions::Stance::kRelaxed,
               Rng* stance_rng = nullptr);
  FigureState StateAt(double t_s) const;
  double home_yaw() const { return home_yaw_; }
  double period_s() const { return period_s_; }

  enum class Kind : uint8_t { kTurn, kWalk, kIdle };
  enum class Gesture : uint8_t { kNone, kWaveLeft, kWaveRight, kBendForward, kBendSide, kLook };
  struct Segment {
    Kind kind = Kind::kIdle;
    Gesture gesture = Gesture::kNone;
    double t0 = 0.0, duration = 0.0;
    Eigen::Vector2d p0 = Eigen::Vector2d::Zero(), p1 = Eigen::Vector2d::Zero();
    double yaw0 = 0.0, yaw1 = 0.0;
    double speed = 0.0, accel = 0.0;  // walks: cruise speed and acceleration
    double phase0 = 0.0;              // gait phase at the start
    double gesture_sign = 1.0;        // bends and looks: direction
    double EndPhase(double cycle_length) const;
  };
  const std::vector<Segment>& segments() const { return segments_; }

 private:
  void AddTurn(double yaw_target);
  void AddWalk(const Eigen::Vector2d& to);
  void AddIdle(double duration, Gesture gesture, double sign);
  Segment Next(Kind kind) const;  // a segment starting where the last one ends
  // At a waypoint: walk on at once, pause, or turn towards the camera (facing_camera: the
  // yaw that faces it) and wave, bend or look around.
  void AddWaypointStop(double facing_camera, Rng* rng);

  // The stages of StateAt. Where the figure is and how it moves at time t (t >= 0).
  struct Locomotion {
    Eigen::Vector2d ground = Eigen::Vector2d::Zero();
    double yaw = 0.0;
    double amp = 0.0;       // the gait's amplitude: 0 standing, 1 walking at cruise speed
    double phase = 0.0;     // the gait's phase (radians)
    double arms_out = 0.0;  // 1 in the turnaround (arms held out), fading to 0 after it
    const Segment* segment = nullptr;  // the plan's segment; null in the turnaround
    double tau = 0.0;                  // seconds into the segment
  };
  Locomotion LocomotionAt(double t) const;
  // The joint angles of standing (the stance), the gait's on top of them, the slow idle
  // sway, and a gesture of an idle segment; each stage writes or adds to *joints.
  void SetStandingPose(double amp, double arms_out, FigureJoints* joints) const;
  static void AddGait(double amp, double phase, FigureJoints* joints);
  void AddSway(double t, FigureJoints* joints) const;
  static void AddGesture(const Segment& segment, double tau, FigureJoints* joints);

  Eigen::Vector2d home_ = Eigen::Vector2d::Zero();
  double home_yaw_ = 0.0;
  double turnaround_s_ = 0.0;
  double period_s_ = 1.0;  // of the plan after the turnaround
  double cruise_speed_ = 1.1, cycle_length_ = 1.3, arm_out_ = 0.3;
  // The close stance (SceneOptions::Stance::kClose): the legs' adduction and the arms'
  // abduction while standing (radians); close_ false for the relaxed stance.
  bool close_ = false;
  double close_hip_adduct_ = 0.0, close_shoulder_abduct_ = 0.0;
  std::array<double, 3> sway_freq_{{0.1, 0.1, 0.1}}, sway_phase_{{0.0, 0.0, 0.0}};
  // End of the turnaround (the state the plan starts from).
  Eigen::Vector2d start_p_ = Eigen::Vector2d::Zero();
  double start_yaw_ = 0.0, start_phase_ = 0.0;
  std::vector<Segment> segments_;  // after the turnaround, t0 relative to turnaround_s
};

// The chair-turn take (SceneOptions::chair_turn_arc_deg): the figure seated on a swivel
// chair, turning rigidly about the vertical axis through its hip joints (figure.cc).
struct ChairTurn {
  bool enabled = false;
  Eigen::Vector2d home = Eigen::Vector2d::Zero();  // the hip joints over the floor: (x, z)
  double facing_yaw = 0.0;                         // the yaw that faces the camera
  double arc = 0.0;                                // radians
  double t0 = 0.0, t1 = 1.0;                       // the turn's window, seconds
  FigureJoints joints;                             // the seated pose, constant
  double YawAt(double t_s) const;
  FigureState StateAt(double t_s) const;
};

// The seated pose: thighs forward (hips flexed about 90 degrees), shins down (knees about
// 90 degrees), feet flat, torso upright, forearms resting forward on the thighs; a little
// individual variation drawn from `rng`.
FigureJoints SeatedJoints(Rng* rng);

// Appends the chair's parts to the figure (a seat, a column and a round base, on the
// pelvis bone: they turn with it) under a figure posed with `joints`: the seat under the
// buttocks and thighs, the column on the turning axis down to the base just above the
// floor. `texture` is the chair's texture.
void AddChairParts(const FigureJoints& joints, int texture, int texture_size, FigureModel* model);

// ---------------------------------------------------------------------------------------
// Texture recipes: the layout lists what each texture is; textures.cc draws them.
enum class TextureKind : uint8_t {
  kWalls,    // two wall strips (rows [0, h/2) and [h/2, h)): a = length of the first wall,
             // b = length of the second, c = the room height (metres)
  kFloor,    // a = texel size (m)
  kCeiling,  // a = texel size (m)
  kWood,
  kMetal,
  kBooks,         // a = texel size (m) along the shelf; the texture is one shelf high
  kScreen,        // a monitor's screen content
  kCabinetFront,  // a = width, b = height of the front (m): doors, drawers, handles
  kPlane,         // the test plane: posters and noise
  kShirt,
  kChest,  // the shirt with a print on the front (u = 0.5)
  kTrousers,
  kSkin,
  kHead,  // spherical mapping: face at the front, hair
  kShoes,
};

// The look of the figure's clothes and body (colours are 8-bit sRGB BGR).
struct FigureStyle {
  cv::Scalar shirt, shirt2, trousers, trousers2, skin, hair, shoes, print;
  int shirt_pattern = 0;     // 0 plain, 1 horizontal stripes, 2 vertical stripes, 3 checks, 4 dots
  int trousers_pattern = 0;  // 0 plain cloth, 1 denim, 2 checks
  int hair_style = 0;        // 0 short, 1 long, 2 bald-ish
  bool short_sleeves = false;
};

struct TextureSpec {
  TextureKind kind = TextureKind::kPlane;
  int size = 256;  // side (texels)
  uint64_t seed = 0;
  double a = 0.0, b = 0.0, c = 0.0;
  cv::Scalar color, color2;  // walls: the paint of each strip; others: a base colour
  FigureStyle style;
};

// Draws one texture (deterministic for the spec).
Texture BuildTexture(const TextureSpec& spec);
// A random style for a figure.
FigureStyle RandomFigureStyle(Rng* rng);

// ---------------------------------------------------------------------------------------
// Everything that defines a scene except the texture images: cheap to build, so tests can
// inspect it.
struct SceneLayout {
  bool has_room = false;
  Eigen::Vector3d room_size = Eigen::Vector3d::Zero();  // the room is [0, size]
  std::vector<StaticBox> boxes;                         // boxes[0] is the room (or the test plane)
  std::vector<BoxGroup> groups;                         // furniture, for culling: boxes[1..]
  std::vector<TextureSpec> textures;
  Eigen::Vector3d light = Eigen::Vector3d::Zero();
  double ambient = 0.3;
  double light_range_m = 3.0;  // the direct light falls as 1 / distance beyond this
  Rigid3d world_from_camera;   // the suggested camera
  bool has_figure = false;
  FigureModel figure;
  FigureMotion motion;
  ChairTurn chair_turn;  // when enabled, the figure's motion instead of `motion`

  FigurePose FigurePoseAt(double t_s) const;
};

// The layout of Scene::Random(seed, options).
SceneLayout RandomLayout(uint64_t seed, const SceneOptions& options);
// The layout of Scene::Plane(distance, seed).
SceneLayout PlaneLayout(double distance_m, uint64_t seed);

}  // namespace scene_internal

// ---------------------------------------------------------------------------------------
struct Scene::Impl {
  scene_internal::SceneLayout layout;
  std::vector<scene_internal::Texture> textures;

  void Render(double t_s, const PinholeCamera& camera, const Rigid3d& world_from_camera,
              RenderBuffers* out, unsigned outputs) const;
};

}  // namespace pairdepth
