#include "kx/gpu/contacts.h"

#include "backend.h"
#include "obbtree.h"

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>

namespace kx::gpu {

Backend parse_backend(const std::string& s) {
  if (s == "auto") return Backend::Auto;
  if (s == "opencl") return Backend::OpenCL;
  if (s == "cpu") return Backend::Cpu;
  throw UsageError("--backend must be auto, opencl or cpu, not '" + s + "'");
}

double default_tolerance(const Assembly& a) { return 2e-4 * bounds(a).diagonal(); }

namespace {
// Candidate triangle pairs are handed to the backend in batches of this many.
constexpr std::size_t kBatchPairs = 1 << 18;
}  // namespace

struct ContactEngine::Impl {
  const Assembly& a;
  std::vector<ObbTree> trees;
  std::vector<Eigen::AlignedBox3d> boxes;
  std::unique_ptr<PairBackend> backend;

  explicit Impl(const Assembly& as) : a(as) {}

  MeshView view(int i) const {
    const Part& p = a.parts[static_cast<std::size_t>(i)];
    return {i, p.V.data(), p.F.data(), static_cast<std::size_t>(p.V.rows()), static_cast<std::size_t>(p.F.rows())};
  }

  PairContact pair(int i, int j, double tol, double cos_facing, std::size_t* candidates) const {
    PairContact pc;
    pc.a = i;
    pc.b = j;
    Eigen::AlignedBox3d bi = boxes[static_cast<std::size_t>(i)];
    bi.min().array() -= tol;
    bi.max().array() += tol;
    if (!bi.intersects(boxes[static_cast<std::size_t>(j)])) return pc;
    const ObbTree& A = trees[static_cast<std::size_t>(i)];
    const ObbTree& B = trees[static_cast<std::size_t>(j)];
    static const double kIdentity[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
    backend->begin(view(i), view(j), kIdentity, tol, cos_facing);
    std::vector<std::uint32_t> buf;
    buf.reserve(2 * kBatchPairs + 2 * 64 * 64);
    std::size_t total = 0;
    const auto& oa = A.order();
    const auto& ob = B.order();
    traverse(A, B, Rigid{}, tol, [&](const ObbNode& la, const ObbNode& lb) {
      for (std::uint32_t x = la.first; x < la.first + la.count; ++x)
        for (std::uint32_t y = lb.first; y < lb.first + lb.count; ++y) {
          buf.push_back(oa[x]);
          buf.push_back(ob[y]);
        }
      if (buf.size() >= 2 * kBatchPairs) {
        backend->add(buf.data(), buf.size() / 2);
        total += buf.size() / 2;
        buf.clear();
      }
    });
    backend->add(buf.data(), buf.size() / 2);
    total += buf.size() / 2;
    std::vector<std::uint8_t> fa, fb;
    backend->finish(fa, fb);
    if (candidates) *candidates += total;
    const Part& pa = a.parts[static_cast<std::size_t>(i)];
    const Part& pb = a.parts[static_cast<std::size_t>(j)];
    auto collect = [](const Part& p, const std::vector<std::uint8_t>& flags, std::vector<std::int32_t>& out, double& area,
                      Eigen::Vector3d& wsum) {
      wsum.setZero();
      area = 0;
      for (std::size_t f = 0; f < flags.size(); ++f) {
        if (!flags[f]) continue;
        out.push_back(static_cast<std::int32_t>(f));
        const Eigen::Vector3d v0 = p.V.row(p.F(static_cast<Eigen::Index>(f), 0)).transpose();
        const Eigen::Vector3d v1 = p.V.row(p.F(static_cast<Eigen::Index>(f), 1)).transpose();
        const Eigen::Vector3d v2 = p.V.row(p.F(static_cast<Eigen::Index>(f), 2)).transpose();
        const double ar = 0.5 * (v1 - v0).cross(v2 - v0).norm();
        area += ar;
        wsum += ar * (v0 + v1 + v2) / 3.0;
      }
    };
    Eigen::Vector3d ca, cb;
    collect(pa, fa, pc.tris_a, pc.area_a, ca);
    collect(pb, fb, pc.tris_b, pc.area_b, cb);
    if (pc.tris_a.empty() || pc.tris_b.empty()) {
      pc.tris_a.clear();
      pc.tris_b.clear();
      return pc;
    }
    const bool a_smaller = pc.area_a <= pc.area_b;
    pc.area = a_smaller ? pc.area_a : pc.area_b;
    const double w = a_smaller ? pc.area_a : pc.area_b;
    pc.centroid = (a_smaller ? ca : cb) / (w > 0 ? w : 1.0);
    return pc;
  }
};

ContactEngine::ContactEngine(const Assembly& a, Backend backend) : impl_(std::make_unique<Impl>(a)) {
  if (backend != Backend::Cpu) {
    std::string why;
    impl_->backend = make_opencl_backend(why);
    if (!impl_->backend && backend == Backend::OpenCL) throw RuntimeFailure("--backend opencl: " + why);
  }
  if (!impl_->backend) impl_->backend = make_cpu_backend();
  impl_->trees.reserve(a.parts.size());
  for (const Part& p : a.parts) {
    impl_->trees.emplace_back(p.V, p.F);
    impl_->boxes.emplace_back(p.V.colwise().minCoeff().transpose(), p.V.colwise().maxCoeff().transpose());
  }
}

ContactEngine::~ContactEngine() = default;

const std::string& ContactEngine::backend_name() const { return impl_->backend->name(); }

PairContact ContactEngine::contact(int i, int j, double tolerance, double facing_angle_deg) const {
  const double cos_facing = -std::cos(facing_angle_deg * std::numbers::pi / 180.0);
  return impl_->pair(std::min(i, j), std::max(i, j), tolerance, cos_facing, nullptr);
}

ContactResult ContactEngine::contacts(double tolerance, double facing_angle_deg) const {
  ContactResult r;
  r.tolerance = tolerance;
  r.backend = backend_name();
  const double cos_facing = -std::cos(facing_angle_deg * std::numbers::pi / 180.0);
  const int n = static_cast<int>(impl_->a.parts.size());
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      PairContact pc = impl_->pair(i, j, tolerance, cos_facing, &r.candidate_pairs);
      if (!pc.tris_a.empty()) r.pairs.push_back(std::move(pc));
    }
  return r;
}

std::size_t ContactEngine::memory_bytes() const {
  std::size_t b = impl_->backend->memory_bytes();
  for (const auto& t : impl_->trees) b += t.memory_bytes();
  return b;
}

ContactResult find_contacts(const Assembly& a, const ContactOptions& opt) {
  const double tol = opt.tolerance > 0 ? opt.tolerance : default_tolerance(a);
  ContactEngine e(a, opt.backend);
  return e.contacts(tol, opt.facing_angle_deg);
}

}  // namespace kx::gpu
