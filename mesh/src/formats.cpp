// The registry of mesh input formats (MeshFormat in io.h): each format's extensions and its reader.
// A new format is a reader in a file of its own and one entry in mesh_formats() below; read_assembly,
// is_mesh_file and the messages that list what kinex reads all follow the list.
#include "formats.h"

#include "kx/core/reading.h"
#include "parse.h"
#include "step.h"

#include <algorithm>
#include <utility>

namespace kx {
namespace {

Part to_part(detail::Soup&& s) {
  Part p;
  p.V.resize(static_cast<Eigen::Index>(s.V.size() / 3), 3);
  std::copy(s.V.begin(), s.V.end(), p.V.data());
  std::vector<double>().swap(s.V);  // released before the faces are copied: a lower peak
  p.F.resize(static_cast<Eigen::Index>(s.F.size() / 3), 3);
  std::copy(s.F.begin(), s.F.end(), p.F.data());
  return p;
}

std::vector<Part> read_stl(const std::string& path) {
  kx::require_regular_file(path, "a mesh file");
  std::vector<Part> out;
  out.push_back(to_part(detail::read_stl_file(path)));
  return out;
}

std::vector<Part> read_obj(const std::string& path) {
  std::vector<Part> out;
  for (auto& o : detail::parse_obj(kx::read_bytes(path, "a mesh file"), path)) {
    out.push_back(to_part(std::move(o.soup)));
    out.back().name = o.name;
  }
  return out;
}

}  // namespace

const std::vector<MeshFormat>& mesh_formats() {
  static const std::vector<MeshFormat> all{
      {"STL", {".stl"}, &read_stl, nullptr},
      {"OBJ", {".obj"}, &read_obj, nullptr},
      {"PLY", {".ply"}, &detail::read_ply_off, nullptr},
      {"OFF", {".off"}, &detail::read_ply_off, nullptr},
      {"STEP", {".step", ".stp"}, nullptr, &detail::read_step},
  };
  return all;
}

const MeshFormat* mesh_format(const std::string& path) {
  const std::string e = kx::lower_ext(path);
  for (const MeshFormat& f : mesh_formats())
    if (std::find(f.extensions.begin(), f.extensions.end(), e) != f.extensions.end()) return &f;
  return nullptr;
}

bool is_mesh_file(const std::string& path) {
  const MeshFormat* f = mesh_format(path);
  return f && f->objects;
}

bool is_step_file(const std::string& path) {
  const MeshFormat* f = mesh_format(path);
  return f && f->assembly;
}

std::string mesh_extensions(bool part_files_only, const std::string& last_joint) {
  std::vector<std::string> e;
  for (const MeshFormat& f : mesh_formats())
    if (!part_files_only || f.objects) e.insert(e.end(), f.extensions.begin(), f.extensions.end());
  std::string s;
  for (std::size_t i = 0; i < e.size(); ++i) s += (i == 0 ? "" : i + 1 == e.size() ? last_joint : ", ") + e[i];
  return s;
}

}  // namespace kx
