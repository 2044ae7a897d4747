// Reading an assembly: a folder of part files, one part file, or a whole-assembly file (STEP), each file
// through its format's reader in the registry (formats.cpp), every part checked (check.cpp).
#include "kx/core/parallel.h"
#include "kx/mesh/io.h"

#include "kx/mesh/check.h"
#include "kx/core/files.h"
#include "kx/core/reading.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cstring>
#include <filesystem>

namespace fs = std::filesystem;

namespace kx {

namespace {

const MeshFormat& format_of(const std::string& path) {
  const MeshFormat* f = mesh_format(path);
  if (!f)
    throw InputError(path + ": unsupported file type '" + lower_ext(path) + "' (expected " + mesh_extensions(false) + ")");
  return *f;
}

}  // namespace

Part read_mesh_file(const std::string& path) {
  const MeshFormat& f = format_of(path);
  if (!f.objects) throw InputError(path + ": a " + f.name + " file is a whole assembly, not one part (read it as the input)");
  std::vector<Part> objects = f.objects(path);
  Part p;
  if (objects.size() == 1) {
    p = std::move(objects[0]);
  } else {  // all groups of an OBJ together
    Eigen::Index nv = 0, nf = 0;
    for (const Part& o : objects) nv += o.V.rows(), nf += o.F.rows();
    p.V.resize(nv, 3);
    p.F.resize(nf, 3);
    Eigen::Index v = 0, t = 0;
    for (const Part& o : objects) {
      p.V.middleRows(v, o.V.rows()) = o.V;
      p.F.middleRows(t, o.F.rows()) = o.F.array() + static_cast<std::int32_t>(v);
      v += o.V.rows();
      t += o.F.rows();
    }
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
  const bool folder = fs::is_directory(path, ec);
  const MeshFormat* whole = folder ? nullptr : mesh_format(path);
  if (whole && whole->assembly) {
    a = whole->assembly(path, opt, tree);  // the file's own unit
    check_unique_names(a.parts);
    std::vector<std::vector<std::string>> warn(a.parts.size());
    a.reports.resize(a.parts.size());
    parallel_for(a.parts.size(), [&](std::size_t k) { a.reports[k] = check_part(a.parts[k], warn[k]); });
    for (auto& w : warn) a.warnings.insert(a.warnings.end(), w.begin(), w.end());
    return a;
  }
  if (folder) {
    std::vector<std::string> files;  // a folder named like a mesh file is listed too: reading it says what it is
    for (fs::directory_iterator it(path, ec), end; !ec && it != end; it.increment(ec))
      if (is_mesh_file(it->path().string())) files.push_back(it->path().string());
    if (ec) throw InputError(path + ": cannot list folder (" + ec.message() + ")");
    std::sort(files.begin(), files.end());
    if (files.empty()) throw InputError(path + ": folder holds no mesh files (" + mesh_extensions(true, ", ") + ")");
    // Files are read and checked in parallel, one per task; results and warnings keep file order.
    a.parts.resize(files.size());
    a.reports.resize(files.size());
    std::vector<std::vector<std::string>> warn(files.size());
    // The first file in sorted order that fails is the one reported.
    parallel_for(files.size(), [&](std::size_t k) {
      a.parts[k] = read_mesh_file(files[k]);
      a.reports[k] = check_part(a.parts[k], warn[k]);
    });
    check_unique_names(a.parts);
    for (auto& w : warn) a.warnings.insert(a.warnings.end(), w.begin(), w.end());
    return a;
  }
  // One part file: a part per object (a multi-object OBJ), named by the object, else by the file.
  const std::string stem = fs::path(path).stem().string();
  for (Part& p : format_of(path).objects(path)) {
    p.source = p.name.empty() ? path : path + "#" + p.name;
    if (p.name.empty()) p.name = stem;
    a.parts.push_back(std::move(p));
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
