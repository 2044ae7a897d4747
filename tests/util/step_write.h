// Assemblies written as STEP through OpenCASCADE's own writer (analytic solids from BRepPrimAPI, placed by
// XCAF instances, named), for the STEP tests and the STEP benchmark. Header-only: only what includes it
// links OpenCASCADE.
#pragma once

#include <BRepAlgoAPI_Cut.hxx>
#include <BRepAlgoAPI_Fuse.hxx>
#include <BRepPrimAPI_MakeBox.hxx>
#include <BRepPrimAPI_MakeCylinder.hxx>
#include <Interface_Static.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <STEPCAFControl_Writer.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <UnitsMethods.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>
#include <gp_Ax2.hxx>
#include <gp_Trsf.hxx>

#include <Eigen/Core>

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace kxt::step {

// An assembly to write: products (a name and a shape each) and their instances (product, instance name,
// placement), optionally inside one sub-assembly placed by `sub_pose` (and again, `sub_uses` times in all,
// each further use 1000 further along x).
struct Product {
  std::string name;
  TopoDS_Shape shape;
};
struct Inst {
  int product;
  std::string name;
  gp_Trsf pose;
};

/// Writes the assembly to `path` in `unit` (MM, M, INCH: OpenCASCADE 7.6.3 writes the numbers as given and
/// states that unit). Throws std::runtime_error when OpenCASCADE fails.
inline void write_step(const std::string& path, const std::vector<Product>& products, const std::vector<Inst>& insts, const std::string& unit,
                       const std::string& top = "top", const gp_Trsf* sub_pose = nullptr, int sub_uses = 1) {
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
    for (int k = 0; k < sub_uses; ++k) {
      gp_Trsf pose = *sub_pose;
      pose.SetTranslationPart(pose.TranslationPart() + gp_XYZ(1000.0 * k, 0, 0));
      const TDF_Label c = st->AddComponent(root, holder, TopLoc_Location(pose));
      TDataStd_Name::Set(c, ("sub:" + std::to_string(k + 1)).c_str());
    }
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
  if (!Interface_Static::SetCVal("write.step.unit", unit.c_str())) throw std::runtime_error("write.step.unit " + unit + " refused");
  w.SetNameMode(true);
  if (!w.Transfer(doc, STEPControl_AsIs)) throw std::runtime_error("OpenCASCADE could not transfer the assembly for " + path);
  if (w.Write(path.c_str()) != IFSelect_RetDone) throw std::runtime_error("OpenCASCADE could not write " + path);
  app->Close(doc);
}

inline gp_Trsf translation(double x, double y, double z) {
  gp_Trsf t;
  t.SetTranslation(gp_Vec(x, y, z));
  return t;
}

/// A random rigid pose (rotation about a random axis, translation up to `reach`).
inline gp_Trsf random_pose(std::mt19937& rng, double reach) {
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::Vector3d ax(u(rng), u(rng), u(rng));
  ax.normalize();
  gp_Trsf t;
  t.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(ax.x(), ax.y(), ax.z())), std::numbers::pi * u(rng));
  t.SetTranslationPart(gp_Vec(reach * u(rng), reach * u(rng), reach * u(rng)));
  return t;
}

/// z-axis cylinder of radius r from z0 to z1.
inline TopoDS_Shape zcyl(double r, double z0, double z1) {
  return BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, z0), gp_Dir(0, 0, 1)), r, z1 - z0).Shape();
}

/// The generator's revolute kind (synth/src/basic.cpp), analytic: a block with a round bore and a shaft
/// with two shoulders against its faces, axis z through the origin.
inline std::vector<Product> revolute_mechanism(double r, double w, double h, double t) {
  const double R = r + 2, ls = 4, e = 6;
  const TopoDS_Shape block = BRepPrimAPI_MakeBox(gp_Pnt(-w / 2, -h / 2, -t / 2), w, h, t).Shape();
  const TopoDS_Shape bracket = BRepAlgoAPI_Cut(block, zcyl(r, -t, t)).Shape();
  TopoDS_Shape shaft = zcyl(r, -t / 2 - ls - e, t / 2 + ls + e);
  shaft = BRepAlgoAPI_Fuse(shaft, zcyl(R, -t / 2 - ls, -t / 2)).Shape();
  shaft = BRepAlgoAPI_Fuse(shaft, zcyl(R, t / 2, t / 2 + ls)).Shape();
  return {{"bracket", bracket}, {"shaft", shaft}};
}

/// The generator's cylindrical kind, analytic: a rod through a shorter tube.
inline std::vector<Product> cylindrical_mechanism(double r, double len) {
  const TopoDS_Shape tube = BRepAlgoAPI_Cut(zcyl(2 * r + 3, -len / 2, len / 2), zcyl(r, -len, len)).Shape();
  return {{"tube", tube}, {"rod", zcyl(r, -len / 2 - 12, len / 2 + 18)}};
}

/// A flat ring: a disc (a servo horn) lying on a plate, turning about the disc's axis z.
inline std::vector<Product> ring_mechanism(double rh) {
  const TopoDS_Shape plate = BRepPrimAPI_MakeBox(gp_Pnt(-40, -30, -6), 80, 60, 6).Shape();
  return {{"plate", plate}, {"horn", zcyl(rh, 0, 3)}};
}

}  // namespace kxt::step
