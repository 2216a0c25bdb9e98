// The articulated figure: body proportions and primitives, forward kinematics with
// ground contact, the walk area and the motion plan (turnaround, walks, waves, bends).

#include <algorithm>
#include <cmath>

#include "pairdepth/sim/scene_internal.h"
#include "pairdepth/util/check.h"

namespace pairdepth {
namespace scene_internal {
namespace {

constexpr double kPi = M_PI;

Eigen::Matrix3d Rx(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
}
Eigen::Matrix3d Ry(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
Eigen::Matrix3d Rz(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// C1 ease: 0 -> 1 on [0, 1] with zero slope at both ends.
double SmoothStep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}
double SmoothStepSlope(double x) {
  if (x <= 0.0 || x >= 1.0) return 0.0;
  return 6.0 * x * (1.0 - x);
}

double WrapAngle(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a < 0) a += 2.0 * kPi;
  return a - kPi;
}

// A smooth bump of width about 1 radian, 1 at x = 0 (mod 2 pi).
double Bump(double x, int power) { return std::pow(0.5 + 0.5 * std::cos(x), power); }

double Mix(double a, double b, double w) { return a + (b - a) * w; }

// Soft minimum (a smooth lower bound of the minimum, within k * log(n) of it).
double SoftMin(const double* v, int n, double k) {
  double m = v[0];
  for (int i = 1; i < n; ++i) m = std::min(m, v[i]);
  double sum = 0.0;
  for (int i = 0; i < n; ++i) sum += std::exp(-(v[i] - m) / k);
  return m - k * std::log(sum);
}

PartDef Capsule(int bone, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                const Eigen::Vector3d& radii, int texture) {
  PartDef p;
  p.bone = bone;
  p.a = a;
  p.b = b;
  p.radii = radii;
  p.texture = texture;
  return p;
}

// Cloth mapping: the texture covers `extent_m` along the part and repeats around it a
// whole number of times close to its circumference / extent_m.
void MapCloth(PartDef* p, double extent_m, int texture_size, double along_sign = 1.0,
              double v_offset = 0.0) {
  const double circumference = kPi * (p->radii.x() + p->radii.z());
  p->uv = UvMapping::kCylindrical;
  p->u_repeat = static_cast<float>(std::max(1.0, std::round(circumference / extent_m)));
  p->v_per_m = static_cast<float>(along_sign / extent_m);
  p->v_offset = static_cast<float>(v_offset);
  p->texel_m = static_cast<float>(extent_m / texture_size);
}

// The figure's height (1.55-1.95 m), build and segment lengths: anthropometric
// proportions (Drillis & Contini) with a little individual variation. No parts yet.
FigureModel RandomFigureProportions(Rng* rng) {
  FigureModel m;
  const double h = rng->Uniform(1.55, 1.95);
  const double g = rng->Uniform(0.85, 1.25);  // girth
  m.height_m = h;
  m.girth = g;
  const double leg = rng->Uniform(0.97, 1.03);
  const double arm = rng->Uniform(0.97, 1.03);
  const double shoulders = rng->Uniform(0.94, 1.06) * (0.9 + 0.1 * g);
  m.ankle_height = 0.039 * h;
  m.shin = 0.245 * h * leg;
  m.thigh = 0.242 * h * leg;
  m.pelvis_height = m.ankle_height + m.shin + m.thigh;
  m.hip_half_width = 0.05 * h * std::sqrt(g);
  m.neck_length = 0.035 * h;
  m.head_radius_y = 0.065 * h;
  const double spine_offset = 0.055 * h;  // lower back above the hip joints
  // The top of the head is at exactly h when standing straight.
  m.spine_length = h - 2.0 * m.head_radius_y - m.neck_length - m.pelvis_height - spine_offset;
  m.shoulder_half_width = 0.105 * h * shoulders;
  m.shoulder_drop = 0.03 * h;
  m.upper_arm = 0.186 * h * arm;
  m.forearm = 0.146 * h * arm;
  m.hand = 0.108 * h * arm;
  m.foot_length = 0.152 * h;
  return m;
}

// The trunk (pelvis and hips, abdomen and chest, shoulder girdle), neck and head.
void AddTrunkAndHead(const std::array<int, 6>& tex, int texture_size, FigureModel* model) {
  const FigureModel& m = *model;
  const double h = m.height_m, g = m.girth, s = h / 1.75;
  const int shirt = tex[0], chest = tex[1], trousers = tex[2], skin = tex[3], head = tex[4];
  const double ls = m.spine_length;
  std::vector<PartDef>& parts = model->parts;

  // Pelvis and hips (trousers).
  {
    PartDef p = Capsule(
        kPelvis, Eigen::Vector3d(0, 0.015 * h, -0.01 * s), Eigen::Vector3d(0, 0.015 * h, -0.01 * s),
        Eigen::Vector3d(0.165 * s * std::pow(g, 0.8), 0.105 * s, 0.115 * s * g), trousers);
    MapCloth(&p, 0.5, texture_size);
    parts.push_back(p);
  }
  // Trunk: abdomen and chest in the spine frame, one chest texture over both (v from the
  // neck down, the print on the upper chest).
  const double v_per_m = -0.9 / ls;
  {
    PartDef p =
        Capsule(kSpine, Eigen::Vector3d(0, 0.0, 0.0), Eigen::Vector3d(0, 0.45 * ls, 0.01 * s),
                Eigen::Vector3d(0.145 * s * g, 0.09 * s, 0.105 * s * g), chest);
    p.uv = UvMapping::kCylindrical;
    p.u_repeat = 1.0f;
    p.v_per_m = static_cast<float>(v_per_m);
    p.v_offset = 0.95f;
    p.texel_m = static_cast<float>(0.9 / texture_size);
    parts.push_back(p);
    PartDef c =
        Capsule(kSpine, Eigen::Vector3d(0, 0.45 * ls, 0.01 * s), Eigen::Vector3d(0, 0.8 * ls, 0.0),
                Eigen::Vector3d(0.16 * s * std::pow(g, 0.7), 0.1 * s, 0.11 * s * g), chest);
    c.uv = UvMapping::kCylindrical;
    c.u_repeat = 1.0f;
    c.v_per_m = static_cast<float>(v_per_m);
    c.v_offset = static_cast<float>(0.95 + v_per_m * 0.45 * ls);
    c.texel_m = p.texel_m;
    parts.push_back(c);
  }
  // Shoulder girdle.
  {
    const double r = 0.058 * s * std::sqrt(g);
    PartDef p =
        Capsule(kSpine, Eigen::Vector3d(-m.shoulder_half_width, ls - m.shoulder_drop, -0.005),
                Eigen::Vector3d(m.shoulder_half_width, ls - m.shoulder_drop, -0.005),
                Eigen::Vector3d::Constant(r), shirt);
    MapCloth(&p, 0.5, texture_size);
    parts.push_back(p);
  }
  // Neck and head.
  {
    PartDef n = Capsule(kHead, Eigen::Vector3d(0, -0.02 * s, 0),
                        Eigen::Vector3d(0, m.neck_length + 0.03 * s, 0.01 * s),
                        Eigen::Vector3d::Constant(0.05 * s * std::pow(g, 0.3)), skin);
    MapCloth(&n, 0.3, texture_size);
    parts.push_back(n);
    const Eigen::Vector3d c(0, m.neck_length + m.head_radius_y, 0.015 * s);
    PartDef p = Capsule(kHead, c, c, Eigen::Vector3d(0.078 * s, m.head_radius_y, 0.097 * s), head);
    p.uv = UvMapping::kSpherical;
    p.texel_m = static_cast<float>(2.0 * kPi * 0.09 * s / texture_size);
    parts.push_back(p);
  }
}

// The arms and hands (forearms in skin with short sleeves).
void AddArms(const std::array<int, 6>& tex, bool short_sleeves, int texture_size,
             FigureModel* model) {
  const FigureModel& m = *model;
  const double g = m.girth, s = m.height_m / 1.75;
  const int shirt = tex[0], skin = tex[3];
  std::vector<PartDef>& parts = model->parts;
  // Arms and hands.
  for (int side = 0; side < 2; ++side) {
    const int ua = side == 0 ? kUpperArmL : kUpperArmR;
    const int fa = side == 0 ? kForearmL : kForearmR;
    PartDef u = Capsule(ua, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, -m.upper_arm, 0),
                        Eigen::Vector3d::Constant(0.047 * s * g), shirt);
    MapCloth(&u, 0.5, texture_size);
    parts.push_back(u);
    PartDef f = Capsule(fa, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, -m.forearm, 0),
                        Eigen::Vector3d::Constant(0.038 * s * std::pow(g, 0.8)),
                        short_sleeves ? skin : shirt);
    MapCloth(&f, short_sleeves ? 0.3 : 0.5, texture_size, 1.0, short_sleeves ? 0.0 : 0.37);
    parts.push_back(f);
    PartDef hd = Capsule(fa, Eigen::Vector3d(0, -m.forearm - 0.015 * s, 0),
                         Eigen::Vector3d(0, -m.forearm - m.hand + 0.04 * s, 0.005 * s),
                         Eigen::Vector3d(0.017 * s, 0.03 * s, 0.042 * s), skin);
    MapCloth(&hd, 0.3, texture_size);
    parts.push_back(hd);
  }
}

// The legs and feet.
void AddLegs(const std::array<int, 6>& tex, int texture_size, FigureModel* model) {
  const FigureModel& m = *model;
  const double g = m.girth, s = m.height_m / 1.75;
  const int trousers = tex[2], shoes = tex[5];
  std::vector<PartDef>& parts = model->parts;
  // Legs and feet.
  for (int side = 0; side < 2; ++side) {
    const int th = side == 0 ? kThighL : kThighR;
    const int sh = side == 0 ? kShinL : kShinR;
    const int ft = side == 0 ? kFootL : kFootR;
    PartDef t = Capsule(th, Eigen::Vector3d(0, 0.02 * s, 0), Eigen::Vector3d(0, -m.thigh, 0),
                        Eigen::Vector3d(0.078 * s * g, 0.075 * s, 0.082 * s * g), trousers);
    MapCloth(&t, 0.5, texture_size);
    parts.push_back(t);
    PartDef k = Capsule(
        sh, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, -m.shin, 0),
        Eigen::Vector3d(0.054 * s * std::pow(g, 0.8), 0.054 * s, 0.058 * s * std::pow(g, 0.8)),
        trousers);
    MapCloth(&k, 0.5, texture_size, 1.0, 0.41);
    parts.push_back(k);
    const double y = -0.55 * m.ankle_height;
    PartDef f = Capsule(ft, Eigen::Vector3d(0, y, -0.04 * s),
                        Eigen::Vector3d(0, y, m.foot_length - 0.085 * s),
                        Eigen::Vector3d(0.043 * s, 0.045 * s, 0.45 * m.ankle_height), shoes);
    MapCloth(&f, 0.3, texture_size);
    f.u_repeat = 1.0f;
    parts.push_back(f);
  }
}

}  // namespace

FigureModel RandomFigureModel(Rng* rng, const std::array<int, 6>& tex, bool short_sleeves,
                              int texture_size) {
  FigureModel m = RandomFigureProportions(rng);
  AddTrunkAndHead(tex, texture_size, &m);
  AddArms(tex, short_sleeves, texture_size, &m);
  AddLegs(tex, texture_size, &m);
  return m;
}

FigurePose SolveFigurePose(const FigureModel& m, const FigureState& st) {
  const FigureJoints& j = st.joints;
  FigurePose pose;
  pose.yaw = st.yaw;
  std::array<BoneFrame, kBoneCount>& b = pose.bones;
  const Eigen::Matrix3d yaw = Ry(st.yaw);
  b[kPelvis].rotation = yaw;
  b[kPelvis].origin = Eigen::Vector3d(st.ground.x(), m.pelvis_height, st.ground.y());
  const double s = m.height_m / 1.75;
  b[kSpine].rotation = yaw * Ry(j.spine_twist) * Rx(j.spine_flex) * Rz(j.spine_side);
  b[kSpine].origin = b[kPelvis].origin + yaw * Eigen::Vector3d(0, 0.055 * m.height_m, -0.012 * s);
  const Eigen::Matrix3d& rs = b[kSpine].rotation;
  b[kHead].rotation = rs * Ry(j.head_turn) * Rx(j.head_flex);
  b[kHead].origin = b[kSpine].origin + rs * Eigen::Vector3d(0, m.spine_length, 0);
  for (int side = 0; side < 2; ++side) {
    const double sigma = side == 0 ? 1.0 : -1.0;  // left is +x
    const int ua = side == 0 ? kUpperArmL : kUpperArmR;
    const int fa = side == 0 ? kForearmL : kForearmR;
    b[ua].rotation = rs * Rz(sigma * j.shoulder_abduct[side]) * Rx(-j.shoulder_flex[side]) *
                     Ry(sigma * j.shoulder_twist[side]);
    b[ua].origin =
        b[kSpine].origin + rs * Eigen::Vector3d(sigma * m.shoulder_half_width,
                                                m.spine_length - m.shoulder_drop, -0.005);
    b[fa].rotation = b[ua].rotation * Rx(-j.elbow[side]);
    b[fa].origin = b[ua].origin + b[ua].rotation * Eigen::Vector3d(0, -m.upper_arm, 0);
    const int th = side == 0 ? kThighL : kThighR;
    const int sh = side == 0 ? kShinL : kShinR;
    const int ft = side == 0 ? kFootL : kFootR;
    const Eigen::Matrix3d abduct = Rz(sigma * j.hip_abduct[side]);
    b[th].rotation = yaw * abduct * Rx(-j.hip_flex[side]);
    b[th].origin = b[kPelvis].origin + yaw * Eigen::Vector3d(sigma * m.hip_half_width, 0, 0);
    b[sh].rotation = b[th].rotation * Rx(j.knee[side]);
    b[sh].origin = b[th].origin + b[th].rotation * Eigen::Vector3d(0, -m.thigh, 0);
    // The foot stays level (up to the ankle angle) whatever the hip and knee do.
    b[ft].rotation = yaw * abduct * Rx(j.ankle[side]);
    b[ft].origin = b[sh].origin + b[sh].rotation * Eigen::Vector3d(0, -m.shin, 0);
  }
  // Ground contact: the lowest points of the heels and toes on the floor (soft minimum,
  // so that the pelvis height stays smooth when the supporting foot changes).
  double low[4];
  int n = 0;
  for (const PartDef& p : m.parts) {
    if (p.bone != kFootL && p.bone != kFootR) continue;
    const BoneFrame& f = b[p.bone];
    low[n++] = (f.origin + f.rotation * p.a).y() - p.radii.z();
    low[n++] = (f.origin + f.rotation * p.b).y() - p.radii.z();
    if (n == 4) break;
  }
  const double dy = n > 0 ? -SoftMin(low, n, 0.004) : 0.0;
  for (BoneFrame& f : b) f.origin.y() += dy;
  pose.root = b[kPelvis].origin;
  return pose;
}

// ---- Walk area ------------------------------------------------------------------------------

bool WalkArea::Contains(const Eigen::Vector2d& p, double slack) const {
  const Eigen::Vector2d v = p - camera;
  const double d = v.norm();
  if (d < min_distance - slack || d > max_distance + slack) return false;
  const double c = v.dot(forward) / std::max(d, 1e-9);
  if (std::acos(std::clamp(c, -1.0, 1.0)) > max_angle + slack / std::max(d, 1e-9)) return false;
  const double clear = clearance - slack;
  if (p.x() < room_lo.x() + clear || p.x() > room_hi.x() - clear || p.y() < room_lo.y() + clear ||
      p.y() > room_hi.y() - clear) {
    return false;
  }
  for (const auto& o : obstacles) {
    const double dx = std::max({o[0] - p.x(), 0.0, p.x() - o[2]});
    const double dz = std::max({o[1] - p.y(), 0.0, p.y() - o[3]});
    if (dx * dx + dz * dz < clear * clear) return false;
  }
  return true;
}

bool WalkArea::SegmentInside(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const {
  const int steps = 24;
  for (int i = 0; i <= steps; ++i) {
    if (!Contains(a + (b - a) * (static_cast<double>(i) / steps), 0.15)) return false;
  }
  return true;
}

Eigen::Vector2d WalkArea::Sample(Rng* rng) const {
  // Uniform in area: the radius with density proportional to r.
  const double r2 = rng->Uniform(min_distance * min_distance, max_distance * max_distance);
  const double r = std::sqrt(r2);
  const double a = rng->Uniform(-max_angle, max_angle);
  const Eigen::Vector2d dir(forward.x() * std::cos(a) - forward.y() * std::sin(a),
                            forward.x() * std::sin(a) + forward.y() * std::cos(a));
  return camera + r * dir;
}

// ---- Motion -------------------------------------------------------------------------------

namespace {

constexpr double kTurnStepRadius = 0.18;  // metres of "stepping" per radian turned
constexpr double kIdleRamp = 0.6;         // seconds to go into and out of a gesture

// Distance and speed along a walk with a trapezoidal speed profile.
void WalkProfile(const FigureMotion::Segment& s, double tau, double* dist, double* speed) {
  const double len = (s.p1 - s.p0).norm();
  const double v = s.speed, a = s.accel, t = s.duration;
  const double tr = v / a;
  tau = std::clamp(tau, 0.0, t);
  if (tau < tr) {
    *dist = 0.5 * a * tau * tau;
    *speed = a * tau;
  } else if (tau > t - tr) {
    const double r = t - tau;
    *dist = len - 0.5 * a * r * r;
    *speed = a * r;
  } else {
    *dist = 0.5 * a * tr * tr + v * (tau - tr);
    *speed = v;
  }
}

double GestureEnvelope(double tau, double duration) {
  const double ramp = std::min(kIdleRamp, duration / 2.0);
  if (tau < ramp) return SmoothStep(tau / ramp);
  if (tau > duration - ramp) return SmoothStep((duration - tau) / ramp);
  return 1.0;
}

// A waypoint for a walk from `here`: a random point of the walk area at least 1 m away
// (0.6 m after 100 tries) that the straight walk reaches inside the area; false after 200
// tries.
bool RandomWaypoint(const WalkArea& area, const Eigen::Vector2d& here, Rng* rng,
                    Eigen::Vector2d* target) {
  for (int attempt = 0; attempt < 200; ++attempt) {
    const Eigen::Vector2d p = area.Sample(rng);
    const double min_hop = attempt < 100 ? 1.0 : 0.6;
    if ((p - here).norm() < min_hop || !area.Contains(p) || !area.SegmentInside(here, p)) {
      continue;
    }
    *target = p;
    return true;
  }
  return false;
}

}  // namespace

double FigureMotion::Segment::EndPhase(double cycle_length) const {
  double distance = 0.0;
  if (kind == Kind::kWalk) distance = (p1 - p0).norm();
  if (kind == Kind::kTurn) distance = kTurnStepRadius * std::abs(yaw1 - yaw0);
  return phase0 + 2.0 * kPi * distance / cycle_length;
}

FigureMotion::Segment FigureMotion::Next(Kind kind) const {
  Segment s;
  s.kind = kind;
  if (segments_.empty()) {
    s.t0 = 0.0;
    s.p0 = s.p1 = start_p_;
    s.yaw0 = s.yaw1 = start_yaw_;
    s.phase0 = start_phase_;
  } else {
    const Segment& last = segments_.back();
    s.t0 = last.t0 + last.duration;
    s.p0 = s.p1 = last.p1;
    s.yaw0 = s.yaw1 = last.yaw1;
    s.phase0 = last.EndPhase(cycle_length_);
  }
  return s;
}

void FigureMotion::AddTurn(double yaw_target) {
  Segment s = Next(Kind::kTurn);
  const double delta = WrapAngle(yaw_target - s.yaw0);
  if (std::abs(delta) < 0.03) return;
  s.yaw1 = s.yaw0 + delta;
  s.duration = 0.4 + std::abs(delta) / 1.6;
  segments_.push_back(s);
}

void FigureMotion::AddWalk(const Eigen::Vector2d& to) {
  Segment s = Next(Kind::kWalk);
  const double len = (to - s.p0).norm();
  if (len < 1e-3) return;
  s.p1 = to;
  s.accel = 1.0;
  s.speed = std::min(cruise_speed_, std::sqrt(len * s.accel));
  const double tr = s.speed / s.accel;
  s.duration = 2.0 * tr + (len - s.speed * tr) / s.speed;
  segments_.push_back(s);
}

void FigureMotion::AddIdle(double duration, Gesture gesture, double sign) {
  Segment s = Next(Kind::kIdle);
  s.duration = duration;
  s.gesture = gesture;
  s.gesture_sign = sign;
  segments_.push_back(s);
}

void FigureMotion::AddWaypointStop(double facing_camera, Rng* rng) {
  // A gesture's sign, then its kind, then its duration are drawn: the order GCC evaluated
  // the arguments of AddIdle in when it drew them, made explicit so that the motion does
  // not depend on the compiler.
  const double r = rng->Uniform();
  if (r < 0.2) {
    AddTurn(facing_camera + rng->Uniform(-0.3, 0.3));
    const Gesture wave = rng->Bernoulli(0.5) ? Gesture::kWaveLeft : Gesture::kWaveRight;
    AddIdle(rng->Uniform(2.6, 3.4), wave, 1.0);
  } else if (r < 0.35) {
    if (rng->Bernoulli(0.5)) AddTurn(facing_camera + rng->Uniform(-1.2, 1.2));
    const double sign = rng->Bernoulli(0.5) ? 1.0 : -1.0;
    const Gesture bend = rng->Bernoulli(0.6) ? Gesture::kBendForward : Gesture::kBendSide;
    AddIdle(rng->Uniform(2.2, 3.0), bend, sign);
  } else if (r < 0.45) {
    AddTurn(facing_camera + rng->Uniform(-0.5, 0.5));
    const double sign = rng->Bernoulli(0.5) ? 1.0 : -1.0;
    AddIdle(rng->Uniform(1.8, 2.6), Gesture::kLook, sign);
  } else if (r < 0.75) {
    AddIdle(rng->Uniform(0.3, 1.5), Gesture::kNone, 1.0);
  }
}

FigureMotion::FigureMotion(const WalkArea& area, const Eigen::Vector2d& home, double home_yaw,
                           double turnaround_s, const FigureModel& model, Rng* rng,
                           SceneOptions::Stance stance, Rng* stance_rng)
    : home_(home), home_yaw_(home_yaw), turnaround_s_(turnaround_s) {
  if (stance == SceneOptions::Stance::kClose) {
    THROW_CHECK_NOTNULL(stance_rng);
    close_ = true;
    // Hip adduction: the thighs meet at the knees (their capsules overlap there) and the
    // shins stand 1-4 cm apart; the arms hang against the chest with 1-2 cm of air
    // between the elbows and forearms and the waist (for an average build).
    close_hip_adduct_ = stance_rng->Uniform(0.02, 0.04);
    close_shoulder_abduct_ = stance_rng->Uniform(0.05, 0.09);
  }
  cruise_speed_ = rng->Uniform(0.9, 1.25);
  // One gait cycle (two steps) covers about the distance the swinging legs reach.
  cycle_length_ = 4.0 * (model.thigh + model.shin) * std::sin(0.38) * 0.95;
  arm_out_ = rng->Uniform(0.25, 0.4);
  for (int i = 0; i < 3; ++i) {
    sway_freq_[i] = rng->Uniform(0.08, 0.25);
    sway_phase_[i] = rng->Uniform(0, 2 * kPi);
  }
  start_p_ = home;
  start_yaw_ = home_yaw + 2.0 * kPi;
  start_phase_ = 2.0 * kPi * kTurnStepRadius * 2.0 * kPi / cycle_length_;
  segments_.clear();
  AddIdle(0.8, Gesture::kNone, 1.0);
  auto now = [this] { return segments_.back().t0 + segments_.back().duration; };
  auto face_camera = [&](const Eigen::Vector2d& p) {
    const Eigen::Vector2d d = area.camera - p;
    return std::atan2(d.x(), d.y());
  };
  const double horizon_s = 300.0;
  while (now() < horizon_s) {
    const Eigen::Vector2d here = segments_.back().p1;
    Eigen::Vector2d target;
    if (!RandomWaypoint(area, here, rng, &target)) {
      AddIdle(1.0, Gesture::kNone, 1.0);
      continue;
    }
    const Eigen::Vector2d d = target - here;
    AddTurn(std::atan2(d.x(), d.y()));
    AddWalk(target);
    AddWaypointStop(face_camera(target), rng);
  }
  // Back home, facing the camera, so that the plan repeats seamlessly.
  const Eigen::Vector2d here = segments_.back().p1;
  if ((home - here).norm() > 1e-3) {
    const Eigen::Vector2d d = home - here;
    AddTurn(std::atan2(d.x(), d.y()));
    AddWalk(home);
  }
  AddTurn(home_yaw);
  AddIdle(0.8, Gesture::kNone, 1.0);
  period_s_ = now();
}

FigureMotion::Locomotion FigureMotion::LocomotionAt(double t) const {
  Locomotion m;
  if (t < turnaround_s_ || segments_.empty()) {
    // The turnaround: a full turn in place, stepping on a small circle.
    const double T = std::max(turnaround_s_, 1e-9);
    const double x = std::min(t / T, 1.0);
    m.ground = home_;
    m.yaw = home_yaw_ + 2.0 * kPi * SmoothStep(x);
    const double omega = 2.0 * kPi * SmoothStepSlope(x) / T;
    m.amp = 0.35 * std::min(1.0, omega / 2.0);
    m.phase = 2.0 * kPi * kTurnStepRadius * 2.0 * kPi * SmoothStep(x) / cycle_length_;
    m.arms_out = 1.0;
    return m;
  }
  double tau = std::fmod(t - turnaround_s_, period_s_);
  m.arms_out = 1.0 - SmoothStep((t - turnaround_s_) / 1.2);
  auto it = std::upper_bound(segments_.begin(), segments_.end(), tau,
                             [](double value, const Segment& s) { return value < s.t0; });
  const Segment* seg = &*(it == segments_.begin() ? it : it - 1);
  tau = std::clamp(tau - seg->t0, 0.0, seg->duration);
  double distance = 0.0;
  m.ground = seg->p0;
  m.yaw = seg->yaw0;
  switch (seg->kind) {
    case Kind::kTurn: {
      const double x = tau / seg->duration;
      const double delta = seg->yaw1 - seg->yaw0;
      m.yaw = seg->yaw0 + delta * SmoothStep(x);
      const double omega = std::abs(delta) * SmoothStepSlope(x) / seg->duration;
      m.amp = 0.35 * std::min(1.0, omega / 2.0);
      distance = kTurnStepRadius * std::abs(m.yaw - seg->yaw0);
      break;
    }
    case Kind::kWalk: {
      double speed = 0.0;
      WalkProfile(*seg, tau, &distance, &speed);
      m.ground = seg->p0 + (seg->p1 - seg->p0).normalized() * distance;
      m.amp = std::min(1.0, speed / cruise_speed_);
      break;
    }
    case Kind::kIdle:
      break;
  }
  m.phase = seg->phase0 + 2.0 * kPi * distance / cycle_length_;
  m.segment = seg;
  m.tau = tau;
  return m;
}

void FigureMotion::SetStandingPose(double amp, double arms_out, FigureJoints* j) const {
  for (int i = 0; i < 2; ++i) {
    j->shoulder_abduct[i] = 0.08 + arms_out * arm_out_;
    j->shoulder_flex[i] = 0.05 + arms_out * 0.1;
    j->elbow[i] = 0.15 + arms_out * 0.2;
    j->hip_abduct[i] = 0.03;
    if (close_) {
      // Legs together and arms down while standing; the walk's stance (amp = 1) as relaxed.
      const double walking = std::min(1.0, amp);
      j->shoulder_abduct[i] = Mix(close_shoulder_abduct_, 0.08, walking);
      j->shoulder_flex[i] = Mix(0.02, 0.05, walking);
      j->elbow[i] = Mix(0.06, 0.15, walking);
      j->hip_abduct[i] = Mix(-close_hip_adduct_, 0.03, walking);
    }
  }
}

void FigureMotion::AddGait(double amp, double phase, FigureJoints* j) {
  const double sp = std::sin(phase);
  j->hip_flex[0] = amp * 0.38 * sp;
  j->hip_flex[1] = -amp * 0.38 * sp;
  j->knee[0] = amp * (0.08 + 0.95 * Bump(phase + 0.2, 4));
  j->knee[1] = amp * (0.08 + 0.95 * Bump(phase + kPi + 0.2, 4));
  j->ankle[0] = amp * 0.3 * Bump(phase + 0.5 * kPi + 0.3, 6);
  j->ankle[1] = amp * 0.3 * Bump(phase + 1.5 * kPi + 0.3, 6);
  j->shoulder_flex[0] += -amp * 0.32 * sp;
  j->shoulder_flex[1] += amp * 0.32 * sp;
  j->elbow[0] += amp * (0.15 - 0.12 * sp);
  j->elbow[1] += amp * (0.15 + 0.12 * sp);
  j->spine_twist = -amp * 0.1 * sp;
  j->spine_flex = amp * 0.05;
  j->head_turn = -0.8 * j->spine_twist;
}

void FigureMotion::AddSway(double t, FigureJoints* j) const {
  j->head_turn += 0.1 * std::sin(2 * kPi * sway_freq_[0] * t + sway_phase_[0]);
  j->spine_side += 0.02 * std::sin(2 * kPi * sway_freq_[1] * t + sway_phase_[1]);
  j->head_flex += 0.05 * std::sin(2 * kPi * sway_freq_[2] * t + sway_phase_[2]);
}

void FigureMotion::AddGesture(const Segment& seg, double tau, FigureJoints* j) {
  if (seg.kind != Kind::kIdle || seg.gesture == Gesture::kNone) return;
  const double e = GestureEnvelope(tau, seg.duration);
  switch (seg.gesture) {
    case Gesture::kWaveLeft:
    case Gesture::kWaveRight: {
      const int i = seg.gesture == Gesture::kWaveLeft ? 0 : 1;
      j->shoulder_abduct[i] = Mix(j->shoulder_abduct[i], 1.45, e);
      j->shoulder_twist[i] = Mix(j->shoulder_twist[i], 1.5, e);
      j->shoulder_flex[i] = Mix(j->shoulder_flex[i], 0.15, e);
      j->elbow[i] = Mix(j->elbow[i], 1.7 + 0.35 * std::sin(2 * kPi * 2.0 * tau), e);
      j->head_flex = Mix(j->head_flex, -0.05, e);
      break;
    }
    case Gesture::kBendForward:
      j->spine_flex += 0.5 * e;
      j->head_flex -= 0.25 * e;
      for (int i = 0; i < 2; ++i) j->shoulder_flex[i] += 0.25 * e;
      break;
    case Gesture::kBendSide:
      j->spine_side += 0.3 * seg.gesture_sign * e;
      j->shoulder_abduct[seg.gesture_sign > 0 ? 0 : 1] += 0.15 * e;
      break;
    case Gesture::kLook:
      j->head_turn += 0.7 * seg.gesture_sign * e;
      j->spine_twist += 0.15 * seg.gesture_sign * e;
      j->head_flex += 0.1 * e;
      break;
    case Gesture::kNone:
      break;
  }
}

FigureState FigureMotion::StateAt(double t) const {
  t = std::max(t, 0.0);
  const Locomotion motion = LocomotionAt(t);
  FigureState st;
  st.ground = motion.ground;
  st.yaw = motion.yaw;
  SetStandingPose(motion.amp, motion.arms_out, &st.joints);
  AddGait(motion.amp, motion.phase, &st.joints);
  AddSway(t, &st.joints);  // always on
  if (motion.segment != nullptr) AddGesture(*motion.segment, motion.tau, &st.joints);
  return st;
}

// ---- The chair-turn take ------------------------------------------------------------------

double ChairTurn::YawAt(double t_s) const {
  const double x = (t_s - t0) / std::max(t1 - t0, 1e-9);
  return facing_yaw - 0.5 * arc + arc * SmoothStep(x);
}

FigureState ChairTurn::StateAt(double t_s) const {
  FigureState st;
  st.ground = home;
  st.yaw = YawAt(t_s);
  st.joints = joints;
  return st;
}

FigureJoints SeatedJoints(Rng* rng) {
  FigureJoints j;
  const double hip = rng->Uniform(1.5, 1.6);
  const double knee = rng->Uniform(1.45, 1.65);
  const double shoulder = rng->Uniform(0.25, 0.35);
  const double elbow = rng->Uniform(1.0, 1.15);
  j.head_flex = rng->Uniform(-0.05, 0.1);
  for (int i = 0; i < 2; ++i) {
    j.hip_flex[i] = hip;
    j.knee[i] = knee;
    j.hip_abduct[i] = 0.0;
    j.ankle[i] = 0.0;
    j.shoulder_flex[i] = shoulder;
    j.shoulder_abduct[i] = 0.02;
    j.elbow[i] = elbow;
  }
  return j;
}

void AddChairParts(const FigureJoints& joints, int texture, int texture_size, FigureModel* model) {
  FigureState state;
  state.joints = joints;
  const FigurePose pose = SolveFigurePose(*model, state);
  const double root_y = pose.root.y();  // the hip joints above the floor
  const double s = model->height_m / 1.75, g = model->girth;
  // The lowest points of the buttocks (the pelvis ellipsoid) and of the thighs at the hips,
  // in the pelvis frame; the seat's top 5 mm above the lower one (the cushion gives).
  double pelvis_bottom = 0.0;
  for (const PartDef& p : model->parts) {
    if (p.bone == kPelvis) pelvis_bottom = std::min(pelvis_bottom, p.a.y() - p.radii.y());
  }
  const double thigh_bottom = -0.082 * s * g;
  const double top = std::min(pelvis_bottom, thigh_bottom) + 0.005;
  const double cap = 0.012, thick = 0.04, zc = 0.07 * s;
  PartDef seat =
      Capsule(kPelvis, Eigen::Vector3d(0, top - cap - thick, zc), Eigen::Vector3d(0, top - cap, zc),
              Eigen::Vector3d(0.24 * s, cap, 0.23 * s), texture);
  MapCloth(&seat, 0.5, texture_size);
  model->parts.push_back(seat);
  const double floor = -root_y;
  const Eigen::Vector3d base_centre(0, floor + 0.035, 0);
  PartDef column = Capsule(kPelvis, base_centre, Eigen::Vector3d(0, top - cap - thick + 0.01, 0),
                           Eigen::Vector3d::Constant(0.028), texture);
  MapCloth(&column, 0.3, texture_size);
  model->parts.push_back(column);
  PartDef base =
      Capsule(kPelvis, base_centre, base_centre, Eigen::Vector3d(0.27, 0.03, 0.27), texture);
  MapCloth(&base, 0.5, texture_size);
  model->parts.push_back(base);
}

FigurePose SceneLayout::FigurePoseAt(double t_s) const {
  if (chair_turn.enabled) return SolveFigurePose(figure, chair_turn.StateAt(t_s));
  return SolveFigurePose(figure, motion.StateAt(t_s));
}

}  // namespace scene_internal
}  // namespace pairdepth
