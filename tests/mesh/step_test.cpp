// STEP input: assemblies written here through OpenCASCADE's own writer (analytic solids from BRepPrimAPI,
// placed by XCAF instances, named, in mm, m and inch) and read back through kinex's reader: the tree, the
// names, the units, the tessellation's chordal deviation, the face of every triangle, and extraction with
// the exact B-rep axes.
#include "kx/fit/extract.h"
#include "kx/mesh/io.h"
#include "kx/model/model.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <BRepAlgoAPI_Cut.hxx>
#include <BRepAlgoAPI_Fuse.hxx>
#include <BRepPrimAPI_MakeBox.hxx>
#include <BRepPrimAPI_MakeCylinder.hxx>
#include <Interface_Static.hxx>
#include <STEPCAFControl_Writer.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <UnitsMethods.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>
#include <gp_Ax2.hxx>
#include <gp_Quaternion.hxx>
#include <gp_Trsf.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>

#include <Eigen/Geometry>

#include <cmath>
#include <filesystem>
#include <map>
#include <numbers>
#include <random>
#include <regex>
#include <set>

namespace fs = std::filesystem;

namespace {

constexpr double kDeg = 180 / std::numbers::pi;

// An assembly to write: products (a name and a solid each) and their instances (product, instance
// name, placement), optionally inside one sub-assembly placed by `sub_pose`.
struct Product {
  std::string name;
  TopoDS_Shape shape;
};
struct Inst {
  int product;
  std::string name;
  gp_Trsf pose;
};

void write_step(const std::string& path, const std::vector<Product>& products, const std::vector<Inst>& insts, const std::string& unit,
                const std::string& top = "top", const gp_Trsf* sub_pose = nullptr) {
  Message::DefaultMessenger()->ChangePrinters().Clear();
  UnitsMethods::SetCasCadeLengthUnit(1.0);  // millimetres, as in a fresh process
  Handle(XCAFApp_Application) app = XCAFApp_Application::GetApplication();
  Handle(TDocStd_Document) doc;
  app->NewDocument("MDTV-XCAF", doc);
  Handle(XCAFDoc_ShapeTool) st = XCAFDoc_DocumentTool::ShapeTool(doc->Main());
  TDF_Label root = st->NewShape();
  TDataStd_Name::Set(root, top.c_str());
  TDF_Label holder = root;
  if (sub_pose) {
    holder = st->NewShape();
    TDataStd_Name::Set(holder, "sub assembly");
    const TDF_Label c = st->AddComponent(root, holder, TopLoc_Location(*sub_pose));
    TDataStd_Name::Set(c, "sub:1");
  }
  std::vector<TDF_Label> labels;
  for (const auto& p : products) {
    labels.push_back(st->AddShape(p.shape, false));
    TDataStd_Name::Set(labels.back(), TCollection_ExtendedString(p.name.c_str(), true));
  }
  for (const auto& in : insts) {
    const TDF_Label c = st->AddComponent(holder, labels[static_cast<std::size_t>(in.product)], TopLoc_Location(in.pose));
    if (!in.name.empty()) TDataStd_Name::Set(c, TCollection_ExtendedString(in.name.c_str(), true));
  }
  st->UpdateAssemblies();
  STEPCAFControl_Writer w;  // its constructor defines the statics set here
  // The numbers are written as given and the file says they are in `unit` (OpenCASCADE 7.6.3 as measured).
  ASSERT_TRUE(Interface_Static::SetCVal("write.step.unit", unit.c_str()));
  w.SetNameMode(true);
  ASSERT_TRUE(w.Transfer(doc, STEPControl_AsIs));
  ASSERT_EQ(w.Write(path.c_str()), IFSelect_RetDone);
  app->Close(doc);
}

gp_Trsf translation(double x, double y, double z) {
  gp_Trsf t;
  t.SetTranslation(gp_Vec(x, y, z));
  return t;
}

// A random rigid pose (rotation about a random axis, translation up to `reach`).
gp_Trsf random_pose(std::mt19937& rng, double reach) {
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::Vector3d ax(u(rng), u(rng), u(rng));
  ax.normalize();
  gp_Trsf t;
  t.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(ax.x(), ax.y(), ax.z())), std::numbers::pi * u(rng));
  t.SetTranslationPart(gp_Vec(reach * u(rng), reach * u(rng), reach * u(rng)));
  return t;
}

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

// z-axis cylinder of radius r from z0 to z1.
TopoDS_Shape zcyl(double r, double z0, double z1) {
  return BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, z0), gp_Dir(0, 0, 1)), r, z1 - z0).Shape();
}

// The generator's revolute kind (synth/src/basic.cpp), analytic: a block with a round bore and a shaft
// with two shoulders against its faces, axis z through the origin.
std::vector<Product> revolute_mechanism(double r, double w, double h, double t) {
  const double R = r + 2, ls = 4, e = 6;
  const TopoDS_Shape block = BRepPrimAPI_MakeBox(gp_Pnt(-w / 2, -h / 2, -t / 2), w, h, t).Shape();
  const TopoDS_Shape bracket = BRepAlgoAPI_Cut(block, zcyl(r, -t, t)).Shape();
  TopoDS_Shape shaft = zcyl(r, -t / 2 - ls - e, t / 2 + ls + e);
  shaft = BRepAlgoAPI_Fuse(shaft, zcyl(R, -t / 2 - ls, -t / 2)).Shape();
  shaft = BRepAlgoAPI_Fuse(shaft, zcyl(R, t / 2, t / 2 + ls)).Shape();
  return {{"bracket", bracket}, {"shaft", shaft}};
}

// The generator's cylindrical kind, analytic: a rod through a shorter tube.
std::vector<Product> cylindrical_mechanism(double r, double len) {
  const TopoDS_Shape tube = BRepAlgoAPI_Cut(zcyl(2 * r + 3, -len / 2, len / 2), zcyl(r, -len, len)).Shape();
  return {{"tube", tube}, {"rod", zcyl(r, -len / 2 - 12, len / 2 + 18)}};
}

// A flat ring: a disc (a servo horn) lying on a plate, turning about the disc's axis z.
std::vector<Product> ring_mechanism(double rh) {
  const TopoDS_Shape plate = BRepPrimAPI_MakeBox(gp_Pnt(-40, -30, -6), 80, 60, 6).Shape();
  return {{"plate", plate}, {"horn", zcyl(rh, 0, 3)}};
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
      opt.backend = kx::gpu::Backend::Cpu;
      opt.limits = false;
      const auto r = kx::fit::extract(a, opt);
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
      const auto m = kx::fit::extract(bare, opt);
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

}  // namespace
