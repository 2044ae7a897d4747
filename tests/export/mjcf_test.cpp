// MJCF output (kx/export/mjcf.h) loaded by MuJoCo itself: no error or warning, no contact in the pose as
// given, a simulated second under gravity without NaN or a body flying off, and each joint's qpos moving
// its body about (or along) kinex's axis.
//
// Tolerances: MuJoCo composes body poses in double from positions printed as shortest round-trip
// doubles, so poses agree with the model to ~1e-15 m; 1e-9 m and 1e-9 in rotation-matrix entries leave
// room for the quaternion arithmetic. "Flying off": a body may slide at most to its travel's end (the
// tree bounds every slide by the assembly's bounding-box diagonal D) and turn about axes within the
// assembly, so every body stays within 3 D of where it started; a diverging simulation leaves that at once.

#include "cases.h"
#include "kx/export/mjcf.h"
#include "kx/export/tree.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <mujoco/mujoco.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

std::vector<std::string>& mujoco_warnings() {
  static std::vector<std::string> w;
  return w;
}
void on_warning(const char* msg) { mujoco_warnings().emplace_back(msg); }

struct Loaded {
  mjModel* m = nullptr;
  mjData* d = nullptr;
  std::string error;
  Loaded() = default;
  Loaded(const Loaded&) = delete;
  Loaded& operator=(const Loaded&) = delete;
  ~Loaded() {
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
  }
};

void load(const std::string& path, Loaded& l) {
  mju_user_warning = on_warning;
  mujoco_warnings().clear();
  char err[2000] = "";
  l.m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
  l.error = err;
  if (l.m) l.d = mj_makeData(l.m);
}

double diagonal_m(const kx::RobotTree& t) {
  Vec3 lo = Vec3::Constant(INFINITY), hi = -lo;
  for (const kx::TreeLink& l : t.links)
    if (l.F.rows() > 0) {
      lo = lo.cwiseMin(l.V.colwise().minCoeff().transpose() + l.origin);
      hi = hi.cwiseMax(l.V.colwise().maxCoeff().transpose() + l.origin);
    }
  return (hi - lo).norm();
}

const kx::TreeLink& link_named(const kx::RobotTree& t, const std::string& name) {
  for (const kx::TreeLink& l : t.links)
    if (l.name == name) return l;
  ADD_FAILURE() << "no link " << name;
  return t.links[0];
}

Vec3 body_pos(const Loaded& l, int b) { return Vec3(l.d->xpos[3 * b], l.d->xpos[3 * b + 1], l.d->xpos[3 * b + 2]); }
Mat3 body_rot(const Loaded& l, int b) {
  Mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) r(i, k) = l.d->xmat[9 * b + 3 * i + k];
  return r;
}

TEST(Mjcf, LoadsWithoutWarningHasNoContactAtRestAndStepsASecond) {
  for (const kxt::ExportCase& c : kxt::export_cases()) {
    SCOPED_TRACE(c.name);
    const kx::RobotTree t = kx::build_robot_tree(c.model, c.assembly);
    kxt::TempDir tmp;
    const std::string path = tmp.file("model.xml");
    kx::write_mjcf(t, path);
    Loaded l;
    load(path, l);
    ASSERT_NE(l.m, nullptr) << l.error;
    EXPECT_EQ(l.error, "");
    EXPECT_TRUE(mujoco_warnings().empty()) << mujoco_warnings().front();
    // Bodies: the world and one per link; joints: one per degree of freedom.
    EXPECT_EQ(l.m->nbody, static_cast<int>(t.links.size()));
    int dofs = 0;
    for (const kx::TreeJoint& j : t.joints)
      dofs += j.kind == kx::TreeJointKind::Fixed ? 0 : j.kind == kx::TreeJointKind::Cylindrical ? 2 : j.kind == kx::TreeJointKind::Planar ? 3 : j.kind == kx::TreeJointKind::Spherical ? 3 : 1;
    EXPECT_EQ(l.m->nv, dofs);
    EXPECT_EQ(l.m->nexclude, static_cast<int>(t.neighbours.size()));
    // Mass and inertia are the tree's (MuJoCo keeps them in the principal frame: compare the sums).
    for (std::size_t i = 1; i < t.links.size(); ++i) {
      const kx::TreeLink& tl = t.links[i];
      const int b = mj_name2id(l.m, mjOBJ_BODY, tl.name.c_str());
      ASSERT_GE(b, 1) << tl.name;
      EXPECT_NEAR(l.m->body_mass[b], tl.inertial.mass, 1e-12 * tl.inertial.mass) << tl.name;
      const double trace = l.m->body_inertia[3 * b] + l.m->body_inertia[3 * b + 1] + l.m->body_inertia[3 * b + 2];
      EXPECT_NEAR(trace, tl.inertial.inertia.trace(), 1e-9 * trace) << tl.name;
    }
    mj_forward(l.m, l.d);
    EXPECT_EQ(l.d->ncon, 0) << "touching neighbours collide in the pose as given";
    std::vector<Vec3> start(static_cast<std::size_t>(l.m->nbody));
    for (int b = 0; b < l.m->nbody; ++b) start[static_cast<std::size_t>(b)] = body_pos(l, b);
    const int steps = static_cast<int>(std::lround(1.0 / l.m->opt.timestep));
    for (int s = 0; s < steps; ++s) mj_step(l.m, l.d);
    EXPECT_NEAR(l.d->time, 1.0, 1e-9);
    for (int i = 0; i < l.m->nq; ++i) ASSERT_TRUE(std::isfinite(l.d->qpos[i])) << i;
    for (int i = 0; i < l.m->nv; ++i) ASSERT_TRUE(std::isfinite(l.d->qvel[i])) << i;
    for (int w = 0; w < mjNWARNING; ++w) EXPECT_EQ(l.d->warning[w].number, 0) << "MuJoCo warning " << w;
    const double D = diagonal_m(t);
    for (int b = 1; b < l.m->nbody; ++b)
      EXPECT_LT((body_pos(l, b) - start[static_cast<std::size_t>(b)]).norm(), 3 * D) << mj_id2name(l.m, mjOBJ_BODY, b);
    EXPECT_TRUE(mujoco_warnings().empty()) << mujoco_warnings().front();
  }
}

TEST(Mjcf, EachJointsQposTurnsOrSlidesItsBodyAboutKinexsAxis) {
  std::size_t checked = 0;
  for (const kxt::ExportCase& c : kxt::export_cases()) {
    SCOPED_TRACE(c.name);
    const kx::RobotTree t = kx::build_robot_tree(c.model, c.assembly);
    kxt::TempDir tmp;
    const std::string path = tmp.file("model.xml");
    kx::write_mjcf(t, path);
    Loaded l;
    load(path, l);
    ASSERT_NE(l.m, nullptr) << l.error;
    const double s = t.scale;
    for (const kx::ModelJoint& mj : c.model.joints) {
      SCOPED_TRACE(mj.name);
      const int body = mj_name2id(l.m, mjOBJ_BODY, mj.child.c_str());
      ASSERT_GE(body, 1);
      const Vec3 p = mj.point * s;  // the axis point, metres, input frame
      const Vec3 a = mj.direction.normalized();
      // Each degree of freedom of the joint alone, the others and every other joint at 0.
      struct Dof {
        std::string name;
        bool turn;
        Vec3 axis;
      };
      std::vector<Dof> dofs;
      if (mj.type == kx::JointType::Revolute) dofs = {{mj.name, true, a}};
      else if (mj.type == kx::JointType::Prismatic) dofs = {{mj.name, false, a}};
      else if (mj.type == kx::JointType::Cylindrical) dofs = {{mj.name + "__slide", false, a}, {mj.name + "__turn", true, a}};
      else if (mj.type == kx::JointType::Spherical) dofs = {{mj.name, true, Vec3(1, 2, 2).normalized()}};
      else dofs = {{mj.name + "__turn", true, a}};
      for (const Dof& dof : dofs) {
        const int jid = mj_name2id(l.m, mjOBJ_JOINT, dof.name.c_str());
        ASSERT_GE(jid, 0) << dof.name;
        EXPECT_EQ(l.m->jnt_bodyid[jid], body);
        mj_resetData(l.m, l.d);
        const int adr = l.m->jnt_qposadr[jid];
        double q = 0;
        if (l.m->jnt_type[jid] == mjJNT_BALL) {
          q = 0.8;
          const Eigen::Quaterniond r(Eigen::AngleAxisd(q, dof.axis));
          l.d->qpos[adr] = r.w(), l.d->qpos[adr + 1] = r.x(), l.d->qpos[adr + 2] = r.y(), l.d->qpos[adr + 3] = r.z();
        } else {
          const bool limited = l.m->jnt_limited[jid];
          const double lo = l.m->jnt_range[2 * jid], hi = l.m->jnt_range[2 * jid + 1];
          q = limited ? lo + 0.7 * (hi - lo) : 0.8;
          if (q == 0) q = limited ? lo + 0.3 * (hi - lo) : 0.8;
          l.d->qpos[adr] = q;
        }
        mj_kinematics(l.m, l.d);
        const Mat3 R = dof.turn ? Mat3(Eigen::AngleAxisd(q, dof.axis)) : Mat3::Identity();
        const Vec3 origin = dof.turn ? p : Vec3(p + q * dof.axis);
        EXPECT_LT((body_pos(l, body) - origin).norm(), 1e-9) << dof.name << " q=" << q;
        EXPECT_LT((body_rot(l, body) - R).cwiseAbs().maxCoeff(), 1e-9) << dof.name << " q=" << q;
        // The centre of mass, off the axis, goes round the axis (or along it) with the body.
        const int b = body;
        const Vec3 com(l.d->xipos[3 * b], l.d->xipos[3 * b + 1], l.d->xipos[3 * b + 2]);
        const kx::TreeLink& tl = link_named(t, mj.child);
        const Vec3 rest = tl.origin + tl.inertial.com;
        const Vec3 want = dof.turn ? Vec3(p + R * (rest - p)) : Vec3(rest + q * dof.axis);
        EXPECT_LT((com - want).norm(), 1e-9) << dof.name;
        ++checked;
      }
    }
  }
  EXPECT_GE(checked, 20u);  // every kind's joints, the fixture's five, the ball and the planar turn
}

TEST(Mjcf, OddNamesAndAFlatPartStillLoad) {
  // Names MuJoCo gives meaning to or that XML must escape, and a part with no volume (a sheet).
  kx::Assembly a;
  kx::Model m;
  const std::vector<std::string> names = {"world", "a<b>&\"c'", "sheet", "x y"};
  for (std::size_t i = 0; i < names.size(); ++i) {
    a.parts.push_back(kxt::cube(names[i], 10, Vec3(20.0 * static_cast<double>(i), 0, 0)));
    a.reports.emplace_back();
    m.links.push_back({names[i], {names[i]}});
  }
  a.parts[2].V.col(2) *= 0;  // flat
  m.roots = {"world"};
  m.joints.push_back(kxt::joint_of("world", kx::JointType::Revolute, "world", "a<b>&\"c'", {15, 0, 0}, {0, 0, 1}));
  m.joints.push_back(kxt::joint_of("j", kx::JointType::Revolute, "a<b>&\"c'", "sheet", {35, 0, 0}, {0, 1, 0}));
  m.joints.push_back(kxt::joint_of("k", kx::JointType::Prismatic, "sheet", "x y", {55, 0, 0}, {1, 0, 0}));
  const kx::RobotTree t = kx::build_robot_tree(m, a);
  kxt::TempDir tmp;
  const std::string path = tmp.file("odd.xml");
  const kx::ExportResult r = kx::write_mjcf(t, path);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("link 'sheet': its mesh is flat"), std::string::npos) << r.warnings[0];
  Loaded l;
  load(path, l);
  ASSERT_NE(l.m, nullptr) << l.error;
  EXPECT_TRUE(mujoco_warnings().empty()) << mujoco_warnings().front();
  EXPECT_EQ(l.m->nbody, 5);
  EXPECT_GE(mj_name2id(l.m, mjOBJ_BODY, "kx_world"), 1);
  EXPECT_EQ(l.m->geom_type[mj_name2id(l.m, mjOBJ_GEOM, "sheet")], mjGEOM_BOX);
  EXPECT_GE(mj_name2id(l.m, mjOBJ_BODY, "a<b>&\"c'"), 1);
  EXPECT_GE(mj_name2id(l.m, mjOBJ_BODY, "x y"), 1);
  for (int s = 0; s < 100; ++s) mj_step(l.m, l.d);
  for (int i = 0; i < l.m->nq; ++i) EXPECT_TRUE(std::isfinite(l.d->qpos[i]));
}

TEST(Mjcf, RealFlatHingeFromTheCommandLineLoadsAndSteps) {
  const std::string shared = kxt::shared_dir();
  const std::string input = shared + "/data/real/nop_flat_hinge/clearance_0mm";
  if (shared.empty() || !fs::is_directory(input)) GTEST_SKIP() << "../shared/data/real not present";
  kxt::TempDir tmp;
  const std::string path = tmp.file("model.xml");
  const kxt::Run r = kxt::run_kinex({"extract", input, "-o", path});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::is_directory(tmp.file("model_meshes")));
  Loaded l;
  load(path, l);
  ASSERT_NE(l.m, nullptr) << l.error;
  EXPECT_TRUE(mujoco_warnings().empty());
  ASSERT_EQ(l.m->njnt, 1);
  EXPECT_EQ(l.m->jnt_type[0], mjJNT_HINGE);
  // The README's truth: about (1, 0, 0) through (0, -3.5, 3.5) mm.
  const Vec3 axis(l.m->jnt_axis[0], l.m->jnt_axis[1], l.m->jnt_axis[2]);
  EXPECT_GT(std::abs(axis.x()), std::cos(0.1 * M_PI / 180));
  mj_forward(l.m, l.d);
  EXPECT_EQ(l.d->ncon, 0);
  for (int s = 0; s < 500; ++s) mj_step(l.m, l.d);
  for (int i = 0; i < l.m->nq; ++i) EXPECT_TRUE(std::isfinite(l.d->qpos[i]));
  for (int w = 0; w < mjNWARNING; ++w) EXPECT_EQ(l.d->warning[w].number, 0) << w;
}

}  // namespace
