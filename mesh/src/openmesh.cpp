// PLY and OFF through OpenMesh's readers, after kinex's own header and body checks (ply_off.cpp): into a
// triangle-soup importer, with no half-edge structure, so no face is dropped for being non-manifold.
// The only file of kinex that includes OpenMesh.
#include "formats.h"

#include "kx/core/reading.h"
#include "parse.h"

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>

#include <Eigen/Core>

#include <array>
#include <string>
#include <vector>

namespace kx::detail {
namespace {

// Triangle soup importer for OpenMesh's readers: stores points and fan-triangulated faces.
class SoupImporter : public OpenMesh::IO::BaseImporter {
 public:
  std::vector<Eigen::Vector3d> points;
  std::vector<std::array<std::int32_t, 3>> tris;
  std::size_t faces = 0;
  bool bad_index = false;

  OpenMesh::VertexHandle add_vertex(const OpenMesh::Vec3f& p) override { return add_vertex(OpenMesh::Vec3d(p)); }
  OpenMesh::VertexHandle add_vertex(const OpenMesh::Vec3d& p) override {
    points.emplace_back(p[0], p[1], p[2]);
    return OpenMesh::VertexHandle(static_cast<int>(points.size() - 1));
  }
  OpenMesh::VertexHandle add_vertex() override { return add_vertex(OpenMesh::Vec3d(0, 0, 0)); }
  OpenMesh::HalfedgeHandle add_edge(OpenMesh::VertexHandle, OpenMesh::VertexHandle) override { return OpenMesh::HalfedgeHandle(); }
  OpenMesh::FaceHandle add_face(const VHandles& idx) override {
    for (const auto& h : idx)
      if (!h.is_valid() || static_cast<std::size_t>(h.idx()) >= points.size()) bad_index = true;
    for (std::size_t k = 2; k < idx.size(); ++k) tris.push_back({idx[0].idx(), idx[k - 1].idx(), idx[k].idx()});
    return OpenMesh::FaceHandle(static_cast<int>(faces++));
  }
  OpenMesh::FaceHandle add_face(OpenMesh::HalfedgeHandle) override { return OpenMesh::FaceHandle(); }
  void add_face_texcoords(OpenMesh::FaceHandle, OpenMesh::VertexHandle, const std::vector<OpenMesh::Vec2f>&) override {}
  void add_face_texcoords(OpenMesh::FaceHandle, OpenMesh::VertexHandle, const std::vector<OpenMesh::Vec3f>&) override {}
  void set_face_texindex(OpenMesh::FaceHandle, int) override {}
  void set_point(OpenMesh::VertexHandle h, const OpenMesh::Vec3f& p) override {
    if (h.is_valid() && static_cast<std::size_t>(h.idx()) < points.size()) points[static_cast<std::size_t>(h.idx())] = {p[0], p[1], p[2]};
  }
  void set_halfedge(OpenMesh::VertexHandle, OpenMesh::HalfedgeHandle) override {}
  void set_normal(OpenMesh::VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_normal(OpenMesh::VertexHandle, const OpenMesh::Vec3d&) override {}
  void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec4f&) override {}
  void set_texcoord(OpenMesh::VertexHandle, const OpenMesh::Vec2f&) override {}
  void set_status(OpenMesh::VertexHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_next(OpenMesh::HalfedgeHandle, OpenMesh::HalfedgeHandle) override {}
  void set_face(OpenMesh::HalfedgeHandle, OpenMesh::FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(OpenMesh::HalfedgeHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(OpenMesh::VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_texcoord(OpenMesh::HalfedgeHandle, const OpenMesh::Vec3f&) override {}
  void set_status(OpenMesh::HalfedgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec3f&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec4f&) override {}
  void set_status(OpenMesh::EdgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_normal(OpenMesh::FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_normal(OpenMesh::FaceHandle, const OpenMesh::Vec3d&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec4f&) override {}
  void set_status(OpenMesh::FaceHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}
  bool is_triangle_mesh() const override { return false; }
  size_t n_vertices() const override { return points.size(); }
  size_t n_faces() const override { return faces; }
  size_t n_edges() const override { return 0; }
};

}  // namespace

std::vector<Part> read_ply_off(const std::string& path) {
  {  // the header is checked here first: precise messages, and no absurd allocation inside OpenMesh
    const std::string bytes = read_bytes(path, "a mesh file");
    if (lower_ext(path) == ".ply") check_ply_header(bytes, path);
    else check_off_header(bytes, path);
  }
  SoupImporter imp;
  OpenMesh::IO::Options opt;
  OpenMesh::IO::BaseImporter& base = imp;
  omerr().disable();
  omlog().disable();
  const bool ok = OpenMesh::IO::IOManager().read(path, base, opt);
  if (!ok) throw InputError(path + ": not a readable " + lower_ext(path).substr(1) + " file (malformed header or data)");
  if (imp.bad_index) throw InputError(path + ": a face refers to a vertex that does not exist");
  Part p;
  p.V.resize(static_cast<Eigen::Index>(imp.points.size()), 3);
  for (std::size_t i = 0; i < imp.points.size(); ++i) p.V.row(static_cast<Eigen::Index>(i)) = imp.points[i].transpose();
  p.F.resize(static_cast<Eigen::Index>(imp.tris.size()), 3);
  for (std::size_t i = 0; i < imp.tris.size(); ++i)
    p.F.row(static_cast<Eigen::Index>(i)) << imp.tris[i][0], imp.tris[i][1], imp.tris[i][2];
  std::vector<Part> out;
  out.push_back(std::move(p));
  return out;
}

}  // namespace kx::detail
