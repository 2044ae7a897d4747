// STEP input: assemblies written here through OpenCASCADE's own writer (analytic solids from BRepPrimAPI,
// placed by XCAF instances, named, in mm, m and inch) and read back through kinex's reader: the tree, the
// names, the units, the tessellation's chordal deviation, the face of every triangle, and extraction with
// the exact B-rep axes.
#include "kx/core/files.h"
#include "kx/fit/extract.h"
#include "kx/gpu/geometry.h"
#include "kx/mesh/io.h"
#include "kx/model/model.h"
#include "step_write.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <BRepPrimAPI_MakeCone.hxx>
#include <BRepPrimAPI_MakeSphere.hxx>
#include <BRepPrimAPI_MakeTorus.hxx>
#include <BRep_Builder.hxx>
#include <TopoDS_Compound.hxx>

#include <Eigen/Geometry>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <future>
#include <thread>
#include <cstring>
#include <filesystem>
#include <map>
#include <numbers>
#include <random>
#include <regex>
#include <set>

namespace fs = std::filesystem;

namespace {

using kxt::step::Inst;
using kxt::step::Product;
using kxt::step::random_pose;
using kxt::step::translation;
using kxt::step::write_step;
using kxt::step::zcyl;
using kxt::step::cylindrical_mechanism;
using kxt::step::revolute_mechanism;
using kxt::step::ring_mechanism;

constexpr double kDeg = 180 / std::numbers::pi;

Eigen::Vector3d apply(const gp_Trsf& t, const Eigen::Vector3d& p) {
  gp_Pnt q(p.x(), p.y(), p.z());
  q.Transform(t);
  return {q.X(), q.Y(), q.Z()};
}
Eigen::Vector3d apply_dir(const gp_Trsf& t, const Eigen::Vector3d& d) {
  gp_Dir q(d.x(), d.y(), d.z());
  q.Transform(t);
  return {q.X(), q.Y(), q.Z()};
}

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d u = a.normalized(), v = b.normalized();  // atan2: exact for small angles too, unlike acos
  return std::atan2(u.cross(v).norm(), std::abs(u.dot(v))) * kDeg;
}
double line_offset(const kx::ModelJoint& j, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = j.direction.normalized(), v = p - j.point;
  return (v - v.dot(d) * d).norm();
}

kx::Assembly read(const std::string& path, double tolerance = 0, const std::string& units = "") {
  kx::ReadOptions o;
  o.units = units;
  o.tolerance = tolerance;
  return kx::read_assembly(path, o);
}

// The same assembly stated in mm, m and inch. OpenCASCADE's writer scales what it writes by unit factors it
// keeps process-wide (they change with every transfer), so the file is written once in mm and its unit
// entities are rewritten as a CAD system states m (SI_UNIT($,.METRE.)) and inch (CONVERSION_BASED_UNIT).
std::string restate_unit(const std::string& mm_text, const std::string& unit) {
  if (unit == "MM") return mm_text;
  if (unit == "M") return std::regex_replace(mm_text, std::regex(R"(SI_UNIT\(\.MILLI\.,\.METRE\.\))"), "SI_UNIT($,.METRE.)");
  const std::regex mm_unit(R"(#(\d+) = \( LENGTH_UNIT\(\) NAMED_UNIT\(\*\) SI_UNIT\(\.MILLI\.,\.METRE\.\) \);)");
  std::string out, extra;
  int next = 100000;
  auto it = std::sregex_iterator(mm_text.begin(), mm_text.end(), mm_unit);
  std::size_t at = 0;
  for (; it != std::sregex_iterator(); ++it) {
    const int e = next++, m = next++, mm = next++;
    auto id = [](const std::string& n) { return std::string("#").append(n); };
    out += mm_text.substr(at, static_cast<std::size_t>(it->position()) - at);
    out.append(id((*it)[1].str())).append(" = ( CONVERSION_BASED_UNIT('INCH',").append(id(std::to_string(m))).append(") LENGTH_UNIT() NAMED_UNIT(");
    out.append(id(std::to_string(e))).append(") );");
    extra.append(id(std::to_string(e))).append(" = DIMENSIONAL_EXPONENTS(1.,0.,0.,0.,0.,0.,0.);\n");
    extra.append(id(std::to_string(m))).append(" = LENGTH_MEASURE_WITH_UNIT(25.4,").append(id(std::to_string(mm))).append(");\n");
    extra.append(id(std::to_string(mm))).append(" = ( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) );\n");
    at = static_cast<std::size_t>(it->position() + it->length());
  }
  out += mm_text.substr(at);
  const std::size_t end = out.rfind("ENDSEC;");  // the DATA section's end
  return out.insert(end, extra);
}

TEST(Step, UnitsAreTheFilesOwnAndNothingIsScaled) {
  kxt::TempDir d;
  const std::string mm = d.file("box_MM.step");
  write_step(mm, {{"box", BRepPrimAPI_MakeBox(10, 20, 30).Shape()}}, {{0, "a", translation(0, 0, 0)}, {0, "b", translation(100, 0, 0)}}, "MM");
  const std::string mm_text = kxt::read_text(mm);
  ASSERT_NE(mm_text.find("(100.,0.,0.)"), std::string::npos) << "the placement is not written as given";
  for (const auto& [unit, name, marker] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"MM", "mm", "SI_UNIT(.MILLI.,.METRE.)"}, {"M", "m", "SI_UNIT($,.METRE.)"}, {"INCH", "in", "CONVERSION_BASED_UNIT('INCH'"}}) {
    SCOPED_TRACE(unit);
    const std::string f = d.file("box_" + unit + ".stp");
    kxt::write_text(f, restate_unit(mm_text, unit));
    ASSERT_NE(kxt::read_text(f).find(marker), std::string::npos) << "the file does not state " << unit;
    const kx::Assembly a = read(f);
    EXPECT_EQ(a.units, name);
    ASSERT_EQ(a.parts.size(), 2u);
    const kx::Bounds b = kx::bounds(a);
    EXPECT_NEAR(b.lo.x(), 0, 1e-9);
    EXPECT_NEAR(b.hi.x(), 110, 1e-9);  // the second box at x = 100, 10 wide: no unit conversion
    EXPECT_NEAR(b.hi.y(), 20, 1e-9);
    EXPECT_NEAR(b.hi.z(), 30, 1e-9);
    for (const auto& w : a.warnings) ADD_FAILURE() << "unexpected warning: " << w;
    // A stated unit that differs is a warning, and the file's unit stays.
    const kx::Assembly s = read(f, 0, name == "mm" ? "in" : "mm");
    EXPECT_EQ(s.units, name);
    ASSERT_EQ(s.warnings.size(), 1u);
    EXPECT_NE(s.warnings[0].find("length unit is " + name + "; --units " + (name == "mm" ? "in" : "mm") + " ignored"), std::string::npos)
        << s.warnings[0];
  }
}

TEST(Step, PartsAreSolidInstancesWithPlacementsAndSafeUniqueNames) {
  kxt::TempDir d;
  const std::string f = d.file("names.step");
  const std::vector<Product> products = {{"../../etc/passwd", BRepPrimAPI_MakeBox(5, 5, 5).Shape()},
                                         {"Müller Teil; rm -rf *", BRepPrimAPI_MakeBox(3, 3, 3).Shape()},
                                         {"plain", BRepPrimAPI_MakeBox(2, 2, 2).Shape()}};
  const std::vector<Inst> insts = {{0, "", translation(0, 0, 0)},          {0, "", translation(20, 0, 0)},
                                   {1, "inst\t\"1\"\n", translation(40, 0, 0)}, {2, "same", translation(60, 0, 0)},
                                   {2, "same", translation(80, 0, 0)},      {2, ".hidden", translation(100, 0, 0)}};
  const gp_Trsf sub = translation(0, 0, 1000);
  write_step(f, products, insts, "MM", "top", &sub);
  const kx::Assembly a = read(f);
  ASSERT_EQ(a.parts.size(), insts.size());
  std::set<std::string> names;
  for (std::size_t i = 0; i < a.parts.size(); ++i) {
    const kx::Part& p = a.parts[i];
    SCOPED_TRACE(p.name);
    EXPECT_TRUE(names.insert(p.name).second) << "name used twice";
    EXPECT_FALSE(p.name.empty());
    EXPECT_NE(p.name.front(), '.');
    for (char c : p.name) EXPECT_TRUE(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.') << "'" << c << "'";
    EXPECT_NE(p.name, "..");
    for (unsigned char c : p.source) EXPECT_TRUE(c >= 0x20 && c < 0x7f) << "source holds byte " << int(c);
    EXPECT_EQ(p.source.rfind(f + "#sub:1/", 0), 0u) << p.source;
    // Placements applied: the sub-assembly's 1000 in z and each instance's x.
    const kx::Bounds b = kx::bounds(kx::Assembly{"", "mm", {p}, {}, {}});
    EXPECT_NEAR(b.lo.z(), 1000, 1e-9);
    EXPECT_NEAR(b.lo.x(), 20.0 * static_cast<double>(i), 1e-9);
    EXPECT_TRUE(a.reports[i].closed());
    EXPECT_EQ(p.brep_faces.size(), 6u);  // a box: six plane faces, every triangle on one of them
    EXPECT_EQ(p.face_of_triangle.size(), static_cast<std::size_t>(p.F.rows()));
  }
  // Unnamed instances take their product's name; the path starts at the sub-assembly's instance.
  EXPECT_EQ(a.parts[0].name, "sub_1..._.._etc_passwd");
  EXPECT_EQ(a.parts[1].name, "sub_1..._.._etc_passwd_2");
  EXPECT_EQ(a.parts[5].name, "sub_1..hidden");
  EXPECT_EQ(a.parts[3].name, "sub_1.same");
  EXPECT_EQ(a.parts[4].name, "sub_1.same_2");
}

TEST(Step, TessellationDeviationIsAQuarterOfTheToleranceAndTrianglesKnowTheirFaces) {
  kxt::TempDir d;
  const std::string f = d.file("cyl.step");
  const double r = 7.5;
  write_step(f, {{"pin", zcyl(r, 0, 40)}}, {{0, "pin:1", translation(0, 0, 0)}}, "MM");
  for (double tol : {0.0, 0.01, 0.002}) {
    SCOPED_TRACE(tol);
    const kx::Assembly a = read(f, tol);
    ASSERT_EQ(a.parts.size(), 1u);
    const kx::Part& p = a.parts[0];
    const double used = tol > 0 ? tol : 2e-4 * std::sqrt(15 * 15 * 2 + 40 * 40);
    ASSERT_EQ(p.brep_faces.size(), 3u);
    double worst = 0;
    std::size_t on_cylinder = 0;
    for (Eigen::Index t = 0; t < p.F.rows(); ++t) {
      const kx::BrepFace& bf = p.brep_faces[static_cast<std::size_t>(p.face_of_triangle[static_cast<std::size_t>(t)])];
      const Eigen::Vector3d c = (p.V.row(p.F(t, 0)) + p.V.row(p.F(t, 1)) + p.V.row(p.F(t, 2))).transpose() / 3;
      if (bf.kind == kx::BrepFace::Kind::Cylinder) {
        ++on_cylinder;
        EXPECT_NEAR(bf.radius, r, 1e-12);
        EXPECT_LT(angle_deg(bf.direction, {0, 0, 1}), 1e-12);
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(p.V.row(p.F(t, k)).head<2>().norm(), r, 1e-9);  // vertices on the surface
        worst = std::max(worst, r - c.head<2>().norm());  // the chord's sag at the centroid
      } else {
        ASSERT_EQ(bf.kind, kx::BrepFace::Kind::Plane);
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(std::abs(p.V(p.F(t, k), 2) - 20), 20, 1e-9);  // on a cap
        ASSERT_EQ(bf.circles.size(), 1u);
        EXPECT_NEAR(bf.circles[0].radius, r, 1e-12);
      }
    }
    EXPECT_GT(on_cylinder, 20u);
    EXPECT_LE(worst, used / 4);
    EXPECT_GT(worst, used / 40);  // no finer than needed (a deviation far below the bound would cost triangles)
    std::printf("tolerance %.4g: %ld triangles, worst sag %.3g (bound %.3g)\n", used, static_cast<long>(p.F.rows()), worst, used / 4);
  }
}

struct Case {
  std::string name;
  std::vector<Product> products;
  std::vector<std::string> instance_names;
  kx::JointType type;
  std::string cue;
  double radius;
};

// The mechanisms written as STEP in random poses, nested one level, and extracted: the type, the exact
// B-rep cue, the axis to 1e-6 degrees and 1e-6 mm of the truth, the mesh fit as the cross-check.
TEST(Step, MechanismsReadBackWithExactBrepAxes) {
  kxt::TempDir d;
  std::mt19937 rng(7);
  const std::vector<Case> cases = {
      {"revolute", revolute_mechanism(5.5, 34, 36, 15), {"bracket:1", "shaft:1"}, kx::JointType::Revolute, "brep_cylinder", 5.5},
      {"cylindrical", cylindrical_mechanism(6, 42), {"tube:1", "rod:1"}, kx::JointType::Cylindrical, "brep_cylinder", 6},
      {"ring", ring_mechanism(12), {"plate:1", "horn:1"}, kx::JointType::Revolute, "brep_circle", 12},
  };
  double worst_deg = 0, worst_mm = 0, worst_agree = 0, mesh_deg = 0, mesh_mm = 0;
  for (const Case& c : cases)
    for (int pose = 0; pose < 2; ++pose) {
      SCOPED_TRACE(c.name + " pose " + std::to_string(pose));
      const gp_Trsf sub = random_pose(rng, 200), inner = random_pose(rng, 50);
      const std::string f = d.file(c.name + std::to_string(pose) + ".stp");
      write_step(f, c.products, {{0, c.instance_names[0], inner}, {1, c.instance_names[1], inner}}, "MM", "top", &sub);
      const kx::Assembly a = read(f);
      ASSERT_EQ(a.parts.size(), 2u);
      kx::fit::ExtractOptions opt;
      opt.limits = false;
      const auto r = kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
      ASSERT_EQ(r.model.joints.size(), 1u) << kx::joint_table(r.model);
      const kx::ModelJoint& j = r.model.joints[0];
      EXPECT_EQ(j.type, c.type) << j.reason;
      EXPECT_EQ(j.axis_cue, c.cue) << j.reason;
      EXPECT_EQ(j.parent, "sub_1." + c.instance_names[0].substr(0, c.instance_names[0].find(':')) + "_1");
      gp_Trsf placed = sub;
      placed.Multiply(inner);
      const Eigen::Vector3d tp = apply(placed, {0, 0, 0}), td = apply_dir(placed, {0, 0, 1});
      const double deg = angle_deg(j.direction, td), mm = line_offset(j, tp);
      EXPECT_LT(deg, 1e-6);
      EXPECT_LT(mm, 1e-6);
      ASSERT_TRUE(j.radius.has_value());
      EXPECT_NEAR(*j.radius, c.radius, 1e-9);
      // The mesh fit agreed (the cross-check): within a degree on a tessellation at a quarter tolerance.
      ASSERT_TRUE(j.cue_agreement_deg.has_value());
      EXPECT_LT(*j.cue_agreement_deg, 1.0);
      worst_deg = std::max(worst_deg, deg);
      worst_mm = std::max(worst_mm, mm);
      worst_agree = std::max(worst_agree, *j.cue_agreement_deg);
      // The same tessellation without its faces: the mesh fit alone, as a mesh file would give it.
      kx::Assembly bare = a;
      for (auto& p : bare.parts) p.face_of_triangle.clear(), p.brep_faces.clear();
      const auto m = kx::gpu::extract(bare, opt, kx::gpu::Backend::Cpu);
      ASSERT_EQ(m.model.joints.size(), 1u) << kx::joint_table(m.model);
      const kx::ModelJoint& mj = m.model.joints[0];
      EXPECT_EQ(mj.type, c.type);
      EXPECT_EQ(mj.axis_cue.rfind("brep", 0), std::string::npos) << mj.axis_cue;
      EXPECT_NEAR(angle_deg(mj.direction, j.direction), *j.cue_agreement_deg, 1e-9);  // what the cross-check reported
      mesh_deg = std::max(mesh_deg, angle_deg(mj.direction, td));
      mesh_mm = std::max(mesh_mm, line_offset(mj, tp));
    }
  std::printf("STEP mechanisms, B-rep cues: worst axis angle %.3g degrees, worst axis offset %.3g mm; the mesh fit alone: %.3g degrees, %.3g mm "
              "(cue_agreement_deg at most %.3g)\n",
              worst_deg, worst_mm, mesh_deg, mesh_mm, worst_agree);
}

// Ten thousand instances of one product: refused before the transfer, with the file named, nothing written.
TEST(Step, TenThousandInstancesAreRefused) {
  kxt::TempDir d;
  const std::string f = d.file("many.step");
  std::vector<Inst> insts;
  for (int i = 0; i < 10000; ++i) insts.push_back({0, "", translation(2.0 * (i % 100), 2.0 * (i / 100), 0)});
  write_step(f, {{"bolt", BRepPrimAPI_MakeBox(1, 1, 1).Shape()}}, insts, "MM");
  const std::string out = d.file("m.json");
  const kxt::Run r = kxt::run_kinex({"extract", f, "-o", out, "--backend", "cpu"});
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_NE(r.err.find("kinex: error: " + f + ": 10000 instances in the assembly tree, more than the 5000 parts kinex reads"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(out));
}

// The command line end to end on the example hinge: extract (JSON, URDF), contacts, batch (named after the
// file's stem) and info all read the STEP file; the axis is the instance transform's.
TEST(Step, CommandLineReadsStepEverywhere) {
  const std::string hinge = std::string(KINEX_SOURCE_DIR) + "/examples/step/hinge.step";
  kxt::TempDir d;
  gp_Trsf pose;  // as examples/step/hinge.step was written: about (1, 2, 3) by 0.7 rad, then moved to (120, -40, 35)
  pose.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(1, 2, 3)), 0.7);
  pose.SetTranslationPart(gp_Vec(120, -40, 35));
  const Eigen::Vector3d td = apply_dir(pose, {0, 0, 1}), tp = apply(pose, {0, 0, 0});

  const kxt::Run e = kxt::run_kinex({"extract", hinge, "-o", d.file("m.json"), "--backend", "cpu"});
  ASSERT_EQ(e.code, 0) << e.err;
  EXPECT_TRUE(e.out.empty());
  EXPECT_EQ(e.err.find("warning"), std::string::npos) << e.err;
  const kx::Model m = kx::model_from_json(kxt::read_text(d.file("m.json")), "m.json");
  EXPECT_EQ(m.units, "mm");
  ASSERT_EQ(m.joints.size(), 1u);
  EXPECT_EQ(m.joints[0].type, kx::JointType::Revolute);
  EXPECT_EQ(m.joints[0].axis_cue, "brep_cylinder");
  EXPECT_LT(angle_deg(m.joints[0].direction, td), 1e-6);
  EXPECT_LT(line_offset(m.joints[0], tp), 1e-6);

  const kxt::Run u = kxt::run_kinex({"extract", hinge, "-o", d.file("hinge.urdf"), "--backend", "cpu", "--units", "m"});
  ASSERT_EQ(u.code, 0) << u.err;
  EXPECT_NE(u.err.find("the STEP file's length unit is mm; --units m ignored"), std::string::npos) << u.err;
  EXPECT_TRUE(fs::exists(d.file("hinge.urdf")));

  const kxt::Run c = kxt::run_kinex({"contacts", hinge, "--backend", "cpu"});
  ASSERT_EQ(c.code, 0) << c.err;
  EXPECT_NE(c.out.find("2 parts, tolerance"), std::string::npos) << c.out;
  EXPECT_NE(c.out.find("1 touching pairs"), std::string::npos) << c.out;

  const kxt::Run i = kxt::run_kinex({"info", hinge});
  ASSERT_EQ(i.code, 0) << i.err;
  EXPECT_NE(i.out.find("shaft_1"), std::string::npos) << i.out;
  EXPECT_NE(i.out.find("faces: 6 plane 5 cylinder"), std::string::npos) << i.out;

  const kxt::Run b = kxt::run_kinex({"batch", hinge, "-o", d.file("out"), "--backend", "cpu", "-q"});
  ASSERT_EQ(b.code, 0) << b.err;
  ASSERT_TRUE(fs::exists(d.file("out/hinge/model.json"))) << b.err;
  const kx::Model bm = kx::model_from_json(kxt::read_text(d.file("out/hinge/model.json")), "model.json");
  ASSERT_EQ(bm.joints.size(), 1u);
  EXPECT_EQ(bm.joints[0].axis_cue, "brep_cylinder");

  const kxt::Run x = kxt::run_kinex({"explain", hinge, "bracket_1", "shaft_1", "--backend", "cpu"});
  ASSERT_EQ(x.code, 0) << x.err;
  EXPECT_NE(x.out.find("verdict: revolute joint bracket_1__shaft_1"), std::string::npos) << x.out;
  EXPECT_NE(x.out.find("cue brep_cylinder"), std::string::npos) << x.out;
}

// A file on which OpenCASCADE's transfer itself dies (found by fuzz_step: an oriented edge whose edge is
// itself, recursed into until the stack ends): the reader's child process dies, kinex says so.
TEST(Step, ReaderThatDiesIsBadInputNotACrash) {
  const std::string f = std::string(KINEX_SOURCE_DIR) + "/tests/mesh/data/step_edge_cycle.step";
  try {
    (void)read(f);
    ADD_FAILURE() << "read";
  } catch (const kx::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(f + ": malformed STEP data (OpenCASCADE's reader died on it with signal "), std::string::npos) << e.what();
  }
  kxt::TempDir d;
  const kxt::Run r = kxt::run_kinex({"extract", f, "-o", d.file("m.json"), "--backend", "cpu"});
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_FALSE(fs::exists(d.file("m.json")));
}

// The reader's child while another thread of the reading process is in the C library's exit-handler list
// (as the OpenCL driver is while it loads, which kinex starts beside the reading): a child forked from this
// process would inherit that lock and hang on OpenCASCADE's first exit handler; the reader's runs in a
// fresh program. Twenty reads, each well within a minute (a hang lasts until the 330 s guard).
TEST(Step, ReadsWhileAnotherThreadRegistersExitHandlers) {
  const std::string f = std::string(KINEX_SOURCE_DIR) + "/tests/corpus/step_two_parts.step";
  std::atomic<bool> stop{false};
  std::thread busy([&] {
    for (int k = 0; k < 1000000 && !stop.load(); ++k) std::atexit(+[] {});
  });
  for (int k = 0; k < 20; ++k) {
    auto got = std::async(std::launch::async, [&] { return read(f).parts.size(); });
    if (got.wait_for(std::chrono::seconds(60)) != std::future_status::ready) {
      // The hung read would hold the test (the future's destructor waits for it) until the guard.
      std::fprintf(stderr, "read %d of %s did not end within 60 s\n", k + 1, f.c_str());
      std::_Exit(1);
    }
    EXPECT_EQ(got.get(), 2u);
  }
  stop = true;
  busy.join();
}

// The reader program or the module it loads not usable (a file that is neither, named by the environment):
// a clear failure naming it, not a hang and not "malformed STEP data".
TEST(Step, ReaderProgramOrModuleThatCannotRunIsAClearFailure) {
  const std::string f = std::string(KINEX_SOURCE_DIR) + "/tests/corpus/step_two_parts.step";
  kxt::TempDir d;
  const std::string junk = d.file("not_a_program");
  kxt::write_text(junk, "neither a program nor a module\n");
  auto failure = [&](const char* var) {
    ::setenv(var, junk.c_str(), 1);
    std::string what;
    try {
      (void)read(f);
    } catch (const kx::RuntimeFailure& e) {
      what = e.what();
    } catch (const std::exception& e) {
      what = std::string("another exception: ") + e.what();
    }
    ::unsetenv(var);
    return what;
  };
  const std::string program = failure("KINEX_STEP_READER");
  EXPECT_NE(program.find("cannot start the STEP reader (" + junk + ")"), std::string::npos) << program;
  const std::string module = failure("KINEX_STEP_MODULE");
  EXPECT_NE(module.find("cannot load the STEP reader (" + junk + ")"), std::string::npos) << module;
  EXPECT_EQ(read(f).parts.size(), 2u);  // and with neither set, the built ones
}

// The assembly tree `kinex info` prints: a sub-assembly placed twice, holding a box, a cylinder, a cone, a
// sphere, a torus and one product of two solids (a compound). Products, instances, solids and faces by
// surface type are those OpenCASCADE's primitives have; every solid is the part it became.
TEST(Step, InfoShowsTheAssemblyTreeWithProductsInstancesSolidsAndFaces) {
  kxt::TempDir d;
  const std::string f = d.file("tree.step");
  TopoDS_Compound two;
  BRep_Builder bb;
  bb.MakeCompound(two);
  bb.Add(two, BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), 4, 4, 4).Shape());
  bb.Add(two, BRepPrimAPI_MakeBox(gp_Pnt(10, 0, 0), 4, 4, 4).Shape());
  const std::vector<Product> products = {{"box", BRepPrimAPI_MakeBox(5, 5, 5).Shape()},
                                         {"pin", zcyl(3, 0, 10)},
                                         {"cone", BRepPrimAPI_MakeCone(4, 2, 6).Shape()},
                                         {"ball", BRepPrimAPI_MakeSphere(3).Shape()},
                                         {"ring", BRepPrimAPI_MakeTorus(6, 1.5).Shape()},
                                         {"pair", two}};
  std::vector<Inst> insts;
  for (int k = 0; k < 6; ++k) insts.push_back({k, products[static_cast<std::size_t>(k)].name + ":1", translation(30.0 * k, 0, 0)});
  insts.push_back({0, "box:2", translation(0, 30, 0)});
  const gp_Trsf sub = translation(0, 0, 100);
  write_step(f, products, insts, "MM", "top", &sub, 2);

  kx::StepTree tree;
  const kx::Assembly a = kx::read_assembly(f, {}, &tree);
  // 8 products (top, the sub-assembly, six parts); 2 + 2 * 7 instances; 2 * 8 solids.
  EXPECT_EQ(tree.products, 8u);
  EXPECT_EQ(tree.instances, 16u);
  ASSERT_EQ(a.parts.size(), 16u);
  ASSERT_EQ(tree.roots.size(), 1u);
  const kx::StepNode& top = tree.roots[0];
  EXPECT_EQ(top.name, "top");
  EXPECT_TRUE(top.assembly);
  ASSERT_EQ(top.children.size(), 2u);
  std::vector<std::size_t> solids;
  for (int u = 0; u < 2; ++u) {
    const kx::StepNode& s = top.children[static_cast<std::size_t>(u)];
    EXPECT_EQ(s.name, "sub_" + std::to_string(u + 1));
    EXPECT_EQ(s.product, "sub_assembly");
    EXPECT_TRUE(s.assembly);
    ASSERT_EQ(s.children.size(), insts.size());
    for (std::size_t k = 0; k < insts.size(); ++k) {
      const kx::StepNode& n = s.children[k];
      EXPECT_EQ(n.name, kx::safe_file_name(insts[k].name));
      EXPECT_EQ(n.product, products[static_cast<std::size_t>(insts[k].product)].name);
      EXPECT_FALSE(n.assembly);
      EXPECT_EQ(n.solids.size(), insts[k].product == 5 ? 2u : 1u);
      solids.insert(solids.end(), n.solids.begin(), n.solids.end());
    }
  }
  std::vector<std::size_t> all(a.parts.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
  EXPECT_EQ(solids, all);  // every part once, in the tree's order
  EXPECT_EQ(a.parts[top.children[1].children[5].solids[1]].name, "sub_2.pair_1.2");

  // The command line prints it: the counts, and each instance indented under its assembly.
  const kxt::Run r = kxt::run_kinex({"info", f});
  ASSERT_EQ(r.code, 0) << r.err;
  // Per use of the sub-assembly: box 2 x 6 plane, pin 2 plane 1 cylinder, cone 2 plane 1 cone, ball 1
  // sphere, torus 1 torus, pair 2 x 6 plane: 28 plane, 1 cylinder, 1 cone, 1 sphere, 1 torus; twice.
  EXPECT_NE(r.out.find("\nassembly tree: 8 products, 16 instances, 16 solids, 64 faces: 56 plane 2 cylinder 2 cone 2 sphere 2 torus\n"
                       "top: assembly, 2 instances\n"
                       "  sub_1 (sub_assembly): assembly, 7 instances\n"
                       "    box_1 (box): solid sub_1.box_1, 6 faces: 6 plane\n"
                       "    pin_1 (pin): solid sub_1.pin_1, 3 faces: 2 plane 1 cylinder\n"
                       "    cone_1 (cone): solid sub_1.cone_1, 3 faces: 2 plane 1 cone\n"
                       "    ball_1 (ball): solid sub_1.ball_1, 1 faces: 1 sphere\n"
                       "    ring_1 (ring): solid sub_1.ring_1, 1 faces: 1 torus\n"
                       "    pair_1 (pair): 2 solids\n"
                       "      solid sub_1.pair_1.1, 6 faces: 6 plane\n"
                       "      solid sub_1.pair_1.2, 6 faces: 6 plane\n"
                       "    box_2 (box): solid sub_1.box_2, 6 faces: 6 plane\n"
                       "  sub_2 (sub_assembly): assembly, 7 instances\n"),
            std::string::npos)
      << r.out;
}

// Tessellation on several threads gives the serial run's parts: the same names in the same order, the same
// vertices (bit for bit), triangles and faces.
TEST(Step, ParallelTessellationGivesTheSerialParts) {
  kxt::TempDir d;
  const std::string f = d.file("many.step");
  std::vector<Product> products;
  std::vector<Inst> insts;
  std::mt19937 rng(11);
  for (int m = 0; m < 6; ++m) {
    const std::vector<Product> ps = m % 3 == 0   ? revolute_mechanism(4 + m, 30 + 2 * m, 32, 12)
                                    : m % 3 == 1 ? cylindrical_mechanism(4 + m, 30 + 2 * m)
                                                 : ring_mechanism(8 + m);
    gp_Trsf pose = random_pose(rng, 20);
    pose.SetTranslationPart(pose.TranslationPart() + gp_XYZ(150.0 * m, 0, 0));
    for (const auto& p : ps) {
      insts.push_back({static_cast<int>(products.size()), p.name + ":" + std::to_string(m), pose});
      products.push_back(p);
    }
  }
  kx::ReadOptions serial, parallel;
  serial.threads = 1;
  parallel.threads = 4;  // more threads than solids of some sizes: the order of finishing differs from run to run
  write_step(f, products, insts, "MM");
  const kx::Assembly a = kx::read_assembly(f, serial), b = kx::read_assembly(f, parallel);
  ASSERT_EQ(a.parts.size(), insts.size());
  ASSERT_EQ(b.parts.size(), a.parts.size());
  std::size_t triangles = 0;
  for (std::size_t i = 0; i < a.parts.size(); ++i) {
    const kx::Part &p = a.parts[i], &q = b.parts[i];
    SCOPED_TRACE(p.name);
    EXPECT_EQ(q.name, p.name);
    ASSERT_EQ(q.F.rows(), p.F.rows());
    ASSERT_EQ(q.V.rows(), p.V.rows());
    EXPECT_TRUE(q.F == p.F);
    EXPECT_EQ(std::memcmp(q.V.data(), p.V.data(), static_cast<std::size_t>(p.V.size()) * sizeof(double)), 0);
    EXPECT_EQ(q.face_of_triangle, p.face_of_triangle);
    EXPECT_EQ(q.brep_faces.size(), p.brep_faces.size());
    EXPECT_GT(p.F.rows(), 0);
    triangles += static_cast<std::size_t>(p.F.rows());
  }
  EXPECT_GT(triangles, 3000u);  // 3492 as measured: enough for the threads to overlap
  std::printf("%zu parts, %zu triangles: the same on 1 and 4 threads\n", a.parts.size(), triangles);
}

// STEP and mesh extraction of the same assembly agree through `kinex compare` (exit 0 at its defaults,
// 0.1 degrees and twice the tolerance): the STEP file, and its parts as a CAD system's mesh export gives
// them (each part's tessellation as a binary STL file, named as the part).
TEST(Step, StepAndMeshExtractionAgreeThroughCompare) {
  kxt::TempDir d;
  const std::string f = d.file("three.step");
  std::mt19937 rng(5);
  std::vector<Product> products;
  std::vector<Inst> insts;
  const std::vector<std::vector<Product>> mechanisms = {revolute_mechanism(5.5, 34, 36, 15), cylindrical_mechanism(6, 42), ring_mechanism(12)};
  for (std::size_t m = 0; m < mechanisms.size(); ++m) {
    gp_Trsf pose = random_pose(rng, 20);
    pose.SetTranslationPart(pose.TranslationPart() + gp_XYZ(150.0 * static_cast<double>(m), 0, 0));
    for (const auto& p : mechanisms[m]) {
      insts.push_back({static_cast<int>(products.size()), p.name + ":1", pose});
      products.push_back(p);
    }
  }
  write_step(f, products, insts, "MM");
  const kxt::Run s = kxt::run_kinex({"extract", f, "-o", d.file("step.json"), "--backend", "cpu"});
  ASSERT_EQ(s.code, 0) << s.err;
  fs::create_directory(d.file("mesh"));
  for (const kx::Part& p : read(f).parts) kx::write_stl(d.file("mesh/" + p.name + ".stl"), p.V, p.F);
  const kxt::Run m = kxt::run_kinex({"extract", d.file("mesh"), "-o", d.file("mesh.json"), "--backend", "cpu"});
  ASSERT_EQ(m.code, 0) << m.err;
  const kx::Model sm = kx::model_from_json(kxt::read_text(d.file("step.json")), "step.json");
  const kx::Model mm = kx::model_from_json(kxt::read_text(d.file("mesh.json")), "mesh.json");
  ASSERT_EQ(sm.joints.size(), 3u) << kx::joint_table(sm);
  ASSERT_EQ(mm.joints.size(), 3u) << kx::joint_table(mm);
  for (const auto& j : sm.joints) EXPECT_EQ(j.axis_cue.rfind("brep_", 0), 0u) << j.name << ": " << j.axis_cue;
  for (const auto& j : mm.joints) EXPECT_EQ(j.axis_cue.rfind("brep_", 0), std::string::npos) << j.name << ": " << j.axis_cue;
  const kxt::Run c = kxt::run_kinex({"compare", d.file("step.json"), d.file("mesh.json")});
  EXPECT_EQ(c.code, 0) << c.out << c.err;
  std::printf("%s", c.out.c_str());
}

}  // namespace
