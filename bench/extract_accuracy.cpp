// kx_bench_extract: accuracy of joint extraction against known joints.
//
//   kx_bench_extract [--seeds N] [--resolution R] [--backend auto|opencl|cpu] [--kinds LIST] [--stl]
//                    [--workdir DIR] [--shared DIR] [--no-real]
//
// For each generator kind and seeds 1..N: generate the mechanism (kx::synth::make, random pose), extract
// its kinetic model, and match reported joints to true joints by the parts on each side (the parts of
// the two links, either way round). Then the real assemblies under <shared>/data/real, where present,
// against what their truth files and README say. Prints one markdown table for each, the failures (with
// the commands that reproduce them), and a one-line verdict against the acceptance targets. Progress
// goes to stderr.
#include "kx/fit/extract.h"
#include "kx/gpu/geometry.h"
#include "kx/gpu/contacts.h"
#include "kx/mesh/io.h"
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
#include <filesystem>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace fs = std::filesystem;

namespace {

// Acceptance targets.
constexpr double kGenAngleDeg = 0.01, kGenOffsetMm = 0.01;
constexpr double kRealAngleDeg = 0.05, kRealOffsetMm = 0.05;

struct Options {
  int seeds = 20;
  double resolution = 1.0;
  std::string backend = "cpu";
  std::vector<std::string> kinds = kx::synth::kinds();
  bool stl = false;
  fs::path workdir = fs::temp_directory_path() / "kx_bench_extract";
  fs::path shared = KX_BENCH_SHARED;
  bool real = true;
};

using PartSet = std::set<std::string>;

// Angle between two lines (either sense), from the cross and dot products: exact down to 1e-16 rad,
// where acos of the dot product bottoms out near 1.5e-8 rad.
double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d u = a.normalized(), v = b.normalized();
  return std::atan2(u.cross(v).norm(), std::abs(u.dot(v))) * 180.0 / std::numbers::pi;
}

// Distance of p from the joint's axis line.
double line_offset(const kx::ModelJoint& j, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = j.direction.normalized(), v = p - j.point;
  return (v - v.dot(d) * d).norm();
}

PartSet link_parts(const kx::Model& m, const std::string& link) {
  for (const auto& l : m.links)
    if (l.name == link) return {l.parts.begin(), l.parts.end()};
  return {};
}

std::string join(const PartSet& s, const char* sep = "+") {
  std::string r;
  for (const auto& p : s) r += (r.empty() ? "" : sep) + p;
  return r;
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// Small errors in scientific notation, larger ones plainly.
std::string err(double v) {
  if (v == 0) return "0";
  return std::abs(v) < 1e-3 ? fmt("%.1e", v) : fmt("%.4f", v);
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double worst(const std::vector<double>& v) { return v.empty() ? std::nan("") : *std::max_element(v.begin(), v.end()); }

std::string cell(double v) { return std::isnan(v) ? "–" : err(v); }

// The sides of a joint as part sets; both orientations compare equal.
std::pair<PartSet, PartSet> sides(const kx::Model& m, const kx::ModelJoint& j) {
  return {link_parts(m, j.parent), link_parts(m, j.child)};
}

bool same_sides(const std::pair<PartSet, PartSet>& s, const PartSet& a, const PartSet& b) {
  return (s.first == a && s.second == b) || (s.first == b && s.second == a);
}

std::set<PartSet> partition(const kx::Model& m) {
  std::set<PartSet> r;
  for (const auto& l : m.links) r.insert(PartSet(l.parts.begin(), l.parts.end()));
  return r;
}

std::string describe(const kx::Model& m, const kx::ModelJoint& j) {
  std::string s = std::string(kx::to_string(j.type)) + " " + join(link_parts(m, j.child)) + " on " + join(link_parts(m, j.parent));
  if (j.radius) s += ", r " + fmt("%.4f", *j.radius);
  if (j.needs_check) s += ", needs_check";
  return s;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// ---- generated mechanisms ------------------------------------------------------------------------

struct KindStats {
  int runs = 0, links_right = 0;
  long expected = 0, found = 0, matched = 0, right_type = 0, extra = 0, missed = 0, untouching = 0;
  std::vector<double> angle, offset, radius;
  double seconds = 0;
};

struct Failure {
  std::string kind;
  std::uint64_t seed;
  std::string what;
};

// Parts that touch in the truth: the two contact parts of each true joint, and any two parts of one link.
bool touch_in_truth(const kx::Model& truth, const std::string& a, const std::string& b) {
  for (const auto& j : truth.joints)
    if ((j.contact_parts[0] == a && j.contact_parts[1] == b) || (j.contact_parts[0] == b && j.contact_parts[1] == a)) return true;
  for (const auto& l : truth.links) {
    const PartSet s(l.parts.begin(), l.parts.end());
    if (s.count(a) && s.count(b)) return true;
  }
  return false;
}

void run_generated(const std::string& kind, std::uint64_t seed, const Options& o, KindStats& st, std::vector<Failure>& fails) {
  kx::synth::Options so;
  so.seed = seed;
  so.resolution = o.resolution;
  const kx::synth::Scene s = kx::synth::make(kind, so);
  kx::Assembly read;
  const kx::Assembly* a = &s.assembly;
  if (o.stl) {
    const fs::path dir = o.workdir / (kind + "-seed" + std::to_string(seed));
    kx::synth::write_scene(s, dir.string());
    read = kx::read_assembly(dir.string());
    a = &read;
  }
  kx::fit::ExtractOptions eo;
  const auto fail = [&](const std::string& w) { fails.push_back({kind, seed, w}); };

  ++st.runs;
  st.expected += static_cast<long>(s.truth.joints.size());
  kx::fit::ExtractResult r;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    r = kx::gpu::extract(*a, eo, kx::gpu::parse_backend(o.backend));
  } catch (const std::exception& e) {
    st.seconds += seconds_since(t0);
    st.missed += static_cast<long>(s.truth.joints.size());
    fail(std::string("extraction threw: ") + e.what());
    return;
  }
  const double secs = seconds_since(t0);
  st.seconds += secs;
  const kx::Model& m = r.model;
  st.found += static_cast<long>(m.joints.size());

  std::vector<bool> used(m.joints.size(), false);
  for (const auto& tj : s.truth.joints) {
    const PartSet tp = link_parts(s.truth, tj.parent), tc = link_parts(s.truth, tj.child);
    std::size_t k = 0;
    while (k < m.joints.size() && (used[k] || !same_sides(sides(m, m.joints[k]), tp, tc))) ++k;
    const std::string label = std::string(kx::to_string(tj.type)) + " " + join(tc) + " on " + join(tp);
    if (k == m.joints.size()) {
      ++st.missed;
      fail("missing " + label);
      continue;
    }
    used[k] = true;
    ++st.matched;
    const kx::ModelJoint& j = m.joints[k];
    if (j.type == tj.type)
      ++st.right_type;
    else
      fail("type " + std::string(kx::to_string(j.type)) + ", expected " + label + " (" + j.reason + ")");
    const double ang = angle_deg(j.direction, tj.direction);
    st.angle.push_back(ang);
    std::string off_text;
    if (tj.type != kx::JointType::Prismatic) {
      const double off = line_offset(j, tj.point);
      st.offset.push_back(off);
      if (off > kGenOffsetMm) off_text = ", offset " + err(off) + " mm";
      if (tj.radius && j.radius)
        st.radius.push_back(std::abs(*j.radius - *tj.radius));
      else if (tj.radius)
        fail("no radius reported for " + label);
    }
    if (ang > kGenAngleDeg || !off_text.empty())
      fail(label + ": axis angle " + err(ang) + " deg" + off_text);
  }
  for (std::size_t k = 0; k < m.joints.size(); ++k) {
    if (used[k]) continue;
    const kx::ModelJoint& j = m.joints[k];
    ++st.extra;
    const bool touching = touch_in_truth(s.truth, j.contact_parts[0], j.contact_parts[1]);
    if (!touching) ++st.untouching;
    fail(std::string("extra joint ") + describe(m, j) + (touching ? "" : " (between parts that do not touch)"));
  }
  if (partition(m) == partition(s.truth))
    ++st.links_right;
  else {
    std::string got;
    for (const auto& p : partition(m)) got += " {" + join(p, ",") + "}";
    fail("links" + got);
  }
  // Touching nothing is a failure unless the truth says so (the enclosed kind's housing and block).
  const PartSet isolated_truth(s.truth.isolated.begin(), s.truth.isolated.end());
  const PartSet isolated_got(m.isolated.begin(), m.isolated.end());
  for (const auto& p : isolated_got)
    if (!isolated_truth.count(p)) fail("isolated " + p);
  for (const auto& p : isolated_truth)
    if (!isolated_got.count(p)) fail("not isolated " + p + " (the truth's isolated)");
  for (const auto& u : m.unresolved) {
    std::string parts;
    for (const auto& p : u.parts) parts += (parts.empty() ? "" : "/") + p;
    fail("unresolved " + parts + ": " + u.reason);
  }
  std::fprintf(stderr, "%s seed %llu: %zu joints, %.3f s\n", kind.c_str(), static_cast<unsigned long long>(seed), m.joints.size(), secs);
}

// ---- real assemblies -----------------------------------------------------------------------------

struct Expect {
  std::string what;                               ///< the expectation, in words
  std::string type;                               ///< joint type, or "isolated"
  std::vector<std::pair<PartSet, PartSet>> sides; ///< acceptable part sets of the two sides
  Eigen::Vector3d axis{0, 0, 1}, point{0, 0, 0};
  std::optional<bool> needs_check;
  PartSet isolated;                               ///< type "isolated": these parts touch nothing
};

struct RealCase {
  std::string name, folder;
  double tolerance = 0;  ///< <= 0: the default
  std::vector<Expect> expect;
  PartSet untouched;     ///< parts that touch nothing: no joint may involve them
};

std::vector<RealCase> real_cases() {
  const Eigen::Vector3d hinge_axis(1, 0, 0), hinge_point(0, -3.5, 3.5);
  const PartSet male_pin{"hinge_male", "hinge_pin"}, female{"hinge_female"};
  const Expect hinge{"revolute hinge_female on hinge_male+hinge_pin, (1,0,0) through (0,-3.5,3.5)", "revolute",
                     {{male_pin, female}}, hinge_axis, hinge_point, std::nullopt, {}};
  std::vector<RealCase> c;
  c.push_back({"nop_flat_hinge/clearance_0mm", "nop_flat_hinge/clearance_0mm", 0, {hinge}, {}});
  c.push_back({"nop_flat_hinge/clearance_0p2mm", "nop_flat_hinge/clearance_0p2mm", 0,
               {{"hinge_female isolated (0.2 mm clearance)", "isolated", {}, {}, {}, std::nullopt, female},
                {"hinge_pin on hinge_male: fixed by design; bare geometry revolute (its slide only pulls it out) about (1,0,0) through (0,-3.5,3.5)",
                 "revolute", {{{"hinge_male"}, {"hinge_pin"}}}, hinge_axis, hinge_point, std::nullopt, {}}},
               female});
  c.push_back({"nop_flat_hinge/clearance_0p2mm", "nop_flat_hinge/clearance_0p2mm", 0.25, {hinge}, {}});
  const PartSet rod_minus{"rod_8x120", "sk8_bracket_zminus"}, rod_plus{"rod_8x120", "sk8_bracket_zplus"};
  c.push_back({"nop_lm8uu_rod_sk8", "nop_lm8uu_rod_sk8", 0,
               {{"cylindrical lm8uu_bearing on the rod, (0,0,1) through (0,0,0)", "cylindrical",
                 {{{"lm8uu_bearing"}, rod_minus}, {{"lm8uu_bearing"}, rod_plus}}, {0, 0, 1}, {0, 0, 0}, false, {}},
                {"rod merged into one SK8; the other SK8 cylindrical on it (clamp: needs_check)", "cylindrical",
                 {{{"sk8_bracket_zplus"}, rod_minus}, {{"sk8_bracket_zminus"}, rod_plus}}, {0, 0, 1}, {0, 0, 0}, true, {}}},
               {}});
  c.push_back({"nop_mgn12_rail_carriage", "nop_mgn12_rail_carriage", 0,
               {{"carriage and rail isolated (0.2 mm clearance; design prismatic along x)", "isolated", {}, {}, {},
                 std::nullopt, {"carriage", "rail"}}},
               {"carriage", "rail"}});
  return c;
}

struct RealRow {
  std::string assembly, tolerance, expected, found, angle = "–", offset = "–", seconds;
  bool ok = true;
};

struct RealSummary {
  int cases = 0, rows = 0, rows_ok = 0;
  long types_wrong = 0, extra = 0, untouching = 0, missed = 0;
  double worst_angle = 0, worst_offset = 0;
};

void run_real(const RealCase& c, const fs::path& root, const Options& o, std::vector<RealRow>& rows, RealSummary& sum,
              std::vector<std::string>& notes) {
  const fs::path dir = root / c.folder;
  const std::string tol_text = c.tolerance > 0 ? fmt("%g", c.tolerance) : "default";
  if (!fs::is_directory(dir)) {
    rows.push_back({c.name, tol_text, "(folder absent)", "skipped", "–", "–", "–", true});
    return;
  }
  ++sum.cases;
  kx::fit::ExtractOptions eo;
  eo.tolerance = c.tolerance;
  kx::fit::ExtractResult r;
  double secs = 0;
  try {
    const kx::Assembly a = kx::read_assembly(dir.string());
    const auto t0 = std::chrono::steady_clock::now();
    r = kx::gpu::extract(a, eo, kx::gpu::parse_backend(o.backend));
    secs = seconds_since(t0);
  } catch (const std::exception& e) {
    sum.rows += static_cast<int>(c.expect.size());
    sum.missed += static_cast<long>(c.expect.size());
    rows.push_back({c.name, tol_text, "(every expectation of this case)", std::string("failed: ") + e.what(), "–", "–", "–", false});
    notes.push_back(c.name + ": " + e.what());
    return;
  }
  const kx::Model& m = r.model;
  const std::string tol_used = tol_text + " (" + fmt("%.4g", m.tolerance) + ")";
  const std::string secs_text = fmt("%.3f", secs);
  std::fprintf(stderr, "%s at tolerance %s: %zu joints, %.3f s\n", c.name.c_str(), tol_used.c_str(), m.joints.size(), secs);

  std::vector<bool> used(m.joints.size(), false);
  for (const auto& e : c.expect) {
    RealRow row{c.name, tol_used, e.what, "", "–", "–", secs_text, true};
    if (e.type == "isolated") {
      const PartSet got(m.isolated.begin(), m.isolated.end());
      row.found = got.empty() ? "nothing isolated" : "isolated: " + join(got, ", ");
      row.ok = std::includes(got.begin(), got.end(), e.isolated.begin(), e.isolated.end());
      if (!row.ok) ++sum.missed;
    } else {
      std::size_t k = 0;
      for (; k < m.joints.size(); ++k) {
        if (used[k]) continue;
        bool hit = false;
        for (const auto& [x, y] : e.sides) hit |= same_sides(sides(m, m.joints[k]), x, y);
        if (hit) break;
      }
      if (k == m.joints.size()) {
        row.found = "no such joint";
        row.ok = false;
        ++sum.missed;
      } else {
        used[k] = true;
        const kx::ModelJoint& j = m.joints[k];
        row.found = describe(m, j);
        const double ang = angle_deg(j.direction, e.axis), off = line_offset(j, e.point);
        row.angle = err(ang);
        row.offset = err(off);
        sum.worst_angle = std::max(sum.worst_angle, ang);
        sum.worst_offset = std::max(sum.worst_offset, off);
        if (kx::to_string(j.type) != e.type) {
          ++sum.types_wrong;
          row.ok = false;
          notes.push_back(c.name + " (tolerance " + tol_used + "): " + kx::to_string(j.type) + " where " + e.type + " was expected: " + j.reason);
        }
        if (ang > kRealAngleDeg || off > kRealOffsetMm) row.ok = false;
        if (e.needs_check && j.needs_check != *e.needs_check) {
          row.ok = false;
          notes.push_back(c.name + ": needs_check " + (j.needs_check ? "set" : "not set") + " on " + describe(m, j));
        }
      }
    }
    ++sum.rows;
    if (row.ok) ++sum.rows_ok;
    rows.push_back(row);
  }
  for (std::size_t k = 0; k < m.joints.size(); ++k) {
    if (used[k]) continue;
    const kx::ModelJoint& j = m.joints[k];
    const bool untouching = c.untouched.count(j.contact_parts[0]) || c.untouched.count(j.contact_parts[1]);
    ++sum.extra;
    if (untouching) ++sum.untouching;
    ++sum.rows;
    rows.push_back({c.name, tol_used, "no other joint", "extra: " + describe(m, j) + (untouching ? " (parts that do not touch)" : ""),
                    "–", "–", secs_text, false});
    notes.push_back(c.name + " (tolerance " + tol_used + "): extra joint " + describe(m, j) + ": " + j.reason);
  }
}

// ---- command line --------------------------------------------------------------------------------

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(stderr,
               "%s\nusage: kx_bench_extract [--seeds N] [--resolution R] [--backend auto|opencl|cpu] [--kinds LIST]\n"
               "                        [--stl] [--workdir DIR] [--shared DIR] [--no-real]\n",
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

Options parse(int argc, char** argv) {
  Options o;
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
      } else if (a == "--resolution") {
        o.resolution = std::stod(value());
      } else if (a == "--backend") {
        o.backend = value();
        kx::gpu::parse_backend(o.backend);
      } else if (a == "--kinds") {
        o.kinds = split(value());
        const auto all = kx::synth::kinds();
        for (const auto& k : o.kinds)
          if (std::find(all.begin(), all.end(), k) == all.end()) usage("unknown kind '" + k + "'");
      } else if (a == "--stl") {
        o.stl = true;
      } else if (a == "--workdir") {
        o.workdir = value();
      } else if (a == "--shared") {
        o.shared = value();
      } else if (a == "--no-real") {
        o.real = false;
      } else if (a == "-h" || a == "--help") {
        usage("kx_bench_extract: accuracy of joint extraction on generated mechanisms and real assemblies");
      } else {
        usage("unknown option " + a);
      }
    } catch (const std::invalid_argument&) {
      usage("bad value for " + a);
    } catch (const std::out_of_range&) {
      usage("value out of range for " + a);
    } catch (const kx::UsageError& e) {
      usage(e.what());
    }
  }
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  try {
    // Generated mechanisms.
    std::vector<KindStats> stats(o.kinds.size());
    std::vector<Failure> fails;
    for (std::size_t k = 0; k < o.kinds.size(); ++k)
      for (int s = 1; s <= o.seeds; ++s) run_generated(o.kinds[k], static_cast<std::uint64_t>(s), o, stats[k], fails);

    std::printf("## Generated mechanisms: seeds 1..%d, resolution %g, backend %s%s\n\n", o.seeds, o.resolution, o.backend.c_str(),
                o.stl ? ", through binary STL" : "");
    std::printf("| kind | runs | joints expected | found | right type | extra | missed | links right | "
                "angle worst ° | angle median ° | offset worst mm | offset median mm | radius worst mm | radius median mm | mean s |\n");
    std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    KindStats all;
    for (std::size_t k = 0; k < o.kinds.size(); ++k) {
      const KindStats& st = stats[k];
      std::printf("| %s | %d | %ld | %ld | %ld | %ld | %ld | %d | %s | %s | %s | %s | %s | %s | %.3f |\n", o.kinds[k].c_str(), st.runs,
                  st.expected, st.found, st.right_type, st.extra, st.missed, st.links_right, cell(worst(st.angle)).c_str(),
                  cell(median(st.angle)).c_str(), cell(worst(st.offset)).c_str(), cell(median(st.offset)).c_str(),
                  cell(worst(st.radius)).c_str(), cell(median(st.radius)).c_str(), st.runs ? st.seconds / st.runs : 0.0);
      all.runs += st.runs;
      all.links_right += st.links_right;
      all.expected += st.expected;
      all.found += st.found;
      all.matched += st.matched;
      all.right_type += st.right_type;
      all.extra += st.extra;
      all.missed += st.missed;
      all.untouching += st.untouching;
      all.angle.insert(all.angle.end(), st.angle.begin(), st.angle.end());
      all.offset.insert(all.offset.end(), st.offset.begin(), st.offset.end());
    }

    // Real assemblies.
    std::vector<RealRow> rows;
    RealSummary rsum;
    std::vector<std::string> notes;
    const fs::path real_root = o.shared / "data" / "real";
    const bool have_real = o.real && fs::is_directory(real_root);
    if (have_real)
      for (const RealCase& c : real_cases()) run_real(c, real_root, o, rows, rsum, notes);

    if (have_real) {
      std::printf("\n## Real assemblies (%s), backend %s\n\n", real_root.lexically_normal().string().c_str(), o.backend.c_str());
      std::printf("| assembly | tolerance mm | expected | found | angle ° | offset mm | extract s | ok |\n");
      std::printf("|---|---|---|---|---:|---:|---:|---|\n");
      for (const auto& r : rows)
        std::printf("| %s | %s | %s | %s | %s | %s | %s | %s |\n", r.assembly.c_str(), r.tolerance.c_str(), r.expected.c_str(),
                    r.found.c_str(), r.angle.c_str(), r.offset.c_str(), r.seconds.c_str(), r.ok ? "yes" : "**no**");
    } else {
      std::printf("\n## Real assemblies: skipped (%s)\n", o.real ? (real_root.lexically_normal().string() + " absent").c_str() : "--no-real");
    }

    if (!fails.empty() || !notes.empty()) {
      std::printf("\n## Failures\n\n");
      // One item per run: what went wrong, then the commands that reproduce it.
      for (std::size_t i = 0; i < fails.size();) {
        const Failure& f = fails[i];
        std::string what;
        for (; i < fails.size() && fails[i].kind == f.kind && fails[i].seed == f.seed; ++i)
          what += (what.empty() ? "" : "; ") + fails[i].what;
        const std::string dir = "/tmp/kx-" + f.kind + "-" + std::to_string(f.seed);
        std::string synth = "kinex synth " + f.kind + " -o " + dir + " --seed " + std::to_string(f.seed);
        if (o.resolution != 1.0) synth += " --resolution " + fmt("%g", o.resolution);
        std::printf("- %s seed %llu: %s  \n  `%s && kinex extract %s --backend %s`\n", f.kind.c_str(),
                    static_cast<unsigned long long>(f.seed), what.c_str(), synth.c_str(), dir.c_str(), o.backend.c_str());
      }
      for (const auto& n : notes) std::printf("- %s\n", n.c_str());
    }

    // Verdict.
    const double ga = worst(all.angle), go = worst(all.offset);
    const bool gen_ok = all.right_type == all.expected && all.extra == 0 && all.missed == 0 &&
                        (all.angle.empty() || ga <= kGenAngleDeg) && (all.offset.empty() || go <= kGenOffsetMm);
    const bool real_ok = rsum.rows_ok == rsum.rows;
    std::string v = "\nVerdict: generated " + std::string(gen_ok ? "met" : "NOT met") + " (" + std::to_string(all.right_type) + "/" +
                    std::to_string(all.expected) + " types right, " + std::to_string(all.extra) + " extra, " +
                    std::to_string(all.missed) + " missed, " + std::to_string(all.untouching) +
                    " between parts that do not touch; worst axis " + cell(ga) + "° and " + cell(go) + " mm against 0.01)";
    if (have_real)
      v += "; real " + std::string(real_ok ? "met" : "NOT met") + " (" + std::to_string(rsum.rows_ok) + "/" + std::to_string(rsum.rows) +
           " rows as expected, " + std::to_string(rsum.types_wrong) + " types wrong, " + std::to_string(rsum.extra) + " extra, " +
           std::to_string(rsum.untouching) + " between parts that do not touch; worst axis " + err(rsum.worst_angle) + "° and " +
           err(rsum.worst_offset) + " mm against 0.05)";
    else
      v += "; real skipped";
    std::printf("%s.\n", v.c_str());
    return gen_ok && (!have_real || real_ok) ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kx_bench_extract: %s\n", e.what());
    return 3;
  }
}
