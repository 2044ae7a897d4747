// kx_bench_cloud: accuracy of joint extraction from point clouds, against PCL's RANSAC cylinder.
//
//   kx_bench_cloud [--seeds N] [--kinds LIST] [--noise LIST] [--points P] [--views V] [--outliers F] [--k K]
//                  [--no-exact] [--csv FILE]
//   kx_bench_cloud --kind K --seed S --noise X [--points P] [--views V] [--outliers F] [--k K]   (one case, in detail)
//
// For each generator kind, seed 1..N and noise level (a fraction of the true joint's radius): generate
// the mechanism (kx::synth::make, random pose), sample every part (kx::cloud::sample, P points per part,
// Gaussian noise of sigma = level x radius per coordinate, the generator's seed), then
// - kinex, headline: normals re-estimated from the points (kx::cloud::estimate_normals, k neighbours),
//   as for a scan without normals; the cloud geometry, kx::fit::extract at the default tolerance, and the
//   reported joint matched to the true one by the parts on each side;
// - kinex with the sampler's exact normals (the mesh triangles' own), the same way (unless --no-exact);
// - PCL: the contact points of the joint's part pair (geometry contacts at the tolerance the extraction
//   used, both sides' points) handed to pcl::SACSegmentationFromNormals with SACMODEL_CYLINDER, SAC_RANSAC
//   and optimised coefficients, at three distance thresholds, with PCL's own normals (pcl::NormalEstimation,
//   the same k, on each part's whole cloud) and with the sampler's.
// Axis angle (degrees, between the lines), offset (distance of the true axis point from the reported line)
// and radius error, both as fractions of the true radius. Prints markdown tables, the failures (with the
// command that reproduces each) and a one-line verdict against the targets; progress goes to stderr.
#include "kx/cloud/cloud.h"
#include "kx/cloud/geometry.h"
#include "kx/cloud/pcl_peer.h"
#include "kx/fit/extract.h"
#include "kx/fit/geometry.h"
#include "kx/core/assembly.h"
#include "kx/model/model.h"
#include "kx/synth/synth.h"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace {

// Acceptance targets (at noise up to kTargetNoise of the radius).
constexpr double kTargetNoise = 0.005;
constexpr double kAngleDeg = 0.1, kOffsetR = 0.05, kRatio = 10;
// The channel's prismatic joint has no radius: its noise levels are fractions of this length (mm), the
// middle of the generator's radius range (4 to 7 mm).
constexpr double kChannelRef = 5.5;
// PCL's radius limits, as fractions of the true radius.
constexpr double kRadiusLo = 0.8, kRadiusHi = 1.2;
// PCL's distance thresholds: multiples of sigma when there is noise, fractions of the radius without.
const std::vector<double> kSigmaThresholds{2, 3, 5};
const std::vector<double> kCleanThresholds{0.005, 0.01, 0.02};
constexpr double kNormalWeight = 0.1;
constexpr int kMaxIterations = 10000;

struct Options {
  int seeds = 5;
  std::vector<std::string> kinds{"revolute", "cylindrical", "dshaft", "channel", "clearance"};
  std::vector<double> noises{0, 0.001, 0.005, 0.01};
  long points = 50000;
  int views = 0;        ///< scanner views (kx::cloud::SampleOptions::views); 0: every surface
  double outliers = 0;  ///< fraction of each part's points made outliers
  int k = 16;
  bool exact = true;
  std::string csv;  ///< one row per case, when set
  // one case
  std::string kind;
  std::uint64_t seed = 0;
  double noise = -1;
};

using PartSet = std::set<std::string>;

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d u = a.normalized(), v = b.normalized();
  return std::atan2(u.cross(v).norm(), std::abs(u.dot(v))) * 180.0 / std::numbers::pi;
}

double line_offset(const Eigen::Vector3d& point, const Eigen::Vector3d& dir, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = dir.normalized(), v = p - point;
  return (v - v.dot(d) * d).norm();
}

PartSet link_parts(const kx::Model& m, const std::string& link) {
  for (const auto& l : m.links)
    if (l.name == link) return {l.parts.begin(), l.parts.end()};
  return {link};
}

bool same_sides(const kx::Model& m, const kx::ModelJoint& j, const PartSet& a, const PartSet& b) {
  const PartSet p = link_parts(m, j.parent), c = link_parts(m, j.child);
  return (p == a && c == b) || (p == b && c == a);
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string err(double v) {
  if (std::isnan(v)) return "–";
  if (v == 0) return "0";
  return std::abs(v) < 1e-3 ? fmt("%.1e", v) : fmt("%.4f", v);
}

std::string pct(double level) { return level == 0 ? "0" : fmt("%g %%", level * 100); }

std::string ratio_text(double pcl, double kx) {
  if (std::isnan(pcl) || std::isnan(kx)) return "–";
  if (kx == 0) return pcl == 0 ? "–" : "∞";
  const double r = pcl / kx;
  return r >= 100 ? fmt("%.0fx", r) : fmt("%.1fx", r);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double mean(const std::vector<double>& v) {
  if (v.empty()) return std::nan("");
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

double worst(const std::vector<double>& v) { return v.empty() ? std::nan("") : *std::max_element(v.begin(), v.end()); }

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Which rows of the tables a kind belongs to.
std::string group_of(const std::string& kind) {
  if (kind == "dshaft") return "D-shaft (partial arc)";
  if (kind == "channel") return "channel (prismatic, direction only)";
  return "round (revolute, cylindrical, clearance)";
}

bool has_axis_point(const std::string& kind) { return kind != "channel"; }

// ---- one case ------------------------------------------------------------------------------------

struct KxRun {
  bool ran = false, found = false, type_right = false;
  int extra = 0;
  std::string type, reason;
  double angle = std::nan(""), offset = std::nan(""), radius = std::nan("");  ///< offset and radius: fractions of r
  double tolerance = 0, seconds = 0;
  std::string error;
  kx::Model model;
};

struct PclRun {
  bool ok = false;
  double threshold = 0;  ///< model units
  double angle = std::nan(""), offset = std::nan(""), radius = std::nan("");
  int inliers = 0;
  double seconds = 0;
};

struct Case {
  std::string kind;
  std::uint64_t seed = 0;
  double level = 0, r = 0, sigma = 0;
  bool r_true = true;  ///< r is the joint's radius (not kChannelRef)
  kx::ModelJoint truth;
  PartSet truth_parent, truth_child;
  KxRun est, exact;
  long contact_points = 0;
  std::vector<PclRun> pcl_est, pcl_file;  ///< one per threshold
  double sample_s = 0, normals_s = 0;
};

std::vector<double> thresholds(const Case& c) {
  std::vector<double> t;
  if (c.sigma > 0)
    for (double f : kSigmaThresholds) t.push_back(f * c.sigma);
  else
    for (double f : kCleanThresholds) t.push_back(f * c.r);
  return t;
}

std::string threshold_label(double level, std::size_t i) {
  return level > 0 ? fmt("%g σ", kSigmaThresholds[i]) : fmt("%g %% r", kCleanThresholds[i] * 100);
}

KxRun run_kinex(const kx::cloud::CloudAssembly& c, Case& cs, std::unique_ptr<kx::fit::Geometry>* keep) {
  KxRun k;
  k.ran = true;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    auto g = kx::cloud::cloud_geometry(c);
    kx::fit::ExtractResult r = kx::fit::extract(*g, {});
    k.seconds = seconds_since(t0);
    k.model = r.model;
    k.tolerance = r.model.tolerance;
    if (keep) *keep = std::move(g);
  } catch (const std::exception& e) {
    k.seconds = seconds_since(t0);
    k.error = e.what();
    return k;
  }
  const kx::Model& m = k.model;
  std::size_t hit = m.joints.size();
  for (std::size_t i = 0; i < m.joints.size(); ++i)
    if (hit == m.joints.size() && same_sides(m, m.joints[i], cs.truth_parent, cs.truth_child)) hit = i;
  k.extra = static_cast<int>(m.joints.size()) - (hit < m.joints.size() ? 1 : 0);
  if (hit == m.joints.size()) return k;
  const kx::ModelJoint& j = m.joints[hit];
  k.found = true;
  k.type = kx::to_string(j.type);
  k.reason = j.reason;
  k.type_right = j.type == cs.truth.type;
  k.angle = angle_deg(j.direction, cs.truth.direction);
  if (has_axis_point(cs.kind)) {
    k.offset = line_offset(j.point, j.direction, cs.truth.point) / cs.r;
    if (j.radius && cs.truth.radius) k.radius = std::abs(*j.radius - *cs.truth.radius) / cs.r;
  }
  return k;
}

PclRun run_pcl(const kx::Vertices& P, const kx::Vertices& N, const Case& cs, double threshold) {
  PclRun p;
  p.threshold = threshold;
  const auto t0 = std::chrono::steady_clock::now();
  const kx::cloud::PclCylinder f =
      kx::cloud::pcl_fit_cylinder(P, N, threshold, kRadiusLo * cs.r, kRadiusHi * cs.r, kNormalWeight, kMaxIterations, 1);
  p.seconds = seconds_since(t0);
  p.ok = f.ok;
  p.inliers = f.inliers;
  if (!f.ok) return p;
  p.angle = angle_deg(f.direction, cs.truth.direction);
  p.offset = line_offset(f.point, f.direction, cs.truth.point) / cs.r;
  if (cs.truth.radius) p.radius = std::abs(f.radius - *cs.truth.radius) / cs.r;
  return p;
}

Case run_case(const std::string& kind, std::uint64_t seed, double level, const Options& o) {
  Case cs;
  cs.kind = kind;
  cs.seed = seed;
  cs.level = level;
  kx::synth::Options so;
  so.seed = seed;
  const kx::synth::Scene s = kx::synth::make(kind, so);
  if (s.truth.joints.size() != 1) throw std::runtime_error(kind + ": expected one true joint, got " + std::to_string(s.truth.joints.size()));
  cs.truth = s.truth.joints[0];
  cs.truth_parent = link_parts(s.truth, cs.truth.parent);
  cs.truth_child = link_parts(s.truth, cs.truth.child);
  cs.r_true = cs.truth.radius.has_value();
  cs.r = cs.r_true ? *cs.truth.radius : kChannelRef;
  cs.sigma = level * cs.r;

  kx::cloud::SampleOptions sopt;
  sopt.points = o.points;
  sopt.noise = cs.sigma;
  sopt.seed = seed;
  sopt.views = o.views;
  sopt.outliers = o.outliers;
  auto t0 = std::chrono::steady_clock::now();
  kx::cloud::CloudAssembly exact = kx::cloud::sample(s.assembly, sopt);
  cs.sample_s = seconds_since(t0);
  kx::cloud::CloudAssembly est = exact;
  // The sampler's normals stand for a scanner's, as `kinex sample --normals` writes them and the reader
  // takes them: from the file (so the cylinder fit uses them with the positions).
  for (auto& p : exact.parts) p.normals_from_file = true;
  t0 = std::chrono::steady_clock::now();
  for (auto& p : est.parts) kx::cloud::estimate_normals(p, o.k);
  cs.normals_s = seconds_since(t0);

  std::unique_ptr<kx::fit::Geometry> g;
  cs.est = run_kinex(est, cs, &g);
  if (o.exact) cs.exact = run_kinex(exact, cs, nullptr);

  if (!has_axis_point(kind) || !g) return cs;
  // The contact points of the joint's part pair, both sides, at the tolerance the extraction used.
  std::map<std::string, int> index;
  for (int i = 0; i < g->part_count(); ++i) index[g->part(i).name] = i;
  const int ia = index.at(cs.truth.contact_parts[0]), ib = index.at(cs.truth.contact_parts[1]);
  std::vector<std::pair<int, std::int32_t>> rows;
  for (const kx::fit::Contact& c : g->contacts(cs.est.tolerance)) {
    if (!((c.a == ia && c.b == ib) || (c.a == ib && c.b == ia))) continue;
    for (auto e : c.elems_a) rows.emplace_back(c.a, e);
    for (auto e : c.elems_b) rows.emplace_back(c.b, e);
  }
  cs.contact_points = static_cast<long>(rows.size());
  if (rows.empty()) return cs;
  // PCL's own normals, on each part's whole cloud.
  std::map<int, kx::Vertices> pcl_n;
  for (int i : {ia, ib}) pcl_n[i] = kx::cloud::pcl_normals(exact.parts[static_cast<std::size_t>(i)].P, o.k);
  kx::Vertices P(static_cast<Eigen::Index>(rows.size()), 3), Ne(P.rows(), 3), Nf(P.rows(), 3);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const auto [part, e] = rows[k];
    const auto& cp = exact.parts[static_cast<std::size_t>(part)];
    P.row(static_cast<Eigen::Index>(k)) = cp.P.row(e);
    Nf.row(static_cast<Eigen::Index>(k)) = cp.N.row(e);
    Ne.row(static_cast<Eigen::Index>(k)) = pcl_n[part].row(e);
  }
  for (double t : thresholds(cs)) {
    cs.pcl_est.push_back(run_pcl(P, Ne, cs, t));
    if (o.exact) cs.pcl_file.push_back(run_pcl(P, Nf, cs, t));
  }
  return cs;
}

// ---- tables --------------------------------------------------------------------------------------

struct KxAgg {
  int joints = 0, found = 0, right = 0, extra = 0;
  std::vector<double> angle, offset, radius;
  void add(const KxRun& k) {
    ++joints;
    if (!k.found) return;
    ++found;
    right += k.type_right;
    extra += k.extra;
    angle.push_back(k.angle);
    if (!std::isnan(k.offset)) offset.push_back(k.offset);
    if (!std::isnan(k.radius)) radius.push_back(k.radius);
  }
};

struct PclAgg {
  int runs = 0, failed = 0;
  std::vector<double> angle, offset, radius, inlier_frac;
  void add(const PclRun& p, long points) {
    ++runs;
    if (!p.ok) {
      ++failed;
      return;
    }
    angle.push_back(p.angle);
    offset.push_back(p.offset);
    if (!std::isnan(p.radius)) radius.push_back(p.radius);
    if (points > 0) inlier_frac.push_back(static_cast<double>(p.inliers) / static_cast<double>(points));
  }
};

// The threshold PCL does best at over a set of cases: fewest failed fits, then the smallest mean angle.
std::size_t best_threshold(const std::vector<PclAgg>& a) {
  std::size_t b = 0;
  for (std::size_t i = 1; i < a.size(); ++i) {
    if (a[i].failed != a[b].failed) {
      if (a[i].failed < a[b].failed) b = i;
      continue;
    }
    if (mean(a[i].angle) < mean(a[b].angle)) b = i;
  }
  return b;
}

// Mean axis angles of kinex and of PCL at threshold i over the joints both report (kinex found the
// joint, PCL's fit succeeded): the ratio compares like with like.
std::pair<double, double> paired_means(const std::vector<const Case*>& cases, bool exact, std::size_t i) {
  std::vector<double> k, p;
  for (const Case* c : cases) {
    const KxRun& kr = exact ? c->exact : c->est;
    const auto& runs = exact ? c->pcl_file : c->pcl_est;
    if (!kr.found || i >= runs.size() || !runs[i].ok) continue;
    k.push_back(kr.angle);
    p.push_back(runs[i].angle);
  }
  return {mean(k), mean(p)};
}

struct Cell {
  double level;
  std::string group;
  std::vector<const Case*> cases;
};

std::vector<Cell> cells(const std::vector<Case>& all, const std::vector<double>& noises, const std::vector<std::string>& kinds) {
  std::vector<std::string> groups;
  for (const auto& k : kinds)
    if (std::find(groups.begin(), groups.end(), group_of(k)) == groups.end()) groups.push_back(group_of(k));
  std::vector<Cell> out;
  for (double l : noises)
    for (const auto& g : groups) {
      Cell c{l, g, {}};
      for (const auto& cs : all)
        if (cs.level == l && group_of(cs.kind) == g) c.cases.push_back(&cs);
      if (!c.cases.empty()) out.push_back(c);
    }
  return out;
}

std::vector<PclAgg> pcl_aggs(const std::vector<const Case*>& cases, bool file) {
  std::vector<PclAgg> a;
  for (const Case* c : cases) {
    const auto& runs = file ? c->pcl_file : c->pcl_est;
    if (a.size() < runs.size()) a.resize(runs.size());
    for (std::size_t i = 0; i < runs.size(); ++i) a[i].add(runs[i], c->contact_points);
  }
  return a;
}

KxAgg kx_agg(const std::vector<const Case*>& cases, bool exact) {
  KxAgg a;
  for (const Case* c : cases) a.add(exact ? c->exact : c->est);
  return a;
}

void print_main_table(const std::vector<Cell>& cs, bool exact) {
  std::printf("| noise σ/r | joints | found | types right | extra | kinex angle mean ° | kinex angle max ° | kinex offset max /r | "
              "kinex radius err max /r | PCL threshold | PCL angle mean ° | PCL angle max ° | PCL offset max /r | PCL radius err max /r | "
              "PCL failed | PCL/kinex angle (mean, joints both report) |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|\n");
  std::string group;
  for (const Cell& c : cs) {
    const KxAgg k = kx_agg(c.cases, exact);
    const auto pa = pcl_aggs(c.cases, exact);
    std::string thr = "–", pm = "–", px = "–", po = "–", pr = "–", pf = "–", ratio = "–";
    if (!pa.empty()) {
      const std::size_t b = best_threshold(pa);
      thr = threshold_label(c.level, b);
      pm = err(mean(pa[b].angle));
      px = err(worst(pa[b].angle));
      po = err(worst(pa[b].offset));
      pr = err(worst(pa[b].radius));
      pf = std::to_string(pa[b].failed);
      const auto [km, pm2] = paired_means(c.cases, exact, b);
      ratio = ratio_text(pm2, km);
    }
    if (c.group != group) {
      group = c.group;
      std::printf("| **%s** | | | | | | | | | | | | | | | |\n", group.c_str());
    }
    std::printf("| %s | %d | %d | %d | %d | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", pct(c.level).c_str(), k.joints,
                k.found, k.right, k.extra, err(mean(k.angle)).c_str(), err(worst(k.angle)).c_str(), err(worst(k.offset)).c_str(),
                err(worst(k.radius)).c_str(), thr.c_str(), pm.c_str(), px.c_str(), po.c_str(), pr.c_str(), pf.c_str(), ratio.c_str());
  }
}

std::vector<Cell> by_group_order(std::vector<Cell> cs) {
  std::stable_sort(cs.begin(), cs.end(), [](const Cell& a, const Cell& b) {
    auto rank = [](const std::string& g) { return g.rfind("round", 0) == 0 ? 0 : g.rfind("D-shaft", 0) == 0 ? 1 : 2; };
    return rank(a.group) < rank(b.group);
  });
  return cs;
}

void print_pcl_table(const std::vector<Cell>& cs, bool with_file) {
  std::printf("| noise σ/r | group | normals | thresholds | angle mean / max ° at the 1st | at the 2nd | at the 3rd | failed fits | "
              "offset max /r at the best | radius err max /r at the best | inliers at the best (median share of the contact points) |\n");
  std::printf("|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const Cell& c : cs) {
    for (int f = 0; f < (with_file ? 2 : 1); ++f) {
      const auto pa = pcl_aggs(c.cases, f == 1);
      if (pa.empty()) continue;
      const std::size_t b = best_threshold(pa);
      std::string labels, at[3], failed;
      int nf = 0;
      for (std::size_t i = 0; i < pa.size() && i < 3; ++i) {
        labels += (i ? ", " : "") + threshold_label(c.level, i);
        at[i] = err(mean(pa[i].angle)) + " / " + err(worst(pa[i].angle)) + (i == b ? " (best)" : "");
        nf += pa[i].failed;
      }
      std::printf("| %s | %s | %s | %s | %s | %s | %s | %d | %s | %s | %s |\n", pct(c.level).c_str(), c.group.c_str(),
                  f ? "sampler's" : "PCL k-NN", labels.c_str(), at[0].c_str(), at[1].c_str(), at[2].c_str(), nf,
                  err(worst(pa[b].offset)).c_str(), err(worst(pa[b].radius)).c_str(), fmt("%.2f", median(pa[b].inlier_frac)).c_str());
    }
  }
}

void print_kind_table(const std::vector<Case>& all, const Options& o) {
  std::printf("| kind | noise σ/r | joints | types right | kinex angle mean ° | kinex angle max ° | kinex offset max /r | kinex radius err max /r | "
              "PCL angle mean ° (best threshold) | PCL angle max ° | contact points (mean) | kinex s (mean) |\n");
  std::printf("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const auto& kind : o.kinds)
    for (double l : o.noises) {
      std::vector<const Case*> v;
      for (const auto& c : all)
        if (c.kind == kind && c.level == l) v.push_back(&c);
      if (v.empty()) continue;
      const KxAgg k = kx_agg(v, false);
      const auto pa = pcl_aggs(v, false);
      std::string pm = "–", px = "–";
      if (!pa.empty()) {
        const std::size_t b = best_threshold(pa);
        pm = err(mean(pa[b].angle)) + " (" + threshold_label(l, b) + ")";
        px = err(worst(pa[b].angle));
      }
      std::vector<double> pts, secs;
      for (const Case* c : v) pts.push_back(static_cast<double>(c->contact_points)), secs.push_back(c->est.seconds);
      std::printf("| %s | %s | %d | %d | %s | %s | %s | %s | %s | %s | %s | %.2f |\n", kind.c_str(), pct(l).c_str(), k.joints, k.right,
                  err(mean(k.angle)).c_str(), err(worst(k.angle)).c_str(), err(worst(k.offset)).c_str(), err(worst(k.radius)).c_str(),
                  pm.c_str(), px.c_str(), has_axis_point(kind) ? fmt("%.0f", mean(pts)).c_str() : "–", mean(secs));
    }
}

// How the clouds were taken, beyond the points per part: scanner views and outliers, where asked for.
std::string scan_words(const Options& o) {
  std::string s;
  if (o.views > 0) s += ", seen from " + std::to_string(o.views) + " scanner views";
  if (o.outliers > 0) s += ", " + fmt("%g", 100 * o.outliers) + " % outliers";
  return s;
}

std::string command(const Case& c, const Options& o) {
  std::string s = "kx_bench_cloud --kind " + c.kind + " --seed " + std::to_string(c.seed) + " --noise " + fmt("%g", c.level);
  if (o.points != 50000) s += " --points " + std::to_string(o.points);
  if (o.k != 16) s += " --k " + std::to_string(o.k);
  if (o.views > 0) s += " --views " + std::to_string(o.views);
  if (o.outliers > 0) s += " --outliers " + fmt("%g", o.outliers);
  return s;
}

// What of kinex's run misses a target: the headline (estimated normals) and the exact-normal run.
// below_target: only at noise up to kTargetNoise (else only above it).
std::vector<std::string> misses(const Case& c, const KxRun& k, bool below_target = true) {
  std::vector<std::string> w;
  if (!k.ran || (c.level <= kTargetNoise) != below_target) return w;
  if (!k.error.empty()) {
    w.push_back("extraction threw: " + k.error);
    return w;
  }
  const std::string truth = std::string(kx::to_string(c.truth.type)) + " " + c.truth.child + " on " + c.truth.parent;
  if (!k.found)
    w.push_back("missing " + truth + " (" + std::to_string(k.model.joints.size()) + " joints reported)");
  else if (!k.type_right)
    w.push_back("type " + k.type + ", expected " + truth + " (" + k.reason + ")");
  if (k.extra > 0) w.push_back(std::to_string(k.extra) + " extra joint(s)");
  if (k.found && k.angle > kAngleDeg) w.push_back("axis angle " + err(k.angle) + "°");
  if (k.found && !std::isnan(k.offset) && k.offset > kOffsetR) w.push_back("offset " + err(k.offset) + " r");
  return w;
}

void print_case(const Case& c, const Options& o) {
  std::printf("## %s seed %llu, noise %s of r = %.4f mm (sigma %.4g mm), %ld points per part%s\n\n", c.kind.c_str(),
              static_cast<unsigned long long>(c.seed), pct(c.level).c_str(), c.r, c.sigma, o.points, scan_words(o).c_str());
  std::printf("truth: %s %s on %s, point (%.4f, %.4f, %.4f), direction (%.5f, %.5f, %.5f)%s\n", kx::to_string(c.truth.type),
              c.truth.child.c_str(), c.truth.parent.c_str(), c.truth.point.x(), c.truth.point.y(), c.truth.point.z(),
              c.truth.direction.x(), c.truth.direction.y(), c.truth.direction.z(),
              c.truth.radius ? fmt(", radius %.4f", *c.truth.radius).c_str() : "");
  std::printf("sampling %.2f s, normal estimation %.2f s\n", c.sample_s, c.normals_s);
  for (int e = 0; e < (o.exact ? 2 : 1); ++e) {
    const KxRun& k = e ? c.exact : c.est;
    std::printf("\n### kinex, %s\n\n", e ? "the sampler's exact normals" : "normals estimated from the points");
    if (!k.error.empty()) {
      std::printf("extraction threw: %s\n", k.error.c_str());
      continue;
    }
    std::printf("tolerance %.4g mm, %.2f s\n\n%s\n", k.tolerance, k.seconds, kx::joint_table(k.model).c_str());
    if (k.found)
      std::printf("matched: %s (%s), angle %s°, offset %s r, radius error %s r, %d extra\n", k.type.c_str(),
                  k.type_right ? "right" : "WRONG", err(k.angle).c_str(), err(k.offset).c_str(), err(k.radius).c_str(), k.extra);
    else
      std::printf("no joint between the true joint's parts\n");
  }
  if (!c.pcl_est.empty()) {
    std::printf("\n### PCL on %ld contact points\n\n", c.contact_points);
    std::printf("| normals | threshold | threshold mm | ok | inliers | angle ° | offset /r | radius err /r | s |\n|---|---|---:|---|---:|---:|---:|---:|---:|\n");
    for (int f = 0; f < 2; ++f) {
      const auto& runs = f ? c.pcl_file : c.pcl_est;
      for (std::size_t i = 0; i < runs.size(); ++i)
        std::printf("| %s | %s | %.4g | %s | %d | %s | %s | %s | %.2f |\n", f ? "sampler's" : "PCL k-NN", threshold_label(c.level, i).c_str(),
                    runs[i].threshold, runs[i].ok ? "yes" : "no", runs[i].inliers, err(runs[i].angle).c_str(), err(runs[i].offset).c_str(),
                    err(runs[i].radius).c_str(), runs[i].seconds);
    }
  }
  const bool below = c.level <= kTargetNoise;
  std::vector<std::string> w = misses(c, c.est, below);
  for (const auto& x : misses(c, c.exact, below)) w.push_back("exact normals: " + x);
  std::printf("\n%s\n", w.empty() ? "targets met" : below ? "targets missed:" : "beyond the targets' noise, missed:");
  for (const auto& x : w) std::printf("- %s\n", x.c_str());
}

void write_csv(const std::vector<Case>& all, const std::string& path, const Options& o) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw std::runtime_error("cannot write " + path);
  std::fprintf(f, "kind,seed,noise,views,outliers,r,sigma,contact_points");
  for (const char* v : {"est", "exact"})
    std::fprintf(f, ",kx_%s_tolerance,kx_%s_found,kx_%s_type,kx_%s_type_right,kx_%s_extra,kx_%s_angle_deg,kx_%s_offset_r,kx_%s_radius_err_r", v, v, v,
                 v, v, v, v, v);
  for (const char* v : {"est", "file"})
    for (std::size_t i = 0; i < kSigmaThresholds.size(); ++i)
      std::fprintf(f, ",pcl_%s_t%zu_mm,pcl_%s_t%zu_ok,pcl_%s_t%zu_inliers,pcl_%s_t%zu_angle_deg,pcl_%s_t%zu_offset_r,pcl_%s_t%zu_radius_err_r", v, i, v,
                   i, v, i, v, i, v, i, v, i);
  std::fprintf(f, "\n");
  const auto num = [](double x) { return std::isnan(x) ? std::string() : fmt("%.6g", x); };
  for (const Case& c : all) {
    std::fprintf(f, "%s,%llu,%g,%d,%g,%.6g,%.6g,%ld", c.kind.c_str(), static_cast<unsigned long long>(c.seed), c.level, o.views, o.outliers, c.r, c.sigma,
                 c.contact_points);
    for (const KxRun* k : {&c.est, &c.exact})
      std::fprintf(f, ",%s,%d,%s,%d,%d,%s,%s,%s", num(k->ran ? k->tolerance : std::nan("")).c_str(), k->found ? 1 : 0, k->type.c_str(),
                   k->type_right ? 1 : 0, k->extra, num(k->angle).c_str(), num(k->offset).c_str(), num(k->radius).c_str());
    for (const auto* runs : {&c.pcl_est, &c.pcl_file})
      for (std::size_t i = 0; i < kSigmaThresholds.size(); ++i) {
        if (i < runs->size()) {
          const PclRun& p = (*runs)[i];
          std::fprintf(f, ",%s,%d,%d,%s,%s,%s", num(p.threshold).c_str(), p.ok ? 1 : 0, p.inliers, num(p.angle).c_str(), num(p.offset).c_str(),
                       num(p.radius).c_str());
        } else {
          std::fprintf(f, ",,,,,,");
        }
      }
    std::fprintf(f, "\n");
  }
  std::fclose(f);
}

// ---- command line --------------------------------------------------------------------------------

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(stderr,
               "%s\nusage: kx_bench_cloud [--seeds N] [--kinds LIST] [--noise LIST] [--points P] [--views V] [--outliers F]\n"
               "                      [--k K] [--no-exact] [--csv FILE]\n"
               "       kx_bench_cloud --kind K --seed S --noise X [--points P] [--views V] [--outliers F] [--k K] [--no-exact]\n",
               why.c_str());
  std::exit(2);
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> r;
  std::stringstream ss(s);
  for (std::string x; std::getline(ss, x, ',');)
    if (!x.empty()) r.push_back(x);
  return r;
}

void check_kind(const std::string& k) {
  const auto all = kx::synth::kinds();
  if (std::find(all.begin(), all.end(), k) == all.end()) usage("unknown kind '" + k + "'");
  if (k == "captured" || k == "scene") usage("kind '" + k + "' has no single joint to measure");
}

Options parse(int argc, char** argv) {
  Options o;
  bool kind_set = false, seed_set = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(a + " needs a value");
      return argv[++i];
    };
    try {
      if (a == "--seeds") {
        o.seeds = std::stoi(value());
        if (o.seeds < 1) usage("--seeds must be at least 1");
      } else if (a == "--kinds") {
        o.kinds = split(value());
        for (const auto& k : o.kinds) check_kind(k);
      } else if (a == "--noise") {
        o.noises.clear();
        for (const auto& x : split(value())) {
          o.noises.push_back(std::stod(x));
          if (o.noises.back() < 0) usage("--noise must be >= 0");
        }
      } else if (a == "--points") {
        o.points = std::stol(value());
        if (o.points < 100) usage("--points must be at least 100");
      } else if (a == "--views") {
        o.views = std::stoi(value());
        if (o.views < 0 || o.views > kx::cloud::kMaxViews) usage("--views must be from 0 to " + std::to_string(kx::cloud::kMaxViews));
      } else if (a == "--outliers") {
        o.outliers = std::stod(value());
        if (!(o.outliers >= 0 && o.outliers <= 1)) usage("--outliers must be from 0 to 1");
      } else if (a == "--k") {
        o.k = std::stoi(value());
        if (o.k < 3) usage("--k must be at least 3");
      } else if (a == "--csv") {
        o.csv = value();
      } else if (a == "--no-exact") {
        o.exact = false;
      } else if (a == "--kind") {
        o.kind = value();
        check_kind(o.kind);
        kind_set = true;
      } else if (a == "--seed") {
        o.seed = std::stoull(value());
        seed_set = true;
      } else if (a == "-h" || a == "--help") {
        usage("kx_bench_cloud: joint axes from sampled point clouds, kinex against PCL's RANSAC cylinder");
      } else {
        usage("unknown option " + a);
      }
    } catch (const std::invalid_argument&) {
      usage("bad value for " + a);
    } catch (const std::out_of_range&) {
      usage("value out of range for " + a);
    }
  }
  if (kind_set != seed_set) usage("--kind and --seed go together (with one --noise value)");
  if (kind_set && o.noises.size() != 1) usage("one case takes exactly one --noise value");
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  try {
    if (!o.kind.empty()) {
      print_case(run_case(o.kind, o.seed, o.noises[0], o), o);
      return 0;
    }
    std::vector<Case> all;
    const auto t0 = std::chrono::steady_clock::now();
    for (const auto& kind : o.kinds)
      for (int s = 1; s <= o.seeds; ++s)
        for (double l : o.noises) {
          all.push_back(run_case(kind, static_cast<std::uint64_t>(s), l, o));
          const Case& c = all.back();
          std::fprintf(stderr, "%s seed %d noise %s: kinex %s %s°%s, PCL best %s°, %ld contact points (sample %.1f s, normals %.1f s, extract %.1f s)\n",
                       kind.c_str(), s, pct(l).c_str(), c.est.found ? c.est.type.c_str() : "(no joint)", err(c.est.angle).c_str(),
                       c.est.type_right ? "" : " WRONG", c.pcl_est.empty() ? "–" : [&] {
                         double b = INFINITY;
                         for (const auto& p : c.pcl_est)
                           if (p.ok) b = std::min(b, p.angle);
                         return std::isinf(b) ? std::string("failed") : err(b);
                       }().c_str(),
                       c.contact_points, c.sample_s, c.normals_s, c.est.seconds);
        }
    const double total = seconds_since(t0);

    std::string kinds;
    for (const auto& k : o.kinds) kinds += (kinds.empty() ? "" : ",") + k;
    const std::vector<Cell> cs = by_group_order(cells(all, o.noises, o.kinds));
    std::printf("## Point clouds against PCL: %s, seeds 1..%d, %ld points per part%s, normals estimated with k = %d\n\n", kinds.c_str(),
                o.seeds, o.points, scan_words(o).c_str(), o.k);
    print_main_table(cs, false);
    if (o.exact) {
      std::printf("\n## The same clouds with the sampler's exact normals (kinex and PCL)\n\n");
      print_main_table(cs, true);
    }
    std::printf("\n## PCL by threshold\n\n");
    print_pcl_table(cs, o.exact);
    std::printf("\n## By kind (normals estimated)\n\n");
    print_kind_table(all, o);

    // Failures and verdict.
    std::vector<std::string> fails;
    int types = 0, types_right = 0;
    double worst_angle = 0, worst_offset = 0;
    for (const auto& c : all) {
      if (c.level <= kTargetNoise) {
        ++types;
        types_right += c.est.found && c.est.type_right && c.est.extra == 0;
        if (c.est.found) {
          worst_angle = std::max(worst_angle, c.est.angle);
          if (!std::isnan(c.est.offset)) worst_offset = std::max(worst_offset, c.est.offset);
        }
      }
      std::vector<std::string> w = misses(c, c.est);
      for (const auto& x : misses(c, c.exact)) w.push_back("exact normals: " + x);
      if (w.empty()) continue;
      std::string s;
      for (const auto& x : w) s += (s.empty() ? "" : "; ") + x;
      fails.push_back(c.kind + " seed " + std::to_string(c.seed) + " noise " + pct(c.level) + ": " + s + "  \n  `" + command(c, o) + "`");
    }
    std::vector<std::string> beyond;
    for (const auto& c : all) {
      std::vector<std::string> w = misses(c, c.est, false);
      for (const auto& x : misses(c, c.exact, false)) w.push_back("exact normals: " + x);
      if (w.empty()) continue;
      std::string s;
      for (const auto& x : w) s += (s.empty() ? "" : "; ") + x;
      beyond.push_back(c.kind + " seed " + std::to_string(c.seed) + " noise " + pct(c.level) + ": " + s + "  \n  `" + command(c, o) + "`");
    }
    std::vector<std::string> ratio_misses;
    for (const Cell& c : cs) {
      if (c.level <= 0) continue;
      const auto pa = pcl_aggs(c.cases, false);
      if (pa.empty()) continue;
      const auto [k, p] = paired_means(c.cases, false, best_threshold(pa));
      if (!(p >= kRatio * k))
        ratio_misses.push_back(c.group + " at " + pct(c.level) + ": PCL/kinex " + ratio_text(p, k) + " (kinex mean " + err(k) + "°, PCL " +
                               err(p) + "°)");
    }
    if (!fails.empty() || !ratio_misses.empty()) {
      std::printf("\n## Failures\n\n");
      for (const auto& f : fails) std::printf("- %s\n", f.c_str());
      for (const auto& f : ratio_misses) std::printf("- axis error ratio below %gx: %s\n", kRatio, f.c_str());
    }
    if (!beyond.empty()) {
      std::printf("\n## Beyond the targets (noise above %s)\n\n", pct(kTargetNoise).c_str());
      for (const auto& f : beyond) std::printf("- %s\n", f.c_str());
    }
    if (!o.csv.empty()) write_csv(all, o.csv, o);
    const bool ok = fails.empty() && ratio_misses.empty();
    std::printf("\nVerdict: %s (noise up to %s: %d/%d joints found with the right type and nothing extra, worst axis %s° and offset %s r "
                "against %g° and %g r; PCL/kinex mean angle >= %gx at every noise level above 0: %s). %.0f s in all.\n",
                ok ? "met" : "NOT met", pct(kTargetNoise).c_str(), types_right, types, err(worst_angle).c_str(), err(worst_offset).c_str(),
                kAngleDeg, kOffsetR, kRatio, ratio_misses.empty() ? "yes" : "no", total);
    return ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kx_bench_cloud: %s\n", e.what());
    return 3;
  }
}
