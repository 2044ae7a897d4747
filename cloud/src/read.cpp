// Reading point-cloud assemblies: each file is checked byte by byte first (check.h), then read by PCL's
// PCD and PLY readers into a pcl::PCLPointCloud2, which is converted field by field into plain arrays.
#include "kx/core/parallel.h"
#include "kx/cloud/cloud.h"

#include "check.h"
#include "kx/core/reading.h"
#include "internal.h"
#include "kx/mesh/check.h"
#include "kx/mesh/io.h"

#include <pcl/PCLPointCloud2.h>
#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <map>
#include <mutex>
#include <sstream>
#include <streambuf>
#include <thread>

namespace fs = std::filesystem;

namespace kx::cloud {

void quiet_pcl() {
  static std::once_flag once;
  std::call_once(once, [] { pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS); });
}

namespace {


// At most `limit` bytes from the start of a regular file ("" for anything else, never blocking).
std::string read_prefix(const std::string& path, std::size_t limit) {
  std::error_code ec;
  if (!fs::is_regular_file(fs::status(path, ec))) return {};
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return {};
  std::string s(limit, '\0');
  s.resize(std::fread(s.data(), 1, limit, f));
  std::fclose(f);
  return s;
}

std::string read_bytes(const std::string& path) { return kx::read_bytes(path, "a point-cloud file"); }

// A PLY is a cloud when its header declares vertices and no faces.
bool ply_is_cloud(const std::string& path) {
  const detail::PlyKind k = detail::scan_ply_header(read_prefix(path, 1 << 16));
  return k.header_ok && k.has_vertices && !k.has_faces;
}

// A read-only stream over bytes held elsewhere.
struct ViewBuf : std::streambuf {
  ViewBuf(const char* b, std::size_t n) {
    char* p = const_cast<char*>(b);
    setg(p, p, p + n);
  }
};

double value_at(const pcl::PCLPointCloud2& c, std::size_t i, const pcl::PCLPointField& f) {
  const std::uint8_t* p = c.data.data() + i * c.point_step + f.offset;
  auto as = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return static_cast<double>(v);
  };
  switch (f.datatype) {
    case pcl::PCLPointField::INT8: return as(std::int8_t{});
    case pcl::PCLPointField::UINT8: return as(std::uint8_t{});
    case pcl::PCLPointField::INT16: return as(std::int16_t{});
    case pcl::PCLPointField::UINT16: return as(std::uint16_t{});
    case pcl::PCLPointField::INT32: return as(std::int32_t{});
    case pcl::PCLPointField::UINT32: return as(std::uint32_t{});
    case pcl::PCLPointField::FLOAT32: return as(float{});
    case pcl::PCLPointField::FLOAT64: return as(double{});
    default: return std::numeric_limits<double>::quiet_NaN();
  }
}

std::size_t type_bytes(std::uint8_t t) {
  switch (t) {
    case pcl::PCLPointField::INT8:
    case pcl::PCLPointField::UINT8: return 1;
    case pcl::PCLPointField::INT16:
    case pcl::PCLPointField::UINT16: return 2;
    case pcl::PCLPointField::INT32:
    case pcl::PCLPointField::UINT32:
    case pcl::PCLPointField::FLOAT32: return 4;
    case pcl::PCLPointField::FLOAT64: return 8;
    default: return 0;
  }
}

std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// Positions and (when the file has usable ones) normals from PCL's cloud; the file's checks on values.
CloudPart to_part(const pcl::PCLPointCloud2& c, const std::string& path, std::vector<std::string>& warnings) {
  auto field = [&](const char* name) -> const pcl::PCLPointField* {
    for (const auto& f : c.fields)
      if (f.name == name) return &f;
    return nullptr;
  };
  const std::size_t n = static_cast<std::size_t>(c.width) * c.height;
  const pcl::PCLPointField* xyz[3] = {field("x"), field("y"), field("z")};
  const pcl::PCLPointField* nrm[3] = {field("normal_x"), field("normal_y"), field("normal_z")};
  for (const auto* f : xyz)
    if (!f) throw InputError(path + ": no x, y and z fields (not a point cloud)");
  auto fits = [&](const pcl::PCLPointField* f) {
    return f && type_bytes(f->datatype) > 0 && f->count >= 1 && f->offset + type_bytes(f->datatype) <= c.point_step;
  };
  for (const auto* f : xyz)
    if (!fits(f)) throw InputError(path + ": x, y and z must be numeric fields of one value each");
  if (c.data.size() < n * c.point_step) throw InputError(path + ": PCL read fewer bytes than the header declares (corrupt)");
  if (static_cast<long>(n) < kMinCloudPoints)
    throw InputError(path + ": only " + std::to_string(n) + " points (a cloud part needs at least " + std::to_string(kMinCloudPoints) + ")");

  CloudPart part;
  part.name = fs::path(path).stem().string();
  part.source = path;
  part.P.resize(static_cast<Eigen::Index>(n), 3);
  for (std::size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      const double v = value_at(c, i, *xyz[k]);
      if (!std::isfinite(v)) throw InputError(path + ": point " + std::to_string(i) + " has a non-finite coordinate (" + number(v) + ")");
      if (std::abs(v) > kMaxCoordinate)
        throw InputError(path + ": point " + std::to_string(i) + " has an absurd coordinate (" + number(v) + "; limit " + number(kMaxCoordinate) +
                         " model units)");
      part.P(static_cast<Eigen::Index>(i), k) = v;
    }
  if (fits(nrm[0]) && fits(nrm[1]) && fits(nrm[2])) {
    Vertices N(static_cast<Eigen::Index>(n), 3);
    std::size_t bad = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d v(value_at(c, i, *nrm[0]), value_at(c, i, *nrm[1]), value_at(c, i, *nrm[2]));
      const double len = v.norm();
      if (!std::isfinite(len) || len < 1e-12) {
        ++bad;
        N.row(static_cast<Eigen::Index>(i)).setZero();
      } else {
        N.row(static_cast<Eigen::Index>(i)) = (v / len).transpose();
      }
    }
    if (bad == 0) {
      part.N = std::move(N);
      part.normals_from_file = true;
    } else {
      warnings.push_back(path + " (part '" + part.name + "'): " + std::to_string(bad) + " of " + std::to_string(n) +
                         " normals in the file are not usable (non-finite or zero); normals estimated instead");
    }
  }
  return part;
}

CloudPart read_pcd(const std::string& path, std::vector<std::string>& warnings) {
  const std::string bytes = read_bytes(path);
  const detail::PcdLayout L = detail::check_pcd(bytes, path);
  quiet_pcl();
  pcl::PCDReader reader;
  pcl::PCLPointCloud2 cloud;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0, data_type = 0;
  unsigned int data_idx = 0;
  std::istringstream header(L.canonical_header);
  if (reader.readHeader(header, cloud, origin, orientation, version, data_type, data_idx) != 0 ||
      cloud.width * static_cast<std::size_t>(cloud.height) != L.points || cloud.point_step != L.point_step)
    throw InputError(path + ": PCL cannot read this PCD header");
  int res = 0;
  if (L.data == detail::PcdData::ascii) {
    ViewBuf buf(L.canonical_ascii.data(), L.canonical_ascii.size());
    std::istream in(&buf);
    res = reader.readBodyASCII(in, cloud, version);
  } else {
    res = reader.readBodyBinary(reinterpret_cast<const unsigned char*>(bytes.data() + L.body), cloud, version,
                                L.data == detail::PcdData::binary_compressed, 0);
  }
  if (res != 0)
    throw InputError(path + (L.data == detail::PcdData::binary_compressed ? ": binary_compressed data is corrupt (it does not decompress to the declared size)"
                                                                          : ": PCL cannot read this PCD body"));
  return to_part(cloud, path, warnings);
}

CloudPart read_ply(const std::string& path, std::vector<std::string>& warnings) {
  {
    const std::string bytes = read_bytes(path);
    detail::check_ply_cloud(bytes, path);
  }
  quiet_pcl();
  pcl::PLYReader reader;
  pcl::PCLPointCloud2 cloud;
  int res = -1;
  try {
    res = reader.read(path, cloud);
  } catch (const std::exception& e) {
    throw InputError(path + ": PCL cannot read this PLY (" + e.what() + ")");
  }
  if (res != 0) throw InputError(path + ": PCL cannot read this PLY");
  return to_part(cloud, path, warnings);
}

CloudPart read_cloud_file(const std::string& path, std::vector<std::string>& warnings) {
  const std::string e = lower_ext(path);
  if (e == ".pcd") return read_pcd(path, warnings);
  if (e == ".ply") return read_ply(path, warnings);
  throw InputError(path + ": not a point-cloud file (expected .pcd, or .ply without faces)");
}

}  // namespace

bool is_cloud_input(const std::string& path) {
  std::error_code ec;
  const std::string e = lower_ext(path);
  const fs::file_status st = fs::status(path, ec);
  if (fs::is_directory(st)) {
    for (fs::directory_iterator it(path, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string f = it->path().string(), fe = lower_ext(it->path());
      if (fe == ".pcd" || (fe == ".ply" && ply_is_cloud(f))) return true;
    }
    return false;
  }
  if (e == ".pcd") return true;
  return e == ".ply" && ply_is_cloud(path);
}

CloudAssembly read_cloud_assembly(const std::string& path) {
  CloudAssembly a;
  a.source = path;
  std::error_code ec;
  if (!fs::exists(path, ec)) missing(path, "no such file or folder");
  std::vector<std::string> files;
  if (fs::is_directory(path, ec)) {
    std::vector<std::string> meshes;
    for (fs::directory_iterator it(path, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string f = it->path().string(), fe = lower_ext(it->path());
      std::error_code ec2;
      const bool regular = fs::is_regular_file(fs::status(f, ec2));
      if (fe == ".pcd") files.push_back(f);
      else if (fe == ".ply") {
        // A PLY whose header cannot be read, or that is no regular file, is taken as a cloud: reading it says what is wrong.
        const detail::PlyKind k = detail::scan_ply_header(read_prefix(f, 1 << 16));
        if (regular && k.header_ok && k.has_faces) meshes.push_back(f);
        else files.push_back(f);
      } else if (is_mesh_file(f)) {
        meshes.push_back(f);
      }
    }
    if (ec) throw InputError(path + ": cannot list folder (" + ec.message() + ")");
    std::sort(files.begin(), files.end());
    std::sort(meshes.begin(), meshes.end());
    if (files.empty()) throw InputError(path + ": folder holds no point clouds (.pcd, or .ply without faces)");
    if (!meshes.empty())
      throw InputError(path + ": mixes mesh files (" + meshes.front() + ") with point clouds (" + files.front() +
                       "); an assembly is either meshes or clouds");
    std::map<std::string, std::string> seen;
    for (const auto& f : files) {
      const auto [it, inserted] = seen.emplace(fs::path(f).stem().string(), f);
      if (!inserted) throw InputError("duplicate part name '" + it->first + "': " + it->second + " and " + f);
    }
  } else {
    files.push_back(path);
  }

  // Files are read in parallel, one per task; normals are then estimated part by part (each estimation
  // uses every core itself).
  a.parts.resize(files.size());
  std::vector<std::vector<std::string>> warn(files.size());
  // The first file in sorted order that fails is the one reported.
  parallel_for(files.size(), [&](std::size_t k) { a.parts[k] = read_cloud_file(files[k], warn[k]); });
  for (auto& w : warn) a.warnings.insert(a.warnings.end(), w.begin(), w.end());
  for (auto& p : a.parts)
    if (!p.normals_from_file) estimate_normals(p);
  return a;
}

}  // namespace kx::cloud
