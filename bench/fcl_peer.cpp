// kx_fcl_peer: the contact benchmark's peer. Reads every binary STL in a folder, builds one FCL
// BVHModel<OBBRSS> per part, and collides every pair of parts whose bounding boxes overlap, with all
// contacts enabled. Prints one JSON line: phase times, touching part pairs, intersecting triangle pairs.
//
//   kx_fcl_peer DIR [--tolerance T]
//
// FCL answers a weaker query than `kinex contacts`: it reports triangle pairs that intersect, not
// those that face each other within a tolerance. T only widens the bounding-box test that picks the
// part pairs handed to fcl::collide (default 0).
#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/math/bv/OBBRSS.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
using Model = fcl::BVHModel<fcl::OBBRSSd>;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

struct Mesh {
  std::vector<fcl::Vector3d> V;
  std::vector<fcl::Triangle> F;
};

struct Part {
  std::string name;
  std::size_t triangles = 0, vertices = 0;
  fcl::Vector3d lo, hi;
  std::shared_ptr<Model> model;
};

std::vector<char> read_file(const fs::path& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw std::runtime_error(path.string() + ": cannot open");
  std::vector<char> buf(static_cast<std::size_t>(fs::file_size(path)));
  const std::size_t got = std::fread(buf.data(), 1, buf.size(), f);
  std::fclose(f);
  if (got != buf.size()) throw std::runtime_error(path.string() + ": short read");
  return buf;
}

// Open-addressing table from a vertex's three coordinate bit patterns to its index.
class Welder {
 public:
  explicit Welder(std::size_t max_vertices) {
    std::size_t cap = 16;
    while (cap < max_vertices + max_vertices / 2) cap <<= 1;
    slots_.assign(cap, -1);
    mask_ = cap - 1;
    keys_.reserve(max_vertices);
  }

  std::int32_t index(const std::array<float, 3>& p) {
    std::array<std::uint32_t, 3> k{};
    for (int i = 0; i < 3; ++i) k[i] = std::bit_cast<std::uint32_t>(p[i] + 0.0f);  // -0 welds with +0
    std::uint64_t h = (static_cast<std::uint64_t>(k[0]) * 0x9E3779B97F4A7C15ull) ^
                      (static_cast<std::uint64_t>(k[1]) * 0xC2B2AE3D27D4EB4Full) ^
                      (static_cast<std::uint64_t>(k[2]) * 0x165667B19E3779F9ull);
    h ^= h >> 29;
    for (std::size_t s = h & mask_;; s = (s + 1) & mask_) {
      const std::int32_t v = slots_[s];
      if (v < 0) {
        slots_[s] = static_cast<std::int32_t>(keys_.size());
        keys_.push_back(k);
        return slots_[s];
      }
      if (keys_[static_cast<std::size_t>(v)] == k) return v;
    }
  }

 private:
  std::vector<std::int32_t> slots_;
  std::vector<std::array<std::uint32_t, 3>> keys_;
  std::size_t mask_ = 0;
};

Mesh read_binary_stl(const fs::path& path) {
  const std::vector<char> buf = read_file(path);
  if (buf.size() < 84) throw std::runtime_error(path.string() + ": not a binary STL (shorter than 84 bytes)");
  std::uint32_t n = 0;
  std::memcpy(&n, buf.data() + 80, 4);
  if (buf.size() != 84 + 50 * static_cast<std::size_t>(n))
    throw std::runtime_error(path.string() + ": not a binary STL (size does not match its triangle count)");

  Mesh m;
  m.F.reserve(n);
  m.V.reserve(n / 2 + 16);
  Welder weld(3 * static_cast<std::size_t>(n));
  const char* rec = buf.data() + 84;
  for (std::uint32_t t = 0; t < n; ++t, rec += 50) {
    std::array<float, 9> c;
    std::memcpy(c.data(), rec + 12, sizeof c);
    std::array<std::int32_t, 3> ix{};
    for (int k = 0; k < 3; ++k) {
      const std::array<float, 3> p{c[3 * k], c[3 * k + 1], c[3 * k + 2]};
      for (float x : p)
        if (!std::isfinite(x)) throw std::runtime_error(path.string() + ": non-finite coordinate");
      ix[k] = weld.index(p);
      if (static_cast<std::size_t>(ix[k]) == m.V.size()) m.V.emplace_back(p[0], p[1], p[2]);
    }
    if (ix[0] == ix[1] || ix[1] == ix[2] || ix[0] == ix[2]) continue;  // degenerate after welding
    m.F.emplace_back(static_cast<std::size_t>(ix[0]), static_cast<std::size_t>(ix[1]), static_cast<std::size_t>(ix[2]));
  }
  if (m.F.empty()) throw std::runtime_error(path.string() + ": no usable triangles");
  return m;
}

bool has_stl_extension(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e == ".stl";
}

std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char u[8];
      std::snprintf(u, sizeof u, "\\u%04x", c);
      out += u;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

int usage() {
  std::fprintf(stderr, "usage: kx_fcl_peer DIR [--tolerance T]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string dir;
  double tolerance = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--tolerance" && i + 1 < argc) {
      char* end = nullptr;
      tolerance = std::strtod(argv[++i], &end);
      if (*end || !(tolerance >= 0)) return usage();
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (dir.empty() && !a.starts_with("-")) {
      dir = a;
    } else {
      return usage();
    }
  }
  if (dir.empty()) return usage();

  try {
    const auto t_start = Clock::now();
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file() && has_stl_extension(e.path())) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    if (files.empty()) throw std::runtime_error(dir + ": no .stl files");

    double read_s = 0, build_s = 0;
    std::vector<Part> parts;
    parts.reserve(files.size());
    for (const auto& f : files) {
      auto t0 = Clock::now();
      Mesh m = read_binary_stl(f);
      read_s += seconds_since(t0);

      Part p;
      p.name = f.stem().string();
      p.triangles = m.F.size();
      p.vertices = m.V.size();
      p.lo = fcl::Vector3d::Constant(std::numeric_limits<double>::infinity());
      p.hi = -p.lo;
      for (const auto& v : m.V) {
        p.lo = p.lo.cwiseMin(v);
        p.hi = p.hi.cwiseMax(v);
      }
      t0 = Clock::now();
      p.model = std::make_shared<Model>();
      p.model->beginModel(static_cast<int>(m.F.size()), static_cast<int>(m.V.size()));
      p.model->addSubModel(m.V, m.F);
      p.model->endModel();
      build_s += seconds_since(t0);
      parts.push_back(std::move(p));
    }

    const auto t_collide = Clock::now();
    std::vector<fcl::CollisionObjectd> objects;
    objects.reserve(parts.size());
    for (const auto& p : parts) objects.emplace_back(p.model, fcl::Transform3d::Identity());

    fcl::CollisionRequestd request(std::numeric_limits<std::size_t>::max(), true);
    std::size_t aabb_pairs = 0, triangle_pairs = 0;
    std::string pair_json;
    int touching = 0;
    for (std::size_t i = 0; i < parts.size(); ++i)
      for (std::size_t j = i + 1; j < parts.size(); ++j) {
        const Part &a = parts[i], &b = parts[j];
        if (((a.lo.array() - tolerance) > b.hi.array()).any() || ((b.lo.array() - tolerance) > a.hi.array()).any()) continue;
        ++aabb_pairs;
        fcl::CollisionResultd result;
        fcl::collide(&objects[i], &objects[j], request, result);
        if (!result.isCollision()) continue;
        // One or two contact points per intersecting triangle pair, added one after the other.
        std::size_t tp = 0, na = 0, nb = 0;
        std::vector<char> in_a(a.triangles, 0), in_b(b.triangles, 0);
        for (std::size_t k = 0; k < result.numContacts(); ++k) {
          const auto& c = result.getContact(k);
          if (k > 0 && result.getContact(k - 1).b1 == c.b1 && result.getContact(k - 1).b2 == c.b2) continue;
          ++tp;
          auto& fa = in_a[static_cast<std::size_t>(c.b1)];
          auto& fb = in_b[static_cast<std::size_t>(c.b2)];
          na += !fa;
          nb += !fb;
          fa = fb = 1;
        }
        triangle_pairs += tp;
        ++touching;
        char buf[160];
        std::snprintf(buf, sizeof buf, "],\"triangle_pairs\":%zu,\"triangles\":[%zu,%zu]}", tp, na, nb);
        if (!pair_json.empty()) pair_json += ",";
        pair_json += "{\"parts\":[" + json_string(a.name) + "," + json_string(b.name) + buf;
      }
    const double collide_s = seconds_since(t_collide);
    const double total_s = seconds_since(t_start);

    std::size_t tris = 0, verts = 0;
    for (const auto& p : parts) {
      tris += p.triangles;
      verts += p.vertices;
    }
    std::printf(
        "{\"peer\":\"fcl %s BVHModel<OBBRSS>\",\"parts\":%zu,\"triangles\":%zu,\"vertices\":%zu,\"tolerance\":%.17g,"
        "\"read_s\":%.6f,\"build_s\":%.6f,\"collide_s\":%.6f,\"total_s\":%.6f,\"aabb_pairs\":%zu,"
        "\"touching_pairs\":%d,\"intersecting_triangle_pairs\":%zu,\"pairs\":[%s]}\n",
        FCL_VERSION, parts.size(), tris, verts, tolerance, read_s, build_s, collide_s, total_s, aabb_pairs, touching,
        triangle_pairs, pair_json.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kx_fcl_peer: error: %s\n", e.what());
    return 1;
  }
}
