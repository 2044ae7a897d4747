// Readers: STL (binary and ASCII) and OBJ (with groups) are parsed here, so every malformation gets a
// precise message and the parsers can be fuzzed; PLY and OFF go through OpenMesh's readers into a
// triangle-soup importer (no half-edge structure, so no face is dropped for being non-manifold).
#include "kx/core/parallel.h"
#include "kx/mesh/io.h"

#include <Eigen/Geometry>

#include "kx/mesh/check.h"
#include "kx/core/files.h"
#include "files.h"
#include "parse.h"
#include "step.h"

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>

#include <algorithm>
#include <atomic>
#include <exception>
#include <thread>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace kx {

namespace {

using detail::lower_ext;
using detail::missing;
void require_regular_file(const std::string& path) { detail::require_regular_file(path, "a mesh file"); }

std::string read_bytes(const std::string& path) {
  require_regular_file(path);
  std::error_code ec;
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError(path + ": cannot open for reading (" + std::strerror(errno) + ")");
  std::string s;
  char chunk[1 << 16];
  const auto size = fs::file_size(path, ec);
  if (!ec) s.reserve(static_cast<std::size_t>(size));
  for (std::size_t got; (got = std::fread(chunk, 1, sizeof chunk, f)) > 0;) s.append(chunk, got);
  const bool bad = std::ferror(f) != 0;
  std::fclose(f);
  if (bad) throw InputError(path + ": read error (" + std::strerror(errno) + ")");
  return s;
}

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

Part read_with_openmesh(const std::string& path) {
  {  // the header is checked here first: precise messages, and no absurd allocation inside OpenMesh
    const std::string bytes = read_bytes(path);
    if (lower_ext(path) == ".ply") detail::check_ply_header(bytes, path);
    else detail::check_off_header(bytes, path);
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
  return p;
}

Part to_part(detail::Soup&& s) {
  Part p;
  p.V.resize(static_cast<Eigen::Index>(s.V.size() / 3), 3);
  std::copy(s.V.begin(), s.V.end(), p.V.data());
  std::vector<double>().swap(s.V);  // released before the faces are copied: a lower peak
  p.F.resize(static_cast<Eigen::Index>(s.F.size() / 3), 3);
  std::copy(s.F.begin(), s.F.end(), p.F.data());
  return p;
}

}  // namespace

bool is_step_file(const std::string& path) {
  const std::string e = lower_ext(path);
  return e == ".step" || e == ".stp";
}

bool is_mesh_file(const std::string& path) {
  const std::string e = lower_ext(path);
  return e == ".stl" || e == ".obj" || e == ".ply" || e == ".off";
}

Part read_mesh_file(const std::string& path) {
  const std::string e = lower_ext(path);
  Part p;
  if (e == ".stl") {
    require_regular_file(path);
    p = to_part(detail::read_stl_file(path));
  } else if (e == ".obj") {
    auto objects = detail::parse_obj(read_bytes(path), path);
    detail::Soup all;
    for (auto& o : objects) {
      const std::int32_t base = static_cast<std::int32_t>(all.V.size() / 3);
      all.V.insert(all.V.end(), o.soup.V.begin(), o.soup.V.end());
      for (std::int32_t i : o.soup.F) all.F.push_back(i + base);
    }
    p = to_part(std::move(all));
  } else if (e == ".ply" || e == ".off") {
    p = read_with_openmesh(path);
  } else {
    throw InputError(path + ": unsupported file type '" + e + "' (expected .stl, .obj, .ply or .off)");
  }
  p.name = fs::path(path).stem().string();
  p.source = path;
  return p;
}

Assembly read_assembly(const std::string& path, const ReadOptions& opt) { return read_assembly(path, opt, nullptr); }

Assembly read_assembly(const std::string& path, const ReadOptions& opt, StepTree* tree) {
  if (tree) *tree = StepTree{};
  if (!opt.units.empty() && opt.units != "mm" && opt.units != "m" && opt.units != "in")
    throw UsageError("--units must be mm, m or in, not '" + opt.units + "'");
  Assembly a;
  a.source = path;
  a.units = opt.units.empty() ? "mm" : opt.units;
  std::error_code ec;
  if (!fs::exists(path, ec)) missing(path, "no such file or folder");
  if (!fs::is_directory(path, ec) && is_step_file(path)) {
    a = detail::read_step(path, opt, tree);  // the file's own unit
    check_unique_names(a.parts);
    std::vector<std::vector<std::string>> warn(a.parts.size());
    a.reports.resize(a.parts.size());
    parallel_for(a.parts.size(), [&](std::size_t k) { a.reports[k] = check_part(a.parts[k], warn[k]); });
    for (auto& w : warn) a.warnings.insert(a.warnings.end(), w.begin(), w.end());
    return a;
  }
  if (fs::is_directory(path, ec)) {
    std::vector<std::string> files;  // a folder named like a mesh file is listed too: reading it says what it is
    for (fs::directory_iterator it(path, ec), end; !ec && it != end; it.increment(ec))
      if (is_mesh_file(it->path().string())) files.push_back(it->path().string());
    if (ec) throw InputError(path + ": cannot list folder (" + ec.message() + ")");
    std::sort(files.begin(), files.end());
    if (files.empty()) throw InputError(path + ": folder holds no mesh files (.stl, .obj, .ply, .off)");
    // Files are read and checked in parallel, one per task; results and warnings keep file order.
    a.parts.resize(files.size());
    a.reports.resize(files.size());
    std::vector<std::vector<std::string>> warn(files.size());
    std::vector<std::exception_ptr> errors(files.size());
    std::atomic<std::size_t> next{0};
    // The first file in sorted order that fails is the one reported.
    parallel_for(files.size(), [&](std::size_t k) {
      a.parts[k] = read_mesh_file(files[k]);
      a.reports[k] = check_part(a.parts[k], warn[k]);
    });
    check_unique_names(a.parts);
    for (auto& w : warn) a.warnings.insert(a.warnings.end(), w.begin(), w.end());
    return a;
  } else if (lower_ext(path) == ".obj") {
    auto objects = detail::parse_obj(read_bytes(path), path);
    const std::string stem = fs::path(path).stem().string();
    for (auto& o : objects) {
      Part p = to_part(std::move(o.soup));
      p.name = o.name.empty() ? stem : o.name;
      p.source = o.name.empty() ? path : path + "#" + o.name;
      a.parts.push_back(std::move(p));
    }
  } else {
    a.parts.push_back(read_mesh_file(path));
  }
  check_unique_names(a.parts);
  for (Part& p : a.parts) a.reports.push_back(check_part(p, a.warnings));
  return a;
}

void write_stl(const std::string& path, const Vertices& V, const Faces& F, const std::string& header) {
  std::string out(84 + 50 * static_cast<std::size_t>(F.rows()), '\0');
  std::memcpy(out.data(), header.data(), std::min<std::size_t>(header.size(), 80));
  const std::uint32_t n = static_cast<std::uint32_t>(F.rows());
  std::memcpy(out.data() + 80, &n, 4);
  char* w = out.data() + 84;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)).transpose(), b = V.row(F(f, 1)).transpose(), c = V.row(F(f, 2)).transpose();
    Eigen::Vector3d nrm = (b - a).cross(c - a);
    if (nrm.norm() > 0) nrm.normalize();
    float vals[12];
    for (int k = 0; k < 3; ++k) {
      vals[k] = static_cast<float>(nrm[k]);
      vals[3 + k] = static_cast<float>(a[k]);
      vals[6 + k] = static_cast<float>(b[k]);
      vals[9 + k] = static_cast<float>(c[k]);
    }
    std::memcpy(w, vals, 48);
    w += 50;
  }
  write_file_atomic(path, out);
}

}  // namespace kx
