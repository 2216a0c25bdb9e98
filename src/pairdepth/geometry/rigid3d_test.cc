#include "pairdepth/geometry/rigid3d.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "pairdepth/geometry/testing.h"
#include "pairdepth/util/check.h"

namespace pairdepth {
namespace {

constexpr double kPi = 3.14159265358979323846;

double DegToRad(double deg) { return deg * kPi / 180.0; }

Rigid3d AxisAngle(double angle_deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(DegToRad(angle_deg), axis.normalized())), t);
}

// A few transforms of the size a stereo rig or a hand-held pair of cameras has, and some
// large rotations.
std::vector<Rigid3d> SampleTransforms() {
  return {
      Rigid3d::Identity(),
      AxisAngle(10.0, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.05, 0.0, 0.0)),
      AxisAngle(2.5, Eigen::Vector3d(0.3, -1.0, 0.2), Eigen::Vector3d(-0.052, 0.003, 0.011)),
      AxisAngle(135.0, Eigen::Vector3d(1.0, 2.0, 3.0), Eigen::Vector3d(1.5, -2.0, 0.7)),
      AxisAngle(179.9, Eigen::Vector3d(-0.4, 0.1, 0.9), Eigen::Vector3d(0.0, 0.0, -3.0)),
  };
}

const std::vector<Eigen::Vector3d>& SamplePoints() {
  static const std::vector<Eigen::Vector3d> points = {
      Eigen::Vector3d::Zero(), Eigen::Vector3d(1.0, 0.0, 0.0), Eigen::Vector3d(0.1, -0.2, 2.0),
      Eigen::Vector3d(-3.0, 4.5, 0.25)};
  return points;
}

TEST(Rigid3dTest, DefaultIsIdentity) {
  const Rigid3d identity;
  EXPECT_EQ(identity.rotation.coeffs(), Eigen::Quaterniond::Identity().coeffs());
  EXPECT_EQ(identity.translation, Eigen::Vector3d::Zero());
  EXPECT_EQ(identity * Eigen::Vector3d(1.0, 2.0, 3.0), Eigen::Vector3d(1.0, 2.0, 3.0));
  EXPECT_EQ(Rigid3d::Identity().ToMatrix(), Eigen::Matrix4d::Identity());
}

TEST(Rigid3dTest, ApplyKnownTransform) {
  // 90 degrees about z maps x to y, then the translation is added.
  const Rigid3d a = AxisAngle(90.0, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(1.0, 2.0, 3.0));
  const Eigen::Vector3d p = a * Eigen::Vector3d(1.0, 0.0, 0.0);
  EXPECT_NEAR(p.x(), 1.0, 1e-15);
  EXPECT_NEAR(p.y(), 3.0, 1e-15);
  EXPECT_NEAR(p.z(), 3.0, 1e-15);
}

TEST(Rigid3dTest, ComposeWithInverseIsIdentity) {
  for (const Rigid3d& a : SampleTransforms()) {
    EXPECT_NEAR_RIGID(a * a.Inverse(), Rigid3d::Identity(), 1e-12, 1e-12);
    EXPECT_NEAR_RIGID(a.Inverse() * a, Rigid3d::Identity(), 1e-12, 1e-12);
    EXPECT_NEAR_RIGID(a.Inverse().Inverse(), a, 1e-12, 1e-12);
    for (const Eigen::Vector3d& p : SamplePoints()) {
      EXPECT_LE((a.Inverse() * (a * p) - p).norm(), 1e-12);
    }
  }
}

TEST(Rigid3dTest, CompositionIsAssociativeWithApplication) {
  const std::vector<Rigid3d> transforms = SampleTransforms();
  for (const Rigid3d& a : transforms) {
    for (const Rigid3d& b : transforms) {
      const Rigid3d ab = a * b;
      EXPECT_NEAR(ab.rotation.norm(), 1.0, 1e-15);
      for (const Eigen::Vector3d& p : SamplePoints()) {
        EXPECT_LE(((a * b) * p - a * (b * p)).norm(), 1e-12) << "a: " << a << "\nb: " << b;
      }
      // Matrices compose the same way.
      EXPECT_LE((ab.ToMatrix() - a.ToMatrix() * b.ToMatrix()).cwiseAbs().maxCoeff(), 1e-12);
      for (const Rigid3d& c : transforms) {
        EXPECT_NEAR_RIGID((a * b) * c, a * (b * c), 1e-12, 1e-12);
      }
    }
  }
}

TEST(Rigid3dTest, InverseOfComposition) {
  const std::vector<Rigid3d> transforms = SampleTransforms();
  for (const Rigid3d& a : transforms) {
    for (const Rigid3d& b : transforms) {
      EXPECT_NEAR_RIGID((a * b).Inverse(), b.Inverse() * a.Inverse(), 1e-12, 1e-12);
    }
  }
}

TEST(Rigid3dTest, MatrixRoundTrip) {
  for (const Rigid3d& a : SampleTransforms()) {
    const Eigen::Matrix4d m = a.ToMatrix();
    EXPECT_EQ(m.row(3), Eigen::RowVector4d(0.0, 0.0, 0.0, 1.0));
    const Eigen::Matrix3d r = m.topLeftCorner(3, 3);
    EXPECT_LE((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-14);
    EXPECT_NEAR_RIGID(Rigid3d::FromMatrix(m), a, 1e-12, 1e-12);
    EXPECT_NEAR_RIGID(Rigid3d::FromMatrix3x4(a.ToMatrix3x4()), a, 1e-12, 1e-12);
    EXPECT_EQ(a.ToMatrix3x4(), m.topRows<3>());
    for (const Eigen::Vector3d& p : SamplePoints()) {
      const Eigen::Vector4d h = m * p.homogeneous();
      EXPECT_LE((h.head<3>() - a * p).norm(), 1e-12);
    }
  }
}

TEST(Rigid3dTest, FromMatrixOrthonormalisesANearRotation) {
  const Rigid3d a = AxisAngle(30.0, Eigen::Vector3d(1.0, 1.0, 0.0), Eigen::Vector3d(0.1, 0.2, 0.3));
  Eigen::Matrix4d m = a.ToMatrix();
  // Rounded to 6 decimals, as a text file would hold it.
  m = (m * 1e6).array().round() / 1e6;
  const Rigid3d b = Rigid3d::FromMatrix(m);
  EXPECT_NEAR(b.rotation.norm(), 1.0, 1e-15);
  const Eigen::Matrix3d r = b.rotation.toRotationMatrix();
  EXPECT_LE((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_NEAR_RIGID(b, a, 1e-4, 1e-6);
}

TEST(Rigid3dTest, FromMatrixRejectsReflection) {
  Eigen::Matrix4d reflection = Eigen::Matrix4d::Identity();
  reflection(2, 2) = -1.0;
  EXPECT_THROW(Rigid3d::FromMatrix(reflection), CheckError);
  // A rotation times a reflection is still improper.
  Eigen::Matrix4d m =
      AxisAngle(40.0, Eigen::Vector3d(0.2, 0.5, 1.0), Eigen::Vector3d::Zero()).ToMatrix();
  m.col(0) *= -1.0;
  EXPECT_THROW(Rigid3d::FromMatrix(m), CheckError);
  try {
    Rigid3d::FromMatrix(reflection);
    ADD_FAILURE() << "a reflection was accepted";
  } catch (const CheckError& error) {
    EXPECT_NE(std::string(error.what()).find("reflection"), std::string::npos) << error.what();
  }
}

TEST(Rigid3dTest, FromMatrixRejectsNonFinite) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m(1, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Rigid3d::FromMatrix(m), CheckError);
  m = Eigen::Matrix4d::Identity();
  m(0, 1) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(Rigid3d::FromMatrix(m), CheckError);
}

TEST(Rigid3dTest, XyzwRoundTrip) {
  for (const Rigid3d& a : SampleTransforms()) {
    const std::array<double, 4> q = a.RotationXyzw();
    EXPECT_EQ(q[0], a.rotation.x());
    EXPECT_EQ(q[1], a.rotation.y());
    EXPECT_EQ(q[2], a.rotation.z());
    EXPECT_EQ(q[3], a.rotation.w());
    const std::array<double, 3> t = a.TranslationArray();
    const Rigid3d b = Rigid3d::FromXyzw(q, t);
    for (int i = 0; i < 4; ++i) EXPECT_NEAR(b.RotationXyzw()[i], q[i], 1e-15);
    EXPECT_EQ(b.translation, a.translation);
    EXPECT_NEAR_RIGID(b, a, 1e-12, 0.0);
  }
  // x, y, z, w order: 90 degrees about z is (0, 0, sin 45, cos 45).
  const Rigid3d z90 = Rigid3d::FromXyzw({0.0, 0.0, std::sqrt(0.5), std::sqrt(0.5)}, {1, 2, 3});
  const Eigen::Vector3d p = z90 * Eigen::Vector3d(1.0, 0.0, 0.0);
  EXPECT_LE((p - Eigen::Vector3d(1.0, 3.0, 3.0)).norm(), 1e-15);
}

TEST(Rigid3dTest, FromXyzwNormalisesQuaternion) {
  // (0, 0, 2, 2) is 90 degrees about z with norm 2*sqrt(2).
  const Rigid3d a = Rigid3d::FromXyzw({0.0, 0.0, 2.0, 2.0}, {0.0, 0.0, 0.0});
  EXPECT_NEAR(a.rotation.norm(), 1.0, 1e-15);
  const std::array<double, 4> q = a.RotationXyzw();
  EXPECT_NEAR(q[0], 0.0, 1e-15);
  EXPECT_NEAR(q[1], 0.0, 1e-15);
  EXPECT_NEAR(q[2], std::sqrt(0.5), 1e-15);
  EXPECT_NEAR(q[3], std::sqrt(0.5), 1e-15);
  // Applying it does not scale points.
  const Eigen::Vector3d p = a * Eigen::Vector3d(1.0, 0.0, 0.0);
  EXPECT_LE((p - Eigen::Vector3d(0.0, 1.0, 0.0)).norm(), 1e-15);

  // The constructor normalises too.
  const Rigid3d b(Eigen::Quaterniond(0.5, 0.1, -0.2, 0.3), Eigen::Vector3d::Zero());
  EXPECT_NEAR(b.rotation.norm(), 1.0, 1e-15);
}

TEST(Rigid3dTest, RotationDifferenceDeg) {
  const Rigid3d a = AxisAngle(10.0, Eigen::Vector3d::UnitZ(), Eigen::Vector3d::Zero());
  EXPECT_NEAR(RotationDifferenceDeg(a, Rigid3d::Identity()), 10.0, 1e-9);
  EXPECT_NEAR(RotationDifferenceDeg(Rigid3d::Identity(), a), 10.0, 1e-9);
  EXPECT_NEAR(RotationDifferenceDeg(a, a), 0.0, 1e-12);
  // The difference does not depend on a common rotation applied to both.
  const Rigid3d c = AxisAngle(67.0, Eigen::Vector3d(1.0, -2.0, 0.5), Eigen::Vector3d(1, 2, 3));
  EXPECT_NEAR(RotationDifferenceDeg(c * a, c), 10.0, 1e-9);
  // q and -q are the same rotation.
  Rigid3d negated = a;
  negated.rotation.coeffs() *= -1.0;
  EXPECT_NEAR(RotationDifferenceDeg(negated, a), 0.0, 1e-12);
  EXPECT_NEAR(RotationDifferenceDeg(negated, Rigid3d::Identity()), 10.0, 1e-9);
  // Large angles: 170 degrees about x.
  const Rigid3d big = AxisAngle(170.0, Eigen::Vector3d::UnitX(), Eigen::Vector3d::Zero());
  EXPECT_NEAR(RotationDifferenceDeg(big, Rigid3d::Identity()), 170.0, 1e-9);
}

TEST(Rigid3dTest, TranslationDifferenceM) {
  const Rigid3d a(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1.0, 2.0, 3.0));
  const Rigid3d b = AxisAngle(30.0, Eigen::Vector3d::UnitY(), Eigen::Vector3d(1.0, 6.0, 0.0));
  EXPECT_NEAR(TranslationDifferenceM(a, b), 5.0, 1e-15);
  EXPECT_EQ(TranslationDifferenceM(a, a), 0.0);
}

TEST(Rigid3dTest, RejectsNonFiniteInput) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_THROW(Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(nan, 0.0, 0.0)), CheckError);
  EXPECT_THROW(Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.0, inf, 0.0)), CheckError);
  EXPECT_THROW(Rigid3d::FromXyzw({0.0, 0.0, 0.0, 1.0}, {0.0, 0.0, nan}), CheckError);
  EXPECT_THROW(Rigid3d::FromXyzw({nan, 0.0, 0.0, 1.0}, {0.0, 0.0, 0.0}), CheckError);
  EXPECT_THROW(Rigid3d::FromXyzw({0.0, inf, 0.0, 1.0}, {0.0, 0.0, 0.0}), CheckError);
  EXPECT_THROW(Rigid3d::FromXyzw({0.0, 0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}), CheckError);
  try {
    Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(nan, 0.0, 0.0));
    ADD_FAILURE() << "a NaN translation was accepted";
  } catch (const CheckError& error) {
    EXPECT_NE(std::string(error.what()).find("translation"), std::string::npos) << error.what();
  }
}

TEST(Rigid3dTest, NearRigidHelperReportsDifferences) {
  const Rigid3d a = AxisAngle(10.0, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.0, 0.0, 0.0));
  const Rigid3d b(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.0, 0.0, 0.01));
  EXPECT_TRUE(NearRigid(a, b, 10.0 + 1e-9, 0.01 + 1e-12));
  EXPECT_FALSE(NearRigid(a, b, 9.9, 1.0));
  EXPECT_FALSE(NearRigid(a, b, 11.0, 0.009));
  const std::string message = NearRigid(a, b, 1.0, 1.0).message();
  EXPECT_NE(message.find("rotation differs by 10"), std::string::npos) << message;
}

TEST(Rigid3dTest, Printing) {
  std::ostringstream out;
  out << Rigid3d::FromXyzw({0.0, 0.0, 0.0, 1.0}, {1.0, 2.0, 3.0});
  EXPECT_EQ(out.str(), "rotation_xyzw=[0, 0, 0, 1] translation_m=[1, 2, 3]");
}

}  // namespace
}  // namespace pairdepth
