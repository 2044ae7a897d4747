// STEP through OpenCASCADE's XCAF reader: the assembly tree, names, the file's unit, BRepMesh, and the
// exact surface of every face. Everything OpenCASCADE stays in this file, which is built as a module of
// its own (libkx_step.so), loaded only for a STEP input and run in the reader's child (step_reader.cpp).
#include "step.h"
#include "step_answer.h"

#include "kx/core/files.h"
#include "kx/core/parallel.h"
#include "kx/mesh/check.h"

#include <BRepAdaptor_Curve.hxx>
#include <BRepAdaptor_Surface.hxx>
#include <BRepBndLib.hxx>
#include <BRepMesh_IncrementalMesh.hxx>
#include <BRep_Tool.hxx>
#include <Bnd_Box.hxx>
#include <IMeshTools_Parameters.hxx>
#include <Interface_Check.hxx>
#include <Interface_InterfaceModel.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <Message_ProgressIndicator.hxx>
#include <Message_ProgressScope.hxx>
#include <Poly_Triangulation.hxx>
#include <STEPCAFControl_Reader.hxx>
#include <STEPControl_Reader.hxx>
#include <StepRepr_NextAssemblyUsageOccurrence.hxx>
#include <Standard_Failure.hxx>
#include <TColStd_SequenceOfAsciiString.hxx>
#include <TCollection_AsciiString.hxx>
#include <TCollection_HAsciiString.hxx>
#include <TDF_Label.hxx>
#include <TDF_LabelSequence.hxx>
#include <TDF_Tool.hxx>
#include <TopExp.hxx>
#include <TopTools_IndexedMapOfShape.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <TopExp_Explorer.hxx>
#include <TopoDS.hxx>
#include <StepData_GlobalFactors.hxx>
#include <UnitsMethods.hxx>
#include <TopoDS_Face.hxx>
#include <TopoDS_Solid.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>
#include <gp_Circ.hxx>
#include <gp_Cone.hxx>
#include <gp_Cylinder.hxx>
#include <gp_Pln.hxx>
#include <gp_Sphere.hxx>
#include <gp_Torus.hxx>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <fcntl.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace kx::detail {
namespace {

// OpenCASCADE prints its progress and complaints through the default messenger, to stdout: off.
void silence_occt() {
  static std::once_flag once;
  std::call_once(once, [] { Message::DefaultMessenger()->ChangePrinters().Clear(); });
}

// The time guard: OpenCASCADE polls UserBreak during the transfer and the tessellation.
class Deadline final : public Message_ProgressIndicator {
 public:
  explicit Deadline(double seconds)
      : end_(std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(seconds))) {}
  explicit Deadline(std::chrono::steady_clock::time_point end) : end_(end) {}
  std::chrono::steady_clock::time_point end() const { return end_; }
  Standard_Boolean UserBreak() override { return std::chrono::steady_clock::now() > end_; }
  void Show(const Message_ProgressScope&, const Standard_Boolean) override {}

 private:
  std::chrono::steady_clock::time_point end_;
};

std::string text(const std::string& s) {  // printable ASCII only, for messages and the model's `source`
  std::string o;
  for (unsigned char c : s) o += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  return o;
}

std::string label_name(const TDF_Label& l) {
  Handle(TDataStd_Name) n;
  if (l.IsNull() || !l.FindAttribute(TDataStd_Name::GetID(), n)) return {};
  std::string s = TCollection_AsciiString(n->Get(), '\0').ToCString();  // UTF-8
  // OpenCASCADE names an unnamed instance after its label ("=>[0:1:1:3]"): no name at all.
  if (s.rfind("=>[", 0) == 0) return {};
  return s;
}

// The file's length unit: its name as the reader gives it, as kinex names it, and in metres.
struct Unit {
  std::string name;
  double metres;
};
std::optional<Unit> unit_of(std::string n) {
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (n == "millimetre" || n == "millimeter" || n == "mm") return Unit{"mm", 0.001};
  if (n == "metre" || n == "meter" || n == "m") return Unit{"m", 1.0};
  if (n == "inch" || n == "in") return Unit{"in", 0.0254};
  return std::nullopt;
}

// A solid instance of the tree: the solid (as its product defines it), where it is placed, its names.
struct Instance {
  TopoDS_Solid solid;
  TopLoc_Location loc;
  std::vector<std::string> path;
};

// The XCAF tree from its free shapes down: the solid instances (the parts) and, beside them, the tree of
// products and instances that `kinex info` prints (each node holding the indices of its solids).
class TreeWalk {
 public:
  explicit TreeWalk(const std::string& file) : file_(file) {}
  std::vector<Instance> instances;
  std::size_t shells_without_volume = 0, faces_outside_solids = 0;
  std::set<std::string> products;  // the labels of the products reached (their entries, "0:1:1:2")
  std::size_t uses = 0;            // instances of products in the expanded tree

  void visit(const TDF_Label& label, const TopLoc_Location& loc, std::vector<std::string>& path, int depth, StepNode& node) {
    if (depth > 64) throw InputError(file_ + ": the assembly tree is nested more than 64 levels deep");
    if (XCAFDoc_ShapeTool::IsAssembly(label)) {
      note_product(label, node);
      node.assembly = true;
      TDF_LabelSequence comps;
      XCAFDoc_ShapeTool::GetComponents(label, comps, false);
      for (Standard_Integer i = 1; i <= comps.Length(); ++i) {
        const TDF_Label& c = comps.Value(i);
        TDF_Label ref;
        if (!XCAFDoc_ShapeTool::GetReferredShape(c, ref)) continue;
        std::string n = label_name(c);
        if (n.empty()) n = label_name(ref);
        ++uses;
        node.children.emplace_back();
        node.children.back().name = n.empty() ? std::string() : safe_file_name(n);
        path.push_back(n);
        visit(ref, loc * XCAFDoc_ShapeTool::GetLocation(c), path, depth + 1, node.children.back());
        path.pop_back();
      }
      return;
    }
    if (XCAFDoc_ShapeTool::IsReference(label)) {
      TDF_Label ref;
      if (XCAFDoc_ShapeTool::GetReferredShape(label, ref)) visit(ref, loc * XCAFDoc_ShapeTool::GetLocation(label), path, depth + 1, node);
      return;
    }
    note_product(label, node);
    const TopoDS_Shape shape = XCAFDoc_ShapeTool::GetShape(label);
    if (shape.IsNull()) return;
    std::vector<TopoDS_Solid> solids;
    for (TopExp_Explorer e(shape, TopAbs_SOLID); e.More(); e.Next()) solids.push_back(TopoDS::Solid(e.Current()));
    for (TopExp_Explorer e(shape, TopAbs_SHELL, TopAbs_SOLID); e.More(); e.Next()) ++shells_without_volume;
    for (TopExp_Explorer e(shape, TopAbs_FACE, TopAbs_SHELL); e.More(); e.Next()) ++faces_outside_solids;
    for (std::size_t k = 0; k < solids.size(); ++k) {
      if (instances.size() >= kMaxStepSolids)
        throw InputError(file_ + ": more than " + std::to_string(kMaxStepSolids) +
                         " solid instances in the assembly tree (kinex reads at most that many parts)");
      Instance in;
      in.solid = solids[k];
      in.loc = loc;  // the solid carries the shape's own placement
      in.path = path;
      if (solids.size() > 1) in.path.push_back(std::to_string(k + 1));
      node.solids.push_back(instances.size());
      instances.push_back(std::move(in));
    }
  }

 private:
  void note_product(const TDF_Label& label, StepNode& node) {
    TCollection_AsciiString entry;
    TDF_Tool::Entry(label, entry);
    products.insert(entry.ToCString());
    const std::string n = label_name(label);
    node.product = n.empty() ? std::string() : safe_file_name(n);
  }
  std::string file_;
};

BrepFace brep_face(const TopoDS_Face& f) {
  BrepFace b;
  auto v = [](const gp_XYZ& x) { return Eigen::Vector3d(x.X(), x.Y(), x.Z()); };
  const BRepAdaptor_Surface s(f, false);  // with the face's (and so the instance's) placement
  switch (s.GetType()) {
    case GeomAbs_Plane: {
      const gp_Pln p = s.Plane();
      b.kind = BrepFace::Kind::Plane;
      b.point = v(p.Location().XYZ());
      b.direction = v(p.Axis().Direction().XYZ());
      break;
    }
    case GeomAbs_Cylinder: {
      const gp_Cylinder c = s.Cylinder();
      b.kind = BrepFace::Kind::Cylinder;
      b.point = v(c.Axis().Location().XYZ());
      b.direction = v(c.Axis().Direction().XYZ());
      b.radius = c.Radius();
      break;
    }
    case GeomAbs_Cone: {
      const gp_Cone c = s.Cone();
      b.kind = BrepFace::Kind::Cone;
      b.point = v(c.Axis().Location().XYZ());
      b.direction = v(c.Axis().Direction().XYZ());
      b.radius = c.RefRadius();
      break;
    }
    case GeomAbs_Sphere: {
      const gp_Sphere c = s.Sphere();
      b.kind = BrepFace::Kind::Sphere;
      b.point = v(c.Location().XYZ());
      b.radius = c.Radius();
      break;
    }
    case GeomAbs_Torus: {
      const gp_Torus c = s.Torus();
      b.kind = BrepFace::Kind::Torus;
      b.point = v(c.Axis().Location().XYZ());
      b.direction = v(c.Axis().Direction().XYZ());
      b.radius = c.MajorRadius();
      break;
    }
    default: break;
  }
  if (b.kind == BrepFace::Kind::Plane) {
    for (TopExp_Explorer e(f, TopAbs_EDGE); e.More(); e.Next()) {
      const TopoDS_Edge& edge = TopoDS::Edge(e.Current());
      if (BRep_Tool::Degenerated(edge)) continue;
      Standard_Real first = 0, last = 0;
      if (BRep_Tool::Curve(edge, first, last).IsNull()) continue;  // no 3-D curve: nothing exact to read
      const BRepAdaptor_Curve c(edge);
      if (c.GetType() != GeomAbs_Circle) continue;
      const gp_Circ ci = c.Circle();
      const BrepCircle circle{v(ci.Location().XYZ()), v(ci.Axis().Direction().XYZ()), ci.Radius()};
      // A circle split into arcs (seam edges) is one circle.
      const bool seen = std::any_of(b.circles.begin(), b.circles.end(), [&](const BrepCircle& o) {
        return (o.centre - circle.centre).norm() <= 1e-9 * (1 + circle.radius) && std::abs(o.radius - circle.radius) <= 1e-9 * (1 + circle.radius) &&
               std::abs(o.normal.dot(circle.normal)) > 1 - 1e-12;
      });
      if (!seen) b.circles.push_back(circle);
    }
  }
  return b;
}

// The part of one instance: every face's triangulation, placed, each triangle knowing its face.
Part tessellated(const Instance& in, std::size_t& missing_faces) {
  Part p;
  const TopoDS_Shape placed = in.solid.Moved(in.loc);
  std::vector<double> V;
  std::vector<std::int32_t> F;
  for (TopExp_Explorer e(placed, TopAbs_FACE); e.More(); e.Next()) {
    const TopoDS_Face& face = TopoDS::Face(e.Current());
    TopLoc_Location fl;
    const Handle(Poly_Triangulation) tri = BRep_Tool::Triangulation(face, fl);
    const auto id = static_cast<std::int32_t>(p.brep_faces.size());
    p.brep_faces.push_back(brep_face(face));
    if (tri.IsNull() || tri->NbTriangles() == 0) {
      ++missing_faces;
      continue;
    }
    const gp_Trsf t = fl.Transformation();
    const auto base = static_cast<std::int32_t>(V.size() / 3);
    for (Standard_Integer i = 1; i <= tri->NbNodes(); ++i) {
      const gp_Pnt q = tri->Node(i).Transformed(t);
      V.push_back(q.X());
      V.push_back(q.Y());
      V.push_back(q.Z());
    }
    const bool reversed = face.Orientation() == TopAbs_REVERSED;
    for (Standard_Integer i = 1; i <= tri->NbTriangles(); ++i) {
      Standard_Integer a = 0, b = 0, c = 0;
      tri->Triangle(i).Get(a, b, c);
      if (reversed) std::swap(b, c);
      F.push_back(base + a - 1);
      F.push_back(base + b - 1);
      F.push_back(base + c - 1);
      p.face_of_triangle.push_back(id);
    }
  }
  p.V.resize(static_cast<Eigen::Index>(V.size() / 3), 3);
  std::copy(V.begin(), V.end(), p.V.data());
  p.F.resize(static_cast<Eigen::Index>(F.size() / 3), 3);
  std::copy(F.begin(), F.end(), p.F.data());
  return p;
}

// Groups of solids (indices) such that no two groups share a face, an edge or a vertex: BRepMesh writes
// each face's triangulation into the face and each edge's polygons into the edge, so only solids of
// different groups may be meshed at the same time. Groups in the order of their first solid, each in solid order.
std::vector<std::vector<std::size_t>> sharing_groups(const std::vector<TopoDS_Shape>& solids) {
  std::vector<std::size_t> up(solids.size());
  for (std::size_t i = 0; i < up.size(); ++i) up[i] = i;
  auto root = [&](std::size_t i) {
    while (up[i] != i) i = up[i] = up[up[i]];
    return i;
  };
  std::map<const void*, std::size_t> owner;
  for (std::size_t k = 0; k < solids.size(); ++k)
    for (const TopAbs_ShapeEnum type : {TopAbs_FACE, TopAbs_EDGE, TopAbs_VERTEX}) {
      TopTools_IndexedMapOfShape subs;
      TopExp::MapShapes(solids[k], type, subs);
      for (Standard_Integer i = 1; i <= subs.Extent(); ++i) {
        const auto [it, fresh] = owner.emplace(subs(i).TShape().get(), k);
        if (!fresh) {
          const std::size_t a = root(it->second), b = root(k);
          if (a != b) up[std::max(a, b)] = std::min(a, b);
        }
      }
    }
  std::vector<std::vector<std::size_t>> groups;
  std::map<std::size_t, std::size_t> group_of_root;
  for (std::size_t k = 0; k < solids.size(); ++k) {
    const auto [it, fresh] = group_of_root.emplace(root(k), groups.size());
    if (fresh) groups.emplace_back();
    groups[it->second].push_back(k);
  }
  return groups;
}

Assembly read_locked(const std::string& path, const ReadOptions& opt, StepTree& tree) {
  silence_occt();
  Assembly a;
  a.source = path;
  Handle(XCAFApp_Application) app = XCAFApp_Application::GetApplication();
  Handle(TDocStd_Document) doc;
  app->NewDocument("MDTV-XCAF", doc);
  // The transfer sets OpenCASCADE's process-wide unit factors to the file's (a STEP writer in the same
  // process would then scale what it writes): put back on every way out.
  StepData_GlobalFactors& factors = StepData_GlobalFactors::Intance();
  struct Closer {
    Handle(XCAFApp_Application) app;
    Handle(TDocStd_Document) doc;
    StepData_GlobalFactors& f;
    double cascade_unit, length, plane_angle, solid_angle, unit;
    ~Closer() {
      try {
        f.InitializeFactors(length, plane_angle, solid_angle);
        f.SetCascadeUnit(cascade_unit);
        UnitsMethods::SetCasCadeLengthUnit(unit);
        if (!doc.IsNull() && app->CanClose(doc) == CDM_CCS_OK) app->Close(doc);
      } catch (...) {
      }
    }
  } closer{app, doc, factors, factors.CascadeUnit(), factors.LengthFactor(), factors.PlaneAngleFactor(), factors.SolidAngleFactor(),
           UnitsMethods::GetCasCadeLengthUnit()};

  STEPCAFControl_Reader reader;
  reader.SetNameMode(true);
  reader.SetColorMode(false);
  reader.SetLayerMode(false);
  reader.SetPropsMode(false);
  reader.SetSHUOMode(false);
  reader.SetGDTMode(false);
  reader.SetMatMode(false);
  reader.SetViewMode(false);
  if (reader.ReadFile(path.c_str()) != IFSelect_RetDone)
    throw InputError(path + ": malformed STEP data (OpenCASCADE's parser rejected the file)");
  const Handle(Interface_InterfaceModel) model = reader.ChangeReader().Model();
  if (model.IsNull() || model->NbEntities() == 0) throw InputError(path + ": the STEP file holds no entities");
  if (static_cast<std::size_t>(model->NbEntities()) > kMaxStepEntities)
    throw InputError(path + ": " + std::to_string(model->NbEntities()) + " entities, more than the " + std::to_string(kMaxStepEntities) +
                     " kinex reads");
  {  // OpenCASCADE's parser skips what it cannot parse (and says so in the model's global check)
    const Handle(Interface_Check) check = model->GlobalCheck();
    if (!check.IsNull() && check->NbFails() > 0) {
      std::string first = check->CFail(1);
      if (first.rfind("Undefined Parsing: ", 0) == 0) first.erase(0, 19);
      throw InputError(path + ": malformed STEP data (" + std::to_string(check->NbFails()) + " syntax errors; the first: " + text(first) + ")");
    }
  }
  {  // Entities whose parameters the parser could not read as their type says leave null references behind,
     // on which OpenCASCADE's transfer dereferences (a crash, found by fuzz_step): refused. A name given as `$`
     // instead of a string (as some CAD systems write them) is harmless and let through.
    for (Standard_Integer i = 1; i <= model->NbEntities(); ++i) {
      if (!model->IsErrorEntity(i)) continue;
      const Handle(Interface_Check) c = model->Check(i, Standard_True);
      for (Standard_Integer k = 1; !c.IsNull() && k <= c->NbFails(); ++k) {
        const std::string fail = c->CFail(k);
        if (fail.find("not a quoted String") != std::string::npos) continue;
        const Handle(TCollection_HAsciiString) id = model->StringLabel(model->Value(i));
        throw InputError(path + ": malformed STEP data (entity " + (id.IsNull() ? std::to_string(i) : text(id->ToCString())) + " " +
                         text(model->TypeName(model->Value(i))) + ": " + text(fail) + ")");
      }
    }
  }
  {  // each instance of a product in an assembly is one NEXT_ASSEMBLY_USAGE_OCCURRENCE: refused before the transfer
    std::size_t uses = 0;
    for (Standard_Integer i = 1; i <= model->NbEntities(); ++i)
      if (model->Value(i)->IsKind(STANDARD_TYPE(StepRepr_NextAssemblyUsageOccurrence))) ++uses;
    if (uses > kMaxStepSolids)
      throw InputError(path + ": " + std::to_string(uses) + " instances in the assembly tree, more than the " + std::to_string(kMaxStepSolids) +
                       " parts kinex reads");
  }
  if (reader.ChangeReader().NbRootsForTransfer() == 0) throw InputError(path + ": no shapes (the STEP file has nothing to transfer)");

  // The file's own length unit, used as is: the document is told it, so the transfer scales by 1.
  TColStd_SequenceOfAsciiString lengths, angles, solid_angles;
  reader.ChangeReader().FileUnits(lengths, angles, solid_angles);
  std::optional<Unit> unit;
  std::set<std::string> named;
  for (Standard_Integer i = 1; i <= lengths.Length(); ++i) {
    const std::string n = lengths.Value(i).ToCString();
    named.insert(n);
    const auto u = unit_of(n);
    if (!u) throw InputError(path + ": length unit '" + text(n) + "' is not one kinex reads (mm, m or inch)");
    if (unit && unit->name != u->name)
      throw InputError(path + ": the file states two length units (" + unit->name + " and " + u->name + "); kinex reads one");
    unit = u;
  }
  const std::string stated = opt.units;
  if (!unit) {
    unit = unit_of(stated.empty() ? "mm" : stated);
    a.warnings.push_back(path + ": the STEP file states no length unit; read as " + unit->name);
  } else if (!stated.empty() && stated != unit->name) {
    a.warnings.push_back(path + ": the STEP file's length unit is " + unit->name + "; --units " + stated + " ignored");
  }
  a.units = unit->name;
  XCAFDoc_DocumentTool::SetLengthUnit(doc, unit->metres);

  Handle(Deadline) deadline = new Deadline(kMaxStepSeconds);
  const bool transferred = reader.Transfer(doc, deadline->Start());
  if (deadline->UserBreak())
    throw InputError(path + ": reading the STEP file took more than " + std::to_string(static_cast<int>(kMaxStepSeconds)) + " s (stopped)");
  if (!transferred) throw InputError(path + ": OpenCASCADE could not transfer the STEP file's shapes");

  const Handle(XCAFDoc_ShapeTool) st = XCAFDoc_DocumentTool::ShapeTool(doc->Main());
  TDF_LabelSequence roots;
  st->GetFreeShapes(roots);
  TreeWalk walk(path);
  for (Standard_Integer i = 1; i <= roots.Length(); ++i) {
    std::vector<std::string> p;
    const std::string name = label_name(roots.Value(i));
    // One top assembly names nothing of its own: its parts are named from its instances down.
    if (roots.Length() > 1 || !XCAFDoc_ShapeTool::IsAssembly(roots.Value(i))) p.push_back(name);
    tree.roots.emplace_back();
    tree.roots.back().name = name.empty() ? std::string() : safe_file_name(name);
    walk.visit(roots.Value(i), TopLoc_Location(), p, 0, tree.roots.back());
  }
  tree.products = walk.products.size();
  tree.instances = walk.uses;
  if (walk.instances.empty()) {
    std::ostringstream s;
    s << path << ": no solids";
    if (walk.shells_without_volume) s << " (" << walk.shells_without_volume << " shells without a volume)";
    else if (walk.faces_outside_solids) s << " (" << walk.faces_outside_solids << " faces outside any solid)";
    throw InputError(s.str());
  }

  // The bounding box of the exact geometry gives the default tolerance, and so the chordal deviation.
  Bnd_Box box;
  for (const Instance& in : walk.instances) BRepBndLib::AddOptimal(in.solid.Moved(in.loc), box, false, false);
  if (box.IsVoid()) throw InputError(path + ": the solids have no extent");
  Standard_Real x0, y0, z0, x1, y1, z1;
  box.Get(x0, y0, z0, x1, y1, z1);
  const double reach = std::max({std::abs(x0), std::abs(y0), std::abs(z0), std::abs(x1), std::abs(y1), std::abs(z1)});
  if (!std::isfinite(reach) || reach > kMaxCoordinate) {
    std::ostringstream s;
    s << path << ": absurd size: coordinates reach " << reach << " " << unit->name << " (limit " << kMaxCoordinate << " model units)";
    throw InputError(s.str());
  }
  const double diagonal = std::sqrt((x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0) + (z1 - z0) * (z1 - z0));
  const double tolerance = opt.tolerance > 0 ? opt.tolerance : 2e-4 * diagonal;
  if (!(tolerance > 0)) throw InputError(path + ": the solids have no extent (bounding-box diagonal 0)");

  // Each solid is tessellated once, however often it is placed, and solids of different sharing groups
  // on different threads (each BRepMesh serial within its solid): the same triangles whatever the threads.
  const std::size_t threads = opt.threads > 0 ? opt.threads : hardware_threads();
  {
    std::vector<TopoDS_Shape> solids;
    std::set<const void*> seen;
    for (const Instance& in : walk.instances)
      if (seen.insert(in.solid.TShape().get()).second) solids.push_back(in.solid);
    const std::vector<std::vector<std::size_t>> groups = sharing_groups(solids);
    IMeshTools_Parameters prm;
    prm.Deflection = tolerance / 4;
    prm.Angle = 0.5;
    prm.Relative = Standard_False;
    prm.InParallel = Standard_False;
    const auto end = deadline->end();
    parallel_for(
        groups.size(),
        [&](std::size_t g) {
          Handle(Deadline) d = new Deadline(end);  // one progress indicator per thread
          for (const std::size_t k : groups[g]) {
            if (d->UserBreak()) return;
            BRepMesh_IncrementalMesh mesher(solids[k], prm, d->Start());
          }
        },
        threads);
    if (deadline->UserBreak())
      throw InputError(path + ": tessellating the STEP file took more than " + std::to_string(static_cast<int>(kMaxStepSeconds)) + " s (stopped)");
  }

  // The triangle guard, counted on the triangulations before any part is built.
  {
    std::map<const void*, std::size_t> of_solid;
    std::size_t triangles = 0;
    for (const Instance& in : walk.instances) {
      auto [it, fresh] = of_solid.emplace(in.solid.TShape().get(), 0);
      if (fresh)
        for (TopExp_Explorer e(in.solid, TopAbs_FACE); e.More(); e.Next()) {
          TopLoc_Location fl;
          const Handle(Poly_Triangulation) tri = BRep_Tool::Triangulation(TopoDS::Face(e.Current()), fl);
          if (!tri.IsNull()) it->second += static_cast<std::size_t>(tri->NbTriangles());
        }
      triangles += it->second;
      if (triangles > kMaxStepTriangles)
        throw InputError(path + ": tessellated at deviation " + std::to_string(tolerance / 4) + ", more than " + std::to_string(kMaxStepTriangles) +
                         " triangles");
    }
  }

  // The parts, one per instance, placed (on the same threads; each only reads its solid's triangulation).
  std::vector<Part> parts(walk.instances.size());
  std::vector<std::size_t> missing(walk.instances.size(), 0);
  parallel_for(walk.instances.size(), [&](std::size_t i) { parts[i] = tessellated(walk.instances[i], missing[i]); }, threads);

  std::set<std::string> taken;
  for (std::size_t i = 0; i < walk.instances.size(); ++i) {
    const Instance& in = walk.instances[i];
    Part& p = parts[i];
    std::string shown;
    for (const auto& n : in.path) shown.append(shown.empty() ? "" : "/").append(text(n.empty() ? "(unnamed)" : n));
    p.name = step_part_name(in.path);
    if (taken.count(p.name))  // a name used before gets _2, _3 ...
      for (int k = 2;; ++k) {
        std::string c = p.name.substr(0, 88);  // safe_file_name keeps 100 characters at most
        c.append("_").append(std::to_string(k));
        if (!taken.count(c)) {
          p.name = c;
          break;
        }
      }
    taken.insert(p.name);
    p.source = path;
    p.source.append("#").append(shown);
    if (missing[i])
      a.warnings.push_back(p.source + " (part '" + p.name + "'): " + std::to_string(missing[i]) + " B-rep faces could not be tessellated");
    a.parts.push_back(std::move(p));
  }
  return a;
}

}  // namespace

std::string step_part_name(const std::vector<std::string>& path) {
  std::string joined;
  for (const auto& n : path) {
    if (n.empty()) continue;
    if (!joined.empty()) joined += '.';
    joined += n;
  }
  return safe_file_name(joined.empty() ? std::string("solid") : joined);
}

namespace {

struct Writer {
  std::string b;
  void u64(std::uint64_t v) { b.append(reinterpret_cast<const char*>(&v), 8); }
  void f64(double v) { b.append(reinterpret_cast<const char*>(&v), 8); }
  void str(const std::string& s) {
    u64(s.size());
    b.append(s);
  }
  void vec(const Eigen::Vector3d& v) {
    for (int k = 0; k < 3; ++k) f64(v[k]);
  }
};

void serialise_node(Writer& w, const StepNode& n) {
  w.str(n.name);
  w.str(n.product);
  w.u64(n.assembly ? 1 : 0);
  w.u64(n.solids.size());
  for (const std::size_t s : n.solids) w.u64(s);
  w.u64(n.children.size());
  for (const StepNode& c : n.children) serialise_node(w, c);
}

std::string serialise(const Assembly& a, const StepTree& tree) {
  Writer w;
  w.str(a.units);
  w.u64(a.warnings.size());
  for (const auto& s : a.warnings) w.str(s);
  w.u64(a.parts.size());
  for (const Part& p : a.parts) {
    w.str(p.name);
    w.str(p.source);
    w.u64(static_cast<std::uint64_t>(p.V.rows()));
    w.b.append(reinterpret_cast<const char*>(p.V.data()), static_cast<std::size_t>(p.V.size()) * sizeof(double));
    w.u64(static_cast<std::uint64_t>(p.F.rows()));
    w.b.append(reinterpret_cast<const char*>(p.F.data()), static_cast<std::size_t>(p.F.size()) * sizeof(std::int32_t));
    w.b.append(reinterpret_cast<const char*>(p.face_of_triangle.data()), p.face_of_triangle.size() * sizeof(std::int32_t));
    w.u64(p.brep_faces.size());
    for (const BrepFace& f : p.brep_faces) {
      w.u64(static_cast<std::uint64_t>(f.kind));
      w.vec(f.point);
      w.vec(f.direction);
      w.f64(f.radius);
      w.u64(f.circles.size());
      for (const BrepCircle& c : f.circles) {
        w.vec(c.centre);
        w.vec(c.normal);
        w.f64(c.radius);
      }
    }
  }
  w.u64(tree.products);
  w.u64(tree.instances);
  w.u64(tree.roots.size());
  for (const StepNode& n : tree.roots) serialise_node(w, n);
  return std::move(w.b);
}

}  // namespace

}  // namespace kx::detail

// The child's entry, found by name in the module (dlsym): reads the file, writes the answer to fd (a tag,
// 'A' assembly, 'E' bad input, 'M' out of memory, 'X' internal; its length; its bytes). Never throws.
extern "C" int kx_step_child_read(int fd, const char* path_c, const char* units, double tolerance, unsigned threads) {
  using namespace kx;
  using namespace kx::detail;
  const std::string path = path_c;
  ReadOptions opt;
  opt.units = units;
  opt.tolerance = tolerance;
  opt.threads = threads;
  char tag = 'A';
  std::string body;
  try {
    StepTree tree;
    const Assembly a = read_locked(path, opt, tree);
    body = serialise(a, tree);
  } catch (const InputError& e) {
    tag = 'E', body = e.what();
  } catch (const Standard_Failure& e) {
    tag = 'E', body = path + ": OpenCASCADE failed reading it (" + text(e.GetMessageString() ? e.GetMessageString() : "") + ")";
  } catch (const std::bad_alloc&) {
    tag = 'M';
  } catch (const std::exception& e) {
    tag = 'X', body = e.what();
  } catch (...) {
    tag = 'X', body = "unknown exception";
  }
  try {
    write_answer(fd, tag, body);
  } catch (...) {
    return 1;
  }
  return 0;
}
