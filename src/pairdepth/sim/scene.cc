// Scene construction (the random room with furniture, camera, light and figure; the test
// plane) and the public Scene API. Rendering is in raycast.cc, textures in textures.cc,
// the figure in figure.cc.

#include "pairdepth/sim/scene.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "pairdepth/sim/scene_internal.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {

void SceneOptions::Check() const {
  THROW_CHECK_MSG(room_size_m.allFinite(), "room_size_m must be finite");
  THROW_CHECK_MSG(room_size_m.x() >= 3.5 && room_size_m.x() <= 30.0,
                  "room width (room_size_m.x) must be in [3.5, 30] m, got " << room_size_m.x());
  THROW_CHECK_MSG(room_size_m.y() >= 2.3 && room_size_m.y() <= 10.0,
                  "room height (room_size_m.y) must be in [2.3, 10] m, got " << room_size_m.y());
  THROW_CHECK_MSG(room_size_m.z() >= 4.5 && room_size_m.z() <= 30.0,
                  "room depth (room_size_m.z) must be in [4.5, 30] m, got " << room_size_m.z());
  THROW_CHECK_MSG(furniture_count >= 0 && furniture_count <= 16,
                  "furniture_count must be in [0, 16], got " << furniture_count);
  THROW_CHECK_MSG(std::isfinite(turnaround_s) && turnaround_s >= 0.0 && turnaround_s <= 600.0,
                  "turnaround_s must be in [0, 600] s, got " << turnaround_s);
  THROW_CHECK_MSG(texture_size >= 64 && texture_size <= 4096,
                  "texture_size must be in [64, 4096], got " << texture_size);
  THROW_CHECK_MSG(back_wall_m == 0.0 || (back_wall_m >= 3.0 && back_wall_m <= 10.0),
                  "back_wall_m must be 0 (the room's depth) or in [3, 10] m, got " << back_wall_m);
  THROW_CHECK_MSG(
      chair_turn_arc_deg == 0.0 || (chair_turn_arc_deg >= 10.0 && chair_turn_arc_deg <= 360.0),
      "chair_turn_arc_deg must be 0 (no chair turn) or in [10, 360], got " << chair_turn_arc_deg);
  THROW_CHECK_MSG(
      std::isfinite(turn_start_s) && std::isfinite(turn_end_s) && turn_end_s > turn_start_s,
      "the chair turn's window must have turn_end_s > turn_start_s, got [" << turn_start_s << ", "
                                                                           << turn_end_s << "]");
}

Eigen::Vector3d FigurePrimitive::ToCanonical(const Eigen::Vector3d& world) const {
  return radii.cwiseInverse().asDiagonal() * (rotation.transpose() * (world - a));
}

Eigen::Vector3d FigurePrimitive::FromCanonical(const Eigen::Vector3d& canonical) const {
  return a + rotation * radii.asDiagonal() * canonical;
}

double FigurePrimitive::CanonicalDepth(const Eigen::Vector3d& world) const {
  const Eigen::Vector3d c = ToCanonical(world);
  const double y = std::clamp(c.y(), 0.0, h);
  return (c - Eigen::Vector3d(0.0, y, 0.0)).norm() - 1.0;
}

namespace scene_internal {
namespace {

constexpr double kPi = M_PI;

// Stream numbers for Rng::Fork, one per part of the scene.
enum Stream : uint64_t {
  kStreamRoom = 1,
  kStreamCamera,
  kStreamFigure,
  kStreamMotion,
  kStreamFurniture,
  kStreamTextures,
  kStreamLight,
  kStreamScenario,   // the options beyond the defaults (back wall, chair, stance): drawn
                     // from their own stream, so the default scenes stay as they were
  kStreamChairTurn,  // the chair-turn take: the seated pose, the chair, the camera
};

// Random draws: where one expression used to make several draws from a stream (the
// arguments of a constructor or a call), they are now separate statements in the order
// GCC evaluated them (arguments right to left), so the scenes did not change and no longer
// depend on the compiler's order of evaluation.

// A wall's paint: an accent colour, or a light, nearly white one (70%) or a light pastel.
cv::Scalar PaintColor(Rng* rng, bool accent) {
  if (accent) return RandomHsv(rng, 0, 360, 0.3, 0.6, 0.4, 0.75);
  if (rng->Bernoulli(0.7)) return RandomHsv(rng, 0, 360, 0.02, 0.12, 0.82, 0.95);
  return RandomHsv(rng, 0, 360, 0.12, 0.3, 0.7, 0.9);
}

int AddSpec(SceneLayout* layout, TextureKind kind, int size, Rng* rng, double a = 0, double b = 0,
            double c = 0) {
  TextureSpec spec;
  spec.kind = kind;
  spec.size = size;
  spec.seed = rng->Next();
  spec.a = a;
  spec.b = b;
  spec.c = c;
  layout->textures.push_back(spec);
  return static_cast<int>(layout->textures.size()) - 1;
}

// Texture repeating every extent_m along the face's two coordinates (v flipped so that
// images are upright on walls).
FaceMaterial Metric(int texture, double extent_m, int size, double ou = 0.0, double ov = 0.0) {
  FaceMaterial m;
  m.texture = texture;
  m.su = static_cast<float>(1.0 / extent_m);
  m.ou = static_cast<float>(ou);
  m.sv = static_cast<float>(-1.0 / extent_m);
  m.ov = static_cast<float>(ov);
  m.texel_m = static_cast<float>(extent_m / size);
  return m;
}

// Texture fitted exactly to a face: horizontal face coordinate [a0, a1] to u in [0, 1]
// (reversed when flip_u), height [y0, y1] to v in [1, 0] (image rows from the top).
FaceMaterial Fitted(int texture, double a0, double a1, bool flip_u, double y0, double y1,
                    int size) {
  FaceMaterial m;
  m.texture = texture;
  const double w = a1 - a0, h = y1 - y0;
  m.su = static_cast<float>((flip_u ? -1.0 : 1.0) / w);
  m.ou = static_cast<float>(flip_u ? a1 / w : -a0 / w);
  m.sv = static_cast<float>(-1.0 / h);
  m.ov = static_cast<float>(y1 / h);
  m.texel_m = static_cast<float>(std::max(w, h) / size);
  return m;
}

// Furniture is built in wall coordinates: `a` along the wall, `c` out of the wall into the
// room, y up.
enum class Wall { kFar, kLeft, kRight };  // z = max, x = 0, x = max

struct WallFrame {
  Wall wall;
  Eigen::Vector3d room;
  // World box of a wall-coordinate box [a0, a1] x [y0, y1] x [c0, c1].
  void ToWorld(double a0, double a1, double y0, double y1, double c0, double c1,
               Eigen::Vector3f* lo, Eigen::Vector3f* hi) const {
    Eigen::Vector3d l(a0, y0, room.z() - c1), h(a1, y1, room.z() - c0);  // the far wall
    switch (wall) {
      case Wall::kFar:
        break;
      case Wall::kLeft:
        l = Eigen::Vector3d(c0, y0, a0);
        h = Eigen::Vector3d(c1, y1, a1);
        break;
      case Wall::kRight:
        l = Eigen::Vector3d(room.x() - c1, y0, a0);
        h = Eigen::Vector3d(room.x() - c0, y1, a1);
        break;
    }
    *lo = l.cast<float>();
    *hi = h.cast<float>();
  }
  // The face pointing into the room.
  int FrontFace() const {
    switch (wall) {
      case Wall::kFar:
        return 4;  // lo z
      case Wall::kLeft:
        return 1;  // hi x
      case Wall::kRight:
        return 0;  // lo x
    }
    return 4;
  }
  // Texture fitted to the front face of a box spanning [a0, a1] x [y0, y1], upright and
  // not mirrored for a viewer in the room.
  FaceMaterial FrontFitted(int texture, double a0, double a1, double y0, double y1,
                           int size) const {
    switch (wall) {
      case Wall::kFar:
        return Fitted(texture, a0, a1, true, y0, y1, size);  // right = -x
      case Wall::kLeft:
        return Fitted(texture, a0, a1, true, y0, y1, size);  // right = -z
      case Wall::kRight:
        return Fitted(texture, a0, a1, false, y0, y1, size);
    }
    return Fitted(texture, a0, a1, false, y0, y1, size);
  }
};

struct FurnitureTextures {
  int wood = -1, metal = -1, plastic = -1, books = -1, screen = -1;
  double wood_extent = 1.2, books_extent = 1.0;
  int size = 256;
};

// A footprint on the floor: x0, z0, x1, z1 (world metres).
using Footprint = std::array<double, 4>;

void AddBox(SceneLayout* layout, const WallFrame& wf, double a0, double a1, double y0, double y1,
            double c0, double c1, const FaceMaterial& all, const FaceMaterial* front) {
  StaticBox b;
  wf.ToWorld(a0, a1, y0, y1, c0, c1, &b.lo, &b.hi);
  b.faces.fill(all);
  if (front != nullptr) b.faces[wf.FrontFace()] = *front;
  layout->boxes.push_back(b);
}

// Wood with a random offset of its grain: the v offset is drawn first, then the u offset
// (see "Random draws" above).
FaceMaterial RandomWood(const FurnitureTextures& ft, Rng* rng) {
  const double ov = rng->Uniform();
  const double ou = rng->Uniform();
  return Metric(ft.wood, ft.wood_extent, ft.size, ou, ov);
}

// A desk of wall coordinates [a0, a0 + width] x [0, height] x [0, depth] on four legs,
// maybe with a monitor and a stack of books or a box on it.
void AddDesk(const WallFrame& wf, double a0, double width, double depth, double height,
             const FurnitureTextures& ft, const FaceMaterial& wood, Rng* rng, SceneLayout* layout) {
  const double a1 = a0 + width;
  const FaceMaterial metal = Metric(ft.metal, 0.5, ft.size / 2);
  const FaceMaterial plastic = Metric(ft.plastic, 0.5, ft.size / 2);
  const double top = height, thick = 0.03, leg = 0.045;
  AddBox(layout, wf, a0, a1, top - thick, top, 0.0, depth, wood, nullptr);
  for (int i = 0; i < 2; ++i) {
    for (int k = 0; k < 2; ++k) {
      const double la = i == 0 ? a0 + 0.03 : a1 - 0.03 - leg;
      const double lc = k == 0 ? 0.03 : depth - 0.03 - leg;
      AddBox(layout, wf, la, la + leg, 0.0, top - thick, lc, lc + leg, metal, nullptr);
    }
  }
  if (rng->Bernoulli(0.75)) {  // a monitor: screen, stand and foot
    const double sw = rng->Uniform(0.48, 0.6), sh = sw * rng->Uniform(0.56, 0.64);
    const double ca = a0 + width * rng->Uniform(0.35, 0.65);
    const double cc = rng->Uniform(0.12, 0.22);
    const double bottom = top + rng->Uniform(0.08, 0.14);
    const FaceMaterial screen =
        wf.FrontFitted(ft.screen, ca - sw / 2, ca + sw / 2, bottom, bottom + sh, ft.size);
    AddBox(layout, wf, ca - sw / 2, ca + sw / 2, bottom, bottom + sh, cc, cc + 0.025, plastic,
           &screen);
    AddBox(layout, wf, ca - 0.025, ca + 0.025, top, bottom + 0.05, cc - 0.03, cc, plastic, nullptr);
    AddBox(layout, wf, ca - 0.11, ca + 0.11, top, top + 0.012, cc - 0.1, cc + 0.06, plastic,
           nullptr);
  }
  if (rng->Bernoulli(0.6)) {  // a stack of books or a box
    const double bw = rng->Uniform(0.15, 0.3), bd = rng->Uniform(0.2, 0.3);
    const double ba = rng->Bernoulli(0.5) ? a0 + 0.05 : a1 - 0.05 - bw;
    const double bh = rng->Uniform(0.05, 0.2);
    const FaceMaterial books = Metric(ft.books, ft.books_extent * 0.3, ft.size, rng->Uniform());
    AddBox(layout, wf, ba, ba + bw, top, top + bh, 0.05, 0.05 + bd, books, nullptr);
  }
}

// A cabinet of wall coordinates [a0, a0 + width] x [0, height] x [0, depth]: one box
// with a front of doors or drawers (a texture of its own) and wooden or metal sides.
void AddCabinet(const WallFrame& wf, double a0, double width, double depth, double height,
                const FurnitureTextures& ft, Rng* rng, SceneLayout* layout) {
  const double a1 = a0 + width;
  TextureSpec spec;
  spec.kind = TextureKind::kCabinetFront;
  spec.size = ft.size;
  spec.seed = rng->Next();
  spec.a = width;
  spec.b = height;
  const double v = rng->Uniform(0.4, 0.95);
  if (rng->Bernoulli(0.5)) {
    spec.color = cv::Scalar::all(255 * v);
  } else {
    const double green = rng->Uniform(0.75, 0.95);  // green, then blue: see "Random draws"
    const double blue = rng->Uniform(0.6, 0.9);
    spec.color = cv::Scalar(255 * v * blue, 255 * v * green, 255 * v);
  }
  layout->textures.push_back(spec);
  const int tex = static_cast<int>(layout->textures.size()) - 1;
  const FaceMaterial front = wf.FrontFitted(tex, a0, a1, 0.0, height, ft.size);
  FaceMaterial sides = Metric(ft.metal, 0.5, ft.size / 2);
  sides.texture = rng->Bernoulli(0.5) ? ft.wood : ft.metal;
  AddBox(layout, wf, a0, a1, 0.0, height, 0.0, depth, sides, &front);
}

// A bookshelf of wall coordinates [a0, a0 + width] x [0, height] x [0, depth]: sides, top,
// bottom, back, shelves and rows of books.
void AddBookshelf(const WallFrame& wf, double a0, double width, double depth, double height,
                  const FurnitureTextures& ft, const FaceMaterial& wood, Rng* rng,
                  SceneLayout* layout) {
  const double a1 = a0 + width;
  const FaceMaterial plastic = Metric(ft.plastic, 0.5, ft.size / 2);
  const double board = 0.02;
  const double back = 0.012;
  AddBox(layout, wf, a0, a0 + board, 0.0, height, 0.0, depth, wood, nullptr);
  AddBox(layout, wf, a1 - board, a1, 0.0, height, 0.0, depth, wood, nullptr);
  AddBox(layout, wf, a0 + board, a1 - board, height - board, height, 0.0, depth, wood, nullptr);
  AddBox(layout, wf, a0 + board, a1 - board, 0.0, 0.08, 0.0, depth, wood, nullptr);
  AddBox(layout, wf, a0 + board, a1 - board, 0.08, height - board, 0.0, back, wood, nullptr);
  const int levels = std::max(3, static_cast<int>((height - 0.1) / rng->Uniform(0.3, 0.4)));
  const double pitch = (height - 0.08 - board) / levels;
  for (int l = 0; l < levels; ++l) {
    const double y0 = 0.08 + l * pitch;
    if (l > 0)
      AddBox(layout, wf, a0 + board, a1 - board, y0 - board, y0, back, depth, wood, nullptr);
    if (rng->Bernoulli(0.85)) {
      // Books fill part of the shelf, set back a little from its edge.
      const double fill = rng->Uniform(0.55, 1.0);
      const double ba0 = a0 + board + (a1 - a0 - 2 * board) * rng->Uniform(0.0, 1.0 - fill);
      const double ba1 = ba0 + (a1 - a0 - 2 * board) * fill;
      const double bh = pitch - board - rng->Uniform(0.005, 0.04);
      FaceMaterial books = wf.FrontFitted(ft.books, ba0, ba1, y0, y0 + bh, ft.size);
      // Metric along the shelf: books keep their widths whatever the fill.
      const double scale = (ba1 - ba0) / ft.books_extent;
      books.su *= static_cast<float>(scale);
      books.ou = static_cast<float>(books.ou * scale + rng->Uniform());
      books.texel_m = static_cast<float>(ft.books_extent / ft.size);
      const double bd = depth - back - rng->Uniform(0.02, 0.06);
      AddBox(layout, wf, ba0, ba1, y0, y0 + bh, back, back + bd, plastic, &books);
    }
  }
}

// One piece of furniture against a wall (type 0 desk, 1 cabinet, 2 bookshelf), one box
// group. Returns its footprint.
Footprint AddFurniture(SceneLayout* layout, const WallFrame& wf, int type, double a0, double width,
                       double depth, double height, const FurnitureTextures& ft, Rng* rng) {
  const int first = static_cast<int>(layout->boxes.size());
  const FaceMaterial wood = RandomWood(ft, rng);  // drawn for every type
  switch (type) {
    case 0:
      AddDesk(wf, a0, width, depth, height, ft, wood, rng, layout);
      break;
    case 1:
      AddCabinet(wf, a0, width, depth, height, ft, rng, layout);
      break;
    default:
      AddBookshelf(wf, a0, width, depth, height, ft, wood, rng, layout);
      break;
  }
  BoxGroup g;
  g.first = first;
  g.count = static_cast<int>(layout->boxes.size()) - first;
  layout->groups.push_back(g);
  Eigen::Vector3f lo, hi;
  wf.ToWorld(a0, a0 + width, 0, 1, 0, depth, &lo, &hi);
  return {lo.x(), lo.z(), hi.x(), hi.z()};
}

// An office chair facing the camera (world -z), its seat centred over (x, z): four legs,
// a seat, and a back of two uprights, a top and a bottom rail and vertical slats with
// gaps of 1.2-3 cm between them, 6-10 cm above the seat. Returns its footprint.
Footprint AddChair(SceneLayout* layout, double x, double z, const FurnitureTextures& ft, Rng* rng) {
  const int first = static_cast<int>(layout->boxes.size());
  const double w = rng->Uniform(0.42, 0.5), d = rng->Uniform(0.4, 0.46);
  const double seat = rng->Uniform(0.44, 0.48), seat_thick = 0.04, leg = 0.03;
  const double back_low = seat + rng->Uniform(0.1, 0.14), back_top = seat + rng->Uniform(0.42, 0.5);
  const double back_thick = 0.025, upright = 0.035, rail = 0.05;
  const FaceMaterial wood = RandomWood(ft, rng);
  const FaceMaterial metal = Metric(ft.metal, 0.5, ft.size / 2);
  auto box = [&](double x0, double x1, double y0, double y1, double z0, double z1,
                 const FaceMaterial& m) {
    StaticBox b;
    b.lo = Eigen::Vector3f(static_cast<float>(x0), static_cast<float>(y0), static_cast<float>(z0));
    b.hi = Eigen::Vector3f(static_cast<float>(x1), static_cast<float>(y1), static_cast<float>(z1));
    b.faces.fill(m);
    layout->boxes.push_back(b);
  };
  const double x0 = x - w / 2, x1 = x + w / 2, z0 = z - d / 2, z1 = z + d / 2;
  for (const double lx : {x0 + 0.02, x1 - 0.02 - leg}) {
    for (const double lz : {z0 + 0.02, z1 - 0.02 - leg}) {
      box(lx, lx + leg, 0.0, seat - seat_thick, lz, lz + leg, metal);
    }
  }
  box(x0, x1, seat - seat_thick, seat, z0, z1, wood);
  // The back, at the seat's far edge: uprights from the seat up, the rails between them.
  const double bz0 = z1 - back_thick;
  box(x0, x0 + upright, seat, back_top, bz0, z1, wood);
  box(x1 - upright, x1, seat, back_top, bz0, z1, wood);
  box(x0 + upright, x1 - upright, back_top - rail, back_top, bz0, z1, wood);
  box(x0 + upright, x1 - upright, back_low, back_low + rail, bz0, z1, wood);
  const double inner = w - 2 * upright;
  const double slat = rng->Uniform(0.025, 0.045);
  const double gap_wanted = rng->Uniform(0.012, 0.03);
  const int slats = std::max(1, static_cast<int>((inner - gap_wanted) / (slat + gap_wanted)));
  const double gap = (inner - slats * slat) / (slats + 1);
  for (int i = 0; i < slats; ++i) {
    const double sx = x0 + upright + gap + i * (slat + gap);
    box(sx, sx + slat, back_low + rail, back_top - rail, bz0 + 0.004, z1 - 0.004, wood);
  }
  BoxGroup g;
  g.first = first;
  g.count = static_cast<int>(layout->boxes.size()) - first;
  layout->groups.push_back(g);
  return {x0, z0, x1, z1};
}

// ---------------------------------------------------------------------------------------
// The stages of RandomLayout, in the order it runs them. Each part of the scene draws from
// its own stream (Stream above); where two stages share a stream, their order is the
// order of its draws.

// The random streams of one scene.
struct SceneRngs {
  explicit SceneRngs(uint64_t seed)
      : root(seed * 0x9E3779B97F4A7C15ull + 0x5CE9E),
        room(root.Fork(kStreamRoom)),
        camera(root.Fork(kStreamCamera)),
        figure(root.Fork(kStreamFigure)),
        motion(root.Fork(kStreamMotion)),
        furniture(root.Fork(kStreamFurniture)),
        textures(root.Fork(kStreamTextures)),
        light(root.Fork(kStreamLight)),
        scenario(root.Fork(kStreamScenario)) {}
  const Rng root;
  Rng room, camera, figure, motion, furniture, textures, light, scenario;
};

// The room's size (W, H, D: the room is [0, size]) and the camera's place over the floor,
// near the z = 0 wall. The camera's place is drawn here, first from its stream as always,
// because a given back wall (options.back_wall_m) sets the room's depth from it.
void PlanRoom(const SceneOptions& options, Rng* room_rng, Rng* cam_rng, Rng* scenario_rng,
              Eigen::Vector3d* room_size, Eigen::Vector2d* camera_xz) {
  const double W = options.room_size_m.x() * room_rng->Uniform(0.85, 1.15);
  const double H = options.room_size_m.y() * room_rng->Uniform(0.85, 1.15);
  double D = options.room_size_m.z() * room_rng->Uniform(0.85, 1.15);
  const double cam_x = W / 2 + cam_rng->Uniform(-0.1, 0.1) * W;
  const double cam_z = cam_rng->Uniform(0.35, 0.6);
  if (options.back_wall_m > 0.0) {
    D = cam_z + options.back_wall_m * scenario_rng->Uniform(0.95, 1.05);
  }
  *room_size = Eigen::Vector3d(W, H, D);
  *camera_xz = Eigen::Vector2d(cam_x, cam_z);
}

// The room's textures (floor, ceiling, and the walls: two textures of two strips each, one
// wall sometimes in an accent colour) and its box, layout->boxes[0]. S: the texture side.
void AddRoom(const Eigen::Vector3d& room_size, int S, Rng* room_rng, Rng* tex_rng,
             SceneLayout* layout) {
  const double W = room_size.x(), H = room_size.y(), D = room_size.z();
  const double floor_texel = 6.0 / S;
  const int floor_tex = AddSpec(layout, TextureKind::kFloor, S, tex_rng, floor_texel);
  const int ceiling_tex = AddSpec(layout, TextureKind::kCeiling, S, tex_rng, floor_texel);
  const int accent = room_rng->Bernoulli(0.35) ? room_rng->UniformInt(0, 3) : -1;  // wall index
  const cv::Scalar paint = PaintColor(room_rng, false);
  std::array<cv::Scalar, 4> paints;
  for (int i = 0; i < 4; ++i) paints[i] = i == accent ? PaintColor(room_rng, true) : paint;
  const int walls_x = AddSpec(layout, TextureKind::kWalls, S, tex_rng, D, D, H);
  layout->textures[walls_x].color = paints[0];
  layout->textures[walls_x].color2 = paints[1];
  const int walls_z = AddSpec(layout, TextureKind::kWalls, S, tex_rng, W, W, H);
  layout->textures[walls_z].color = paints[2];
  layout->textures[walls_z].color2 = paints[3];

  StaticBox room;
  room.lo = Eigen::Vector3f::Zero();
  room.hi = Eigen::Vector3d(W, H, D).cast<float>();
  auto wall = [&](int tex, double length, bool flip, float v0) {
    FaceMaterial m;
    m.texture = tex;
    m.su = static_cast<float>((flip ? -1.0 : 1.0) / length);
    m.ou = flip ? 1.0f : 0.0f;
    m.sv = static_cast<float>(-0.5 / H);
    m.ov = v0 + 0.5f;
    m.texel_m = static_cast<float>(std::max(length / S, H / (S / 2)));
    return m;
  };
  room.faces[0] = wall(walls_x, D, true, 0.0f);   // x = 0, seen looking -x: right = -z
  room.faces[1] = wall(walls_x, D, false, 0.5f);  // x = W: right = +z
  room.faces[2] = Metric(floor_tex, floor_texel * S, S);
  room.faces[3] = Metric(ceiling_tex, floor_texel * S, S);
  room.faces[4] = wall(walls_z, W, false, 0.0f);  // z = 0: right = +x
  room.faces[5] = wall(walls_z, W, true, 0.5f);   // z = D: right = -x
  layout->boxes.push_back(room);
}

// The figure: its look, its six textures of side S2 (the sleeves and the chest share their
// pattern) and its body (layout->figure).
void AddFigure(int S2, Rng* fig_rng, Rng* tex_rng, SceneLayout* layout) {
  const FigureStyle style = RandomFigureStyle(fig_rng);
  std::array<int, 6> fig_tex{};
  const uint64_t shirt_seed = tex_rng->Next();
  const TextureKind kinds[6] = {TextureKind::kShirt, TextureKind::kChest, TextureKind::kTrousers,
                                TextureKind::kSkin,  TextureKind::kHead,  TextureKind::kShoes};
  for (int k = 0; k < 6; ++k) {
    fig_tex[k] = AddSpec(layout, kinds[k], S2, tex_rng);
    layout->textures[fig_tex[k]].style = style;
  }
  layout->textures[fig_tex[0]].seed = shirt_seed;
  layout->textures[fig_tex[1]].seed = shirt_seed;
  layout->has_figure = true;
  layout->figure = RandomFigureModel(fig_rng, fig_tex, style.short_sleeves, S2);
}

// The camera's downward pitch (radians) that centres a standing figure of height fig_h,
// the tips of its shoes `toe` m nearer than its pelvis, d m in front of a camera cam_h m
// high; clamped to 2-10 degrees.
double CentringPitch(double d, double cam_h, double fig_h, double toe) {
  const double centred = 0.5 * (std::atan2(cam_h, d - toe) - std::atan2(fig_h - cam_h, d));
  return std::clamp(centred, 2.0 * kPi / 180.0, 10.0 * kPi / 180.0);
}

// Whether that figure, tips of the shoes to the top of the head, fits in the view of a
// typical LQ camera (vertical field of view 2 atan(240 / 590), about 44 degrees, less 3%)
// pitched by CentringPitch.
bool FigureFitsInView(double d, double cam_h, double fig_h, double toe) {
  const double half_fov = 0.97 * std::atan(240.0 / 590.0);
  const double p = CentringPitch(d, cam_h, fig_h, toe);
  return std::atan2(fig_h - cam_h, d) + p <= half_fov && std::atan2(cam_h, d - toe) - p <= half_fov;
}

// A camera at `position` whose optical axis points along `forward` on the floor, pitched
// down by `pitch` radians, with no roll.
Rigid3d LevelCamera(const Eigen::Vector2d& forward, double pitch, const Eigen::Vector3d& position) {
  const Eigen::Vector3d z(forward.x() * std::cos(pitch), -std::sin(pitch),
                          forward.y() * std::cos(pitch));
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitY()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  return Rigid3d(Eigen::Quaterniond(r), position);
}

// Where the camera looks and where the figure stands.
struct CameraPlacement {
  Eigen::Vector2d camera_xz = Eigen::Vector2d::Zero();  // the camera over the floor
  Eigen::Vector2d forward = Eigen::Vector2d::UnitY();   // its view direction on the floor
  Eigen::Vector2d home = Eigen::Vector2d::Zero();       // the figure's home
};

// The camera at camera_xz, 1.0-1.4 m high, looking into the room towards a point around the
// middle of its width and 50-60% of its depth. The figure's home is 2.3-2.5 m in front of
// it, or farther if the whole standing figure would not fit in the view (FigureFitsInView);
// the camera is pitched down to centre it. Writes layout->world_from_camera.
CameraPlacement PlaceCamera(const Eigen::Vector3d& room_size, const Eigen::Vector2d& camera_xz,
                            Rng* cam_rng, SceneLayout* layout) {
  const double W = room_size.x(), D = room_size.z();
  const double cam_h = 1.2 + cam_rng->Uniform(-0.2, 0.2);
  // The target's z, then its x: see "Random draws" above.
  const double target_z = D * cam_rng->Uniform(0.5, 0.6);
  const double target_x = W / 2 + cam_rng->Uniform(-0.25, 0.25);
  CameraPlacement placement;
  placement.camera_xz = camera_xz;
  placement.forward = (Eigen::Vector2d(target_x, target_z) - camera_xz).normalized();
  const Eigen::Vector2d& fwd = placement.forward;
  const double max_distance = std::max(1.5, (D - 1.3 - camera_xz.y()) / fwd.y());
  const double fig_h = layout->figure.height_m;
  const double toe = 0.75 * layout->figure.foot_length;
  double home_distance = std::min(cam_rng->Uniform(2.3, 2.5), max_distance);
  while (!FigureFitsInView(home_distance, cam_h, fig_h, toe) &&
         home_distance + 0.02 <= max_distance) {
    home_distance += 0.02;
  }
  placement.home = camera_xz + fwd * home_distance;
  const double pitch =
      CentringPitch(home_distance, cam_h, fig_h, toe) + cam_rng->Uniform(-0.005, 0.005);
  layout->world_from_camera =
      LevelCamera(fwd, pitch, Eigen::Vector3d(camera_xz.x(), cam_h, camera_xz.y()));
  return placement;
}

// The chair-turn take (SceneOptions::chair_turn_arc_deg): the figure seated on a swivel
// chair (its parts appended to the figure), the camera at camera_xz 1.0-1.25 m high
// looking into the room as PlaceCamera does, the figure's home (its hip joints) 1.35-1.55 m
// in front of it, and the camera pitched down to centre the seated figure from the seat
// to the top of the head (0-20 degrees). All draws from `turn_rng`. Writes
// layout->world_from_camera and layout->chair_turn.
CameraPlacement PlaceChairTurn(const SceneOptions& options, const Eigen::Vector2d& camera_xz,
                               int S2, Rng* turn_rng, SceneLayout* layout) {
  FigureModel& figure = layout->figure;
  ChairTurn& turn = layout->chair_turn;
  turn.enabled = true;
  turn.arc = options.chair_turn_arc_deg * kPi / 180.0;
  turn.t0 = options.turn_start_s;
  turn.t1 = options.turn_end_s;
  turn.joints = SeatedJoints(turn_rng);
  TextureSpec chair_texture;
  chair_texture.kind = TextureKind::kMetal;
  chair_texture.size = S2;
  chair_texture.seed = turn_rng->Next();
  chair_texture.color = cv::Scalar::all(turn_rng->Uniform(60, 110));
  layout->textures.push_back(chair_texture);
  AddChairParts(turn.joints, static_cast<int>(layout->textures.size()) - 1, S2, &figure);

  const double W = layout->room_size.x(), D = layout->room_size.z();
  const double cam_h = turn_rng->Uniform(1.0, 1.25);
  const double target_z = D * turn_rng->Uniform(0.5, 0.6);
  const double target_x = W / 2 + turn_rng->Uniform(-0.25, 0.25);
  CameraPlacement placement;
  placement.camera_xz = camera_xz;
  placement.forward = (Eigen::Vector2d(target_x, target_z) - camera_xz).normalized();
  const double distance = turn_rng->Uniform(1.35, 1.55);
  placement.home = camera_xz + placement.forward * distance;
  turn.home = placement.home;
  const Eigen::Vector2d to_camera = camera_xz - placement.home;
  turn.facing_yaw = std::atan2(to_camera.x(), to_camera.y());

  // The seated figure's extent: the seat's top (the lowest point of the pelvis) to the top
  // of the head, from the pose at the middle of the turn.
  const FigurePose pose = SolveFigurePose(figure, turn.StateAt(0.5 * (turn.t0 + turn.t1)));
  const double seat_y = pose.root.y() - 0.1 * figure.height_m / 1.75;
  const double top_y = pose.root.y() + figure.height_m - figure.pelvis_height;
  const double pitch =
      std::clamp(0.5 * (std::atan2(cam_h - seat_y, distance) - std::atan2(top_y - cam_h, distance)),
                 0.0, 20.0 * kPi / 180.0) +
      turn_rng->Uniform(-0.005, 0.005);
  layout->world_from_camera =
      LevelCamera(placement.forward, pitch, Eigen::Vector3d(camera_xz.x(), cam_h, camera_xz.y()));
  return placement;
}

// The furniture's shared textures: wood, metal, plastic, books and a screen; side S2 (the
// metal's S / 4, at least 64).
FurnitureTextures AddFurnitureTextures(int S, int S2, Rng* furn_rng, Rng* tex_rng,
                                       SceneLayout* layout) {
  FurnitureTextures ft;
  ft.size = S2;
  TextureSpec wood;
  wood.kind = TextureKind::kWood;
  wood.size = S2;
  wood.seed = tex_rng->Next();
  const double wood_r = furn_rng->Uniform(130, 220);  // R, G, B: see "Random draws" above
  const double wood_g = furn_rng->Uniform(80, 180);
  const double wood_b = furn_rng->Uniform(40, 150);
  wood.color = cv::Scalar(wood_b, wood_g, wood_r);
  layout->textures.push_back(wood);
  ft.wood = static_cast<int>(layout->textures.size()) - 1;
  TextureSpec metal;
  metal.kind = TextureKind::kMetal;
  metal.size = std::max(64, S / 4);
  metal.seed = tex_rng->Next();
  metal.color = furn_rng->Bernoulli(0.5) ? cv::Scalar::all(furn_rng->Uniform(150, 200))
                                         : cv::Scalar::all(furn_rng->Uniform(30, 60));
  layout->textures.push_back(metal);
  ft.metal = static_cast<int>(layout->textures.size()) - 1;
  metal.seed = tex_rng->Next();
  metal.color = cv::Scalar::all(furn_rng->Uniform(25, 45));
  layout->textures.push_back(metal);
  ft.plastic = static_cast<int>(layout->textures.size()) - 1;
  ft.books_extent = 2.0e-3 * S2;
  ft.books = AddSpec(layout, TextureKind::kBooks, S2, tex_rng, 2.0e-3);
  ft.screen = AddSpec(layout, TextureKind::kScreen, S2, tex_rng);
  return ft;
}

// A piece of furniture as drawn, before it is placed along its wall.
struct FurniturePiece {
  int type = 0;            // 0 desk (35%), 1 cabinet (30%), 2 bookshelf (35%)
  Wall wall = Wall::kFar;  // the far wall (50%) or a side wall (25% each)
  double width = 0.0, depth = 0.0, height = 0.0;  // at most the room height less 15 cm
};

FurniturePiece RandomFurniturePiece(double room_height, Rng* furn_rng) {
  FurniturePiece piece;
  const double r = furn_rng->Uniform();
  piece.type = r < 0.35 ? 0 : (r < 0.65 ? 1 : 2);
  const double w = furn_rng->Uniform();
  piece.wall = w < 0.5 ? Wall::kFar : (w < 0.75 ? Wall::kLeft : Wall::kRight);
  if (piece.type == 0) {
    piece.width = furn_rng->Uniform(1.2, 1.6);
    piece.depth = furn_rng->Uniform(0.6, 0.8);
    piece.height = furn_rng->Uniform(0.72, 0.76);
  } else if (piece.type == 1) {
    const bool tall = furn_rng->Bernoulli(0.45);
    piece.width = furn_rng->Uniform(0.8, tall ? 1.0 : 1.6);
    piece.depth = furn_rng->Uniform(0.4, 0.5);
    piece.height = tall ? furn_rng->Uniform(1.8, 2.0) : furn_rng->Uniform(0.75, 1.1);
  } else {
    piece.width = furn_rng->Uniform(0.8, 1.2);
    piece.depth = furn_rng->Uniform(0.3, 0.38);
    piece.height = furn_rng->Uniform(1.8, 2.1);
  }
  piece.height = std::min(piece.height, room_height - 0.15);
  return piece;
}

// Whether a new footprint keeps 5 cm from the others, 1 m from the figure's home and 0.8 m
// from the camera.
bool FurnitureFootprintIsFree(const Footprint& fp, const std::vector<Footprint>& footprints,
                              const CameraPlacement& camera) {
  bool ok = true;
  for (const Footprint& o : footprints) {
    if (fp[0] < o[2] + 0.05 && o[0] < fp[2] + 0.05 && fp[1] < o[3] + 0.05 && o[1] < fp[3] + 0.05) {
      ok = false;
    }
  }
  const Eigen::Vector2d& home = camera.home;
  const double hx = std::max({fp[0] - home.x(), 0.0, home.x() - fp[2]});
  const double hz = std::max({fp[1] - home.y(), 0.0, home.y() - fp[3]});
  if (hx * hx + hz * hz < 1.0 * 1.0) ok = false;
  const double cam_x = camera.camera_xz.x(), cam_z = camera.camera_xz.y();
  const double cx = std::max({fp[0] - cam_x, 0.0, cam_x - fp[2]});
  const double cz = std::max({fp[1] - cam_z, 0.0, cam_z - fp[3]});
  if (cx * cx + cz * cz < 0.8 * 0.8) ok = false;
  return ok;
}

// Up to `count` pieces of furniture along the far and side walls (60 tries each), clear of
// one another, the figure's home and the camera. Returns their footprints.
std::vector<Footprint> AddFurniturePieces(int count, const CameraPlacement& camera,
                                          const FurnitureTextures& ft, Rng* furn_rng,
                                          SceneLayout* layout) {
  const double W = layout->room_size.x(), H = layout->room_size.y(), D = layout->room_size.z();
  std::vector<Footprint> footprints;
  for (int i = 0; i < count; ++i) {
    for (int attempt = 0; attempt < 60; ++attempt) {
      const FurniturePiece piece = RandomFurniturePiece(H, furn_rng);
      const double length = piece.wall == Wall::kFar ? W : D;
      const double lo_a = piece.wall == Wall::kFar ? 0.03 : camera.camera_xz.y() + 0.9;
      const double hi_a = length - 0.03 - piece.width;
      if (hi_a <= lo_a) continue;
      const double a0 = furn_rng->Uniform(lo_a, hi_a);
      WallFrame wf{piece.wall, layout->room_size};
      Eigen::Vector3f lo, hi;
      wf.ToWorld(a0, a0 + piece.width, 0, 1, 0, piece.depth, &lo, &hi);
      const Footprint fp = {lo.x(), lo.z(), hi.x(), hi.z()};
      if (!FurnitureFootprintIsFree(fp, footprints, camera)) continue;
      footprints.push_back(AddFurniture(layout, wf, piece.type, a0, piece.width, piece.depth,
                                        piece.height, ft, furn_rng));
      break;
    }
  }
  return footprints;
}

// The chair (SceneOptions::chair): beyond the figure's area (1.3-2.6 m from the camera),
// 2.9-3.4 m along the view and 0.45-0.8 m to one side, clear of the furniture and the
// walls (40 tries). Appends its footprint.
void AddChairBesideArea(const CameraPlacement& camera, const FurnitureTextures& ft,
                        Rng* scenario_rng, SceneLayout* layout,
                        std::vector<Footprint>* footprints) {
  const double W = layout->room_size.x(), D = layout->room_size.z();
  const Eigen::Vector2d& fwd = camera.forward;
  const Eigen::Vector2d side(fwd.y(), -fwd.x());
  for (int attempt = 0; attempt < 40; ++attempt) {
    const double along = scenario_rng->Uniform(2.9, 3.4);
    // The side, then the distance to it (the order GCC evaluated the product in).
    const double sign = scenario_rng->Bernoulli(0.5) ? 1.0 : -1.0;
    const double across = sign * scenario_rng->Uniform(0.45, 0.8);
    const Eigen::Vector2d c = camera.camera_xz + fwd * along + side * across;
    const Footprint fp = {c.x() - 0.3, c.y() - 0.3, c.x() + 0.3, c.y() + 0.3};
    bool ok = fp[0] > 0.1 && fp[2] < W - 0.1 && fp[3] < D - 0.15;
    for (const Footprint& o : *footprints) {
      if (fp[0] < o[2] && o[0] < fp[2] && fp[1] < o[3] && o[1] < fp[3]) ok = false;
    }
    if (!ok) continue;
    footprints->push_back(AddChair(layout, c.x(), c.y(), ft, scenario_rng));
    break;
  }
}

// The light: near the ceiling, between the camera and the figure; the ambient share and
// the range of the direct light.
void AddLight(double cam_z, Rng* light_rng, SceneLayout* layout) {
  const double W = layout->room_size.x(), H = layout->room_size.y(), D = layout->room_size.z();
  const double light_z = std::min(D - 0.5, cam_z + light_rng->Uniform(1.2, 2.2));  // z, then x
  const double light_x = W / 2 + light_rng->Uniform(-0.4, 0.4);
  layout->light = Eigen::Vector3d(light_x, H - 0.25, light_z);
  layout->ambient = light_rng->Uniform(0.3, 0.4);
  layout->light_range_m = light_rng->Uniform(2.5, 3.2);
}

// Where the figure may walk: the annular sector in front of the camera, inside the room,
// clear of the furniture and the chair.
WalkArea FigureWalkArea(const CameraPlacement& camera, const Eigen::Vector3d& room_size,
                        const std::vector<Footprint>& obstacles) {
  WalkArea area;
  area.camera = camera.camera_xz;
  area.forward = camera.forward;
  area.room_lo = Eigen::Vector2d(0, 0);
  area.room_hi = Eigen::Vector2d(room_size.x(), room_size.z());
  area.obstacles = obstacles;
  return area;
}

}  // namespace

SceneLayout RandomLayout(uint64_t seed, const SceneOptions& options) {
  options.Check();
  SceneLayout layout;
  SceneRngs rng(seed);
  const int S = NearestPowerOfTwo(options.texture_size);  // the sampler wraps by bit masks
  const int S2 = std::max(64, S / 2);

  Eigen::Vector2d camera_xz;
  PlanRoom(options, &rng.room, &rng.camera, &rng.scenario, &layout.room_size, &camera_xz);
  layout.has_room = true;
  AddRoom(layout.room_size, S, &rng.room, &rng.textures, &layout);
  AddFigure(S2, &rng.figure, &rng.textures, &layout);  // its height sets the camera's pitch
  const bool chair_turn = options.chair_turn_arc_deg > 0.0;
  Rng turn_rng = rng.root.Fork(kStreamChairTurn);
  const CameraPlacement camera =
      chair_turn ? PlaceChairTurn(options, camera_xz, S2, &turn_rng, &layout)
                 : PlaceCamera(layout.room_size, camera_xz, &rng.camera, &layout);
  const FurnitureTextures ft = AddFurnitureTextures(S, S2, &rng.furniture, &rng.textures, &layout);
  std::vector<Footprint> footprints =
      AddFurniturePieces(options.furniture_count, camera, ft, &rng.furniture, &layout);
  if (options.chair) AddChairBesideArea(camera, ft, &rng.scenario, &layout, &footprints);
  AddLight(camera_xz.y(), &rng.light, &layout);
  if (chair_turn) return layout;  // the figure's motion is layout.chair_turn

  // The motion: turnaround at home facing the camera, then free walking.
  const WalkArea area = FigureWalkArea(camera, layout.room_size, footprints);
  const Eigen::Vector2d to_camera = camera_xz - camera.home;
  const double home_yaw = std::atan2(to_camera.x(), to_camera.y());
  layout.motion = FigureMotion(area, camera.home, home_yaw, options.turnaround_s, layout.figure,
                               &rng.motion, options.stance, &rng.scenario);
  return layout;
}

SceneLayout PlaneLayout(double distance_m, uint64_t seed) {
  THROW_CHECK_MSG(std::isfinite(distance_m) && distance_m > 0.0,
                  "plane distance must be positive, got " << distance_m);
  SceneLayout layout;
  Rng rng(seed * 0x9E3779B97F4A7C15ull + 0x91A4E);
  const int size = 1024;
  const int tex = AddSpec(&layout, TextureKind::kPlane, size, &rng);
  StaticBox plane;
  const float extent = static_cast<float>(std::max(100.0, 1000.0 * distance_m));
  plane.lo = Eigen::Vector3f(-extent, -extent, static_cast<float>(distance_m));
  plane.hi =
      Eigen::Vector3f(extent, extent, static_cast<float>(distance_m + std::max(1.0, distance_m)));
  // About one texel per pixel of a 600 px focal length camera at the plane.
  const double texel = distance_m / 600.0;
  const double ov = rng.Uniform();  // v, then u: see "Random draws" above
  const double ou = rng.Uniform();
  FaceMaterial m = Metric(tex, texel * size, size, ou, ov);
  m.su = -m.su;  // image x is world -x: not mirrored in the camera
  plane.faces.fill(m);
  layout.boxes.push_back(plane);
  layout.light = Eigen::Vector3d(0.3 * distance_m, 0.5 * distance_m, 0.0);
  layout.ambient = 0.35;
  layout.light_range_m = 1.5 * distance_m;
  layout.world_from_camera = Scene::PlaneCameraPose();
  return layout;
}

namespace {

std::vector<Texture> BuildTextures(const std::vector<TextureSpec>& specs) {
  std::vector<Texture> textures(specs.size());
  ParallelFor(0, specs.size(), [&](size_t i) { textures[i] = BuildTexture(specs[i]); });
  return textures;
}

}  // namespace
}  // namespace scene_internal

Scene::Scene() : impl_(std::make_unique<Impl>()) {}
Scene::~Scene() = default;
Scene::Scene(Scene&&) noexcept = default;
Scene& Scene::operator=(Scene&&) noexcept = default;

Scene Scene::Random(uint64_t seed, const SceneOptions& options) {
  Scene scene;
  scene.impl_->layout = scene_internal::RandomLayout(seed, options);
  scene.impl_->textures = scene_internal::BuildTextures(scene.impl_->layout.textures);
  return scene;
}

Scene Scene::Plane(double distance_m, uint64_t seed) {
  Scene scene;
  scene.impl_->layout = scene_internal::PlaneLayout(distance_m, seed);
  scene.impl_->textures = scene_internal::BuildTextures(scene.impl_->layout.textures);
  return scene;
}

void Scene::Render(double t_s, const PinholeCamera& camera, const Rigid3d& world_from_camera,
                   RenderBuffers* out, unsigned outputs) const {
  THROW_CHECK_MSG(impl_ != nullptr, "Render on a moved-from Scene");
  impl_->Render(t_s, camera, world_from_camera, out, outputs);
}

Rigid3d Scene::SuggestedWorldFromCamera() const {
  THROW_CHECK_MSG(impl_ != nullptr, "SuggestedWorldFromCamera on a moved-from Scene");
  return impl_->layout.world_from_camera;
}

Eigen::Vector3d Scene::FigureRootAt(double t_s) const {
  THROW_CHECK_MSG(impl_ != nullptr, "FigureRootAt on a moved-from Scene");
  if (!impl_->layout.has_figure) return Eigen::Vector3d::Zero();
  return impl_->layout.FigurePoseAt(t_s).root;
}

double Scene::FigureHeightM() const {
  THROW_CHECK_MSG(impl_ != nullptr, "FigureHeightM on a moved-from Scene");
  return impl_->layout.has_figure ? impl_->layout.figure.height_m : 0.0;
}

std::vector<FigurePrimitive> Scene::FigurePrimitivesAt(double t_s) const {
  THROW_CHECK_MSG(impl_ != nullptr, "FigurePrimitivesAt on a moved-from Scene");
  const scene_internal::SceneLayout& layout = impl_->layout;
  std::vector<FigurePrimitive> out;
  if (!layout.has_figure) return out;
  // As raycast.cc's PrepareFrame maps each part to its canonical shape.
  const scene_internal::FigurePose pose = layout.FigurePoseAt(t_s);
  for (const scene_internal::PartDef& p : layout.figure.parts) {
    const scene_internal::BoneFrame& bone = pose.bones[p.bone];
    FigurePrimitive q;
    q.rotation = bone.rotation * scene_internal::PartFrame(p);
    q.a = bone.origin + bone.rotation * p.a;
    q.radii = p.radii;
    q.h = (p.b - p.a).norm() / p.radii.y();
    out.push_back(q);
  }
  return out;
}

bool Scene::IsChairTurn() const {
  THROW_CHECK_MSG(impl_ != nullptr, "IsChairTurn on a moved-from Scene");
  return impl_->layout.chair_turn.enabled;
}

double Scene::FigureYawAt(double t_s) const {
  THROW_CHECK_MSG(IsChairTurn(), "FigureYawAt needs a chair-turn scene");
  return impl_->layout.chair_turn.YawAt(t_s);
}

Eigen::Vector3d Scene::ChairTurnAxisPoint() const {
  THROW_CHECK_MSG(IsChairTurn(), "ChairTurnAxisPoint needs a chair-turn scene");
  return impl_->layout.FigurePoseAt(impl_->layout.chair_turn.t0).root;
}

Rigid3d Scene::FigureMotionBetween(double t0_s, double t_s) const {
  THROW_CHECK_MSG(IsChairTurn(), "FigureMotionBetween needs a chair-turn scene");
  const Eigen::Matrix3d r =
      Eigen::AngleAxisd(FigureYawAt(t_s) - FigureYawAt(t0_s), Eigen::Vector3d::UnitY())
          .toRotationMatrix();
  const Eigen::Vector3d c = ChairTurnAxisPoint();
  return Rigid3d(Eigen::Quaterniond(r), c - r * c);
}

Rigid3d Scene::PlaneCameraPose() {
  // A proper rotation cannot map camera (x, y, z) to world (x, -y, z) (that is a
  // reflection): with the optical axis on world +z and image y on world -y, image x is
  // world -x, a half turn about z.
  return Rigid3d(Eigen::Quaterniond(0.0, 0.0, 0.0, 1.0), Eigen::Vector3d::Zero());
}

}  // namespace pairdepth
