// The real assemblies of ../shared/data/real against their truth files: finding them, reading the truth
// (both layouts of the folder's README), and matching a kinetic model to it by the parts on each side of
// every joint, never by names. Header-only: used by bench/kx_bench_real and the ExtractReal tests.
//
// Truth layouts (../shared/data/real/README.md):
// - NopSCADlib: `joints` with `parent`/`child` part file stems, `axis`, `point`; a `fixed` entry puts its
//   two parts in one link.
// - WidowX / Koch link meshes: `links_to_part_files` (a link's part files; the stem is the part name) and
//   per joint `parent_parts`/`child_parts` (where given), `axis_world`, `point_world`.
// - Koch STEP: `links_to_step_instances`: a solid belongs to a link when its assembly path (the part's name
//   or source) contains one of the link's instance names; horn parts (`*HORN*`) may be in either link of
//   their joint (the joint whose axis passes nearest them, among those of the link their instance names).
// `continuous` is revolute. `units` gives the unit of axis points; offsets are reported in mm.
#pragma once

#include "kx/fit/extract.h"
#include "kx/gpu/geometry.h"
#include "kx/mesh/io.h"
#include "kx/core/assembly.h"
#include "kx/model/model.h"

#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace kxr {

namespace fs = std::filesystem;
using PartSet = std::set<std::string>;

/// The targets for every real joint.
constexpr double kMaxAngleDeg = 0.1, kMaxOffsetMm = 0.1;

struct TruthJoint {
  std::string name, type;  ///< type as kinex names it (continuous -> revolute)
  std::string parent, child;  ///< truth link names
  Eigen::Vector3d axis{0, 0, 1}, point{0, 0, 0};
};

struct Truth {
  std::string layout;              ///< "nop", "urdf" or "step"
  std::string units = "mm";        ///< of the input and the axis points: mm or m
  double to_mm = 1;                ///< model units to mm
  std::map<std::string, PartSet> links;              ///< link -> the parts surely in it
  std::map<std::string, PartSet> either;             ///< part -> the links it may be in (horns), where more than one
  PartSet unassigned;                                ///< parts of the input the truth does not place
  std::vector<TruthJoint> joints;
  std::vector<std::string> notes;                    ///< doubts found while reading
};

/// How one input is run: what its README asks beyond the truth file.
struct RunSpec {
  double tolerance = 0;            ///< <= 0: the default
  std::vector<std::string> base;
  PartSet isolated_at_default;     ///< parts the README says touch nothing at the default tolerance
  std::string why;                 ///< the README's reason, for the table's notes
};

/// One input (a folder of meshes or a STEP file) with the truth file that describes it.
struct RealInput {
  std::string name;                ///< relative to the real root
  fs::path input, truth;
};

inline std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

inline bool is_step(const fs::path& p) {
  const std::string e = lower(p.extension().string());
  return e == ".step" || e == ".stp";
}

inline std::string stem_of(const std::string& file) { return fs::path(file).stem().string(); }

inline nlohmann::json read_json(const fs::path& p) {
  std::ifstream f(p);
  if (!f) throw std::runtime_error(p.string() + ": cannot open");
  return nlohmann::json::parse(f);
}

/// Every part file stem a truth file names (empty for the STEP layout).
inline PartSet named_parts(const nlohmann::json& j) {
  PartSet s;
  if (j.contains("links_to_part_files")) {
    for (const auto& [link, files] : j["links_to_part_files"].items())
      for (const auto& f : files) s.insert(stem_of(f.get<std::string>()));
  } else if (!j.contains("links_to_step_instances")) {
    for (const auto& jt : j["joints"]) {
      s.insert(jt["parent"].get<std::string>());
      s.insert(jt["child"].get<std::string>());
    }
  }
  return s;
}

inline bool holds_parts(const fs::path& dir, const PartSet& parts) {
  if (parts.empty() || !fs::is_directory(dir)) return false;
  PartSet have;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && kx::is_mesh_file(e.path().string())) have.insert(e.path().stem().string());
  return std::includes(have.begin(), have.end(), parts.begin(), parts.end());
}

/// Every input under root with a truth file: the truth's own folder or its subfolders that hold every part
/// it names, or the STEP files beside a STEP-layout truth. Sorted by name.
inline std::vector<RealInput> find_inputs(const fs::path& root) {
  std::vector<RealInput> r;
  if (!fs::is_directory(root)) return r;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file() || e.path().filename() != "ground_truth_joints.json") continue;
    const fs::path dir = e.path().parent_path();
    std::vector<fs::path> inputs;
    nlohmann::json j;
    try {
      j = read_json(e.path());
    } catch (const std::exception&) {
      inputs.push_back(dir);  // reported when read again
    }
    if (j.contains("links_to_step_instances")) {
      for (const auto& f : fs::directory_iterator(dir))
        if (f.is_regular_file() && is_step(f.path())) inputs.push_back(f.path());
    } else if (!j.is_null()) {
      const PartSet parts = named_parts(j);
      if (holds_parts(dir, parts)) inputs.push_back(dir);
      else
        for (const auto& f : fs::directory_iterator(dir))
          if (f.is_directory() && holds_parts(f.path(), parts)) inputs.push_back(f.path());
    }
    for (const auto& in : inputs) r.push_back({fs::relative(in, root).generic_string(), in, e.path()});
  }
  std::sort(r.begin(), r.end(), [](const RealInput& a, const RealInput& b) { return a.name < b.name; });
  return r;
}

/// What the folder's README asks of each input beyond its truth file.
inline RunSpec run_spec(const std::string& name) {
  RunSpec s;
  if (name == "nop_flat_hinge/clearance_0p2mm") {
    s.tolerance = 0.25;
    s.isolated_at_default = {"hinge_female"};
    s.why = "0.2 mm clearance: hinge_female touches nothing at the default tolerance; the joint at 0.25 mm";
  } else if (name == "nop_lm8uu_rod_sk8") {
    s.base = {"sk8_bracket_zminus", "sk8_bracket_zplus"};
    s.why = "both SK8 supports are ground (a frame not modelled): --base sk8_bracket_zminus,sk8_bracket_zplus";
  } else if (name == "nop_mgn12_rail_carriage") {
    s.tolerance = 0.25;
    s.isolated_at_default = {"carriage", "rail"};
    s.why = "0.2 mm clearance on every side: nothing touches at the default tolerance; the joint at 0.25 mm";
  }
  return s;
}

/// The input's unit as its truth file states it ("mm", or "metres ..." for the WidowX).
inline std::string truth_units(const nlohmann::json& j) {
  const std::string u = lower(j.value("units", std::string("mm")));
  if (u.rfind("mm", 0) == 0 || u.rfind("millimet", 0) == 0) return "mm";
  if (u == "m" || u.rfind("metre", 0) == 0 || u.rfind("meter", 0) == 0) return "m";
  return "mm";
}

inline Eigen::Vector3d vec(const nlohmann::json& a) { return {a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>()}; }

inline std::string kinex_type(std::string t) { return t == "continuous" ? "revolute" : t; }

/// Alphanumeric runs, lower case: "XL,XC-330 v1:7" and a file-safe "XL_XC-330_v1_7" give the same tokens.
inline std::vector<std::string> tokens(const std::string& s) {
  std::vector<std::string> r;
  std::string cur;
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (std::isalnum(c)) cur += static_cast<char>(std::tolower(c));
    else if (!cur.empty()) r.push_back(std::move(cur)), cur.clear();
  }
  if (!cur.empty()) r.push_back(cur);
  return r;
}

/// Whether the instance name appears in the path as whole tokens (so ":1" never matches ":10").
inline bool path_contains(const std::string& path, const std::string& instance) {
  const auto p = tokens(path), n = tokens(instance);
  if (n.empty() || n.size() > p.size()) return false;
  for (std::size_t i = 0; i + n.size() <= p.size(); ++i)
    if (std::equal(n.begin(), n.end(), p.begin() + static_cast<long>(i))) return true;
  return false;
}

inline double line_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& point, const Eigen::Vector3d& axis) {
  const Eigen::Vector3d d = axis.normalized(), v = p - point;
  return (v - v.dot(d) * d).norm();
}

/// Reads a truth file for the assembly read from it (the STEP layout needs the solids' names).
inline Truth read_truth(const fs::path& file, const kx::Assembly& a) {
  const nlohmann::json j = read_json(file);
  Truth t;
  t.units = truth_units(j);
  t.to_mm = t.units == "m" ? 1000.0 : 1.0;
  PartSet all;
  for (const auto& p : a.parts) all.insert(p.name);
  auto joint_of = [](const nlohmann::json& jt, const char* axis, const char* point) {
    TruthJoint tj;
    tj.name = jt.value("name", jt.value("child", std::string()));
    tj.type = kinex_type(jt.at("type").get<std::string>());
    tj.parent = jt.at("parent").get<std::string>();
    tj.child = jt.at("child").get<std::string>();
    if (jt.contains(axis)) tj.axis = vec(jt[axis]).normalized();
    if (jt.contains(point)) tj.point = vec(jt[point]);
    return tj;
  };
  if (j.contains("links_to_step_instances")) {
    t.layout = "step";
    std::map<std::string, std::vector<std::string>> inst;
    for (const auto& [link, names] : j["links_to_step_instances"].items())
      for (const auto& n : names) inst[link].push_back(n.get<std::string>());
    for (const auto& jt : j["joints"]) t.joints.push_back(joint_of(jt, "axis_world", "point_world"));
    for (const auto& p : a.parts) {
      const std::string path = p.name + " " + p.source;
      // The link whose instance name is the longest match: a nested instance names the finer link.
      std::string best;
      std::size_t best_len = 0;
      int ties = 0;
      for (const auto& [link, names] : inst)
        for (const auto& n : names)
          if (path_contains(path, n)) {
            const std::size_t len = tokens(n).size();
            if (len > best_len) best = link, best_len = len, ties = 0;
            else if (len == best_len && link != best) ++ties;
          }
      if (best.empty()) {
        t.unassigned.insert(p.name);
        continue;
      }
      if (ties) t.notes.push_back(p.name + ": its path names instances of several links; taken as " + best);
      t.links[best].insert(p.name);
      if (lower(p.name).find("horn") == std::string::npos) continue;
      // A horn turns with the next link: it may be in either link of the joint of its own link whose axis
      // passes nearest it.
      const Eigen::Vector3d c = p.V.rows() ? Eigen::Vector3d(p.V.colwise().mean().transpose()) : Eigen::Vector3d::Zero();
      const TruthJoint* nearest = nullptr;
      double dmin = INFINITY;
      for (const auto& tj : t.joints)
        if (tj.parent == best || tj.child == best) {
          const double d = line_distance(c, tj.point, tj.axis);
          if (d < dmin) dmin = d, nearest = &tj;
        }
      if (nearest) {
        t.links[best].erase(p.name);
        t.either[p.name] = {nearest->parent, nearest->child};
      }
    }
    if (!t.unassigned.empty())
      t.notes.push_back(std::to_string(t.unassigned.size()) + " solid(s) named by no link's instance (not judged)");
  } else if (j.contains("links_to_part_files")) {
    t.layout = "urdf";
    for (const auto& [link, files] : j["links_to_part_files"].items())
      for (const auto& f : files) t.links[link].insert(stem_of(f.get<std::string>()));
    for (const auto& jt : j["joints"]) {
      TruthJoint tj = joint_of(jt, "axis_world", "point_world");
      if (tj.type == "fixed") continue;  // links_to_part_files and parent_parts already say it
      t.joints.push_back(tj);
    }
    // parent_parts / child_parts list every part rigid with each side: where a joint gives them, its sides
    // are those sets (link names such as ee_arm_link have no mesh). One link per distinct set.
    std::map<PartSet, std::string> by_set;
    for (const auto& [link, parts] : t.links) by_set[parts] = link;
    std::size_t k = 0;
    for (const auto& jt : j["joints"]) {
      if (kinex_type(jt.at("type").get<std::string>()) == "fixed") continue;
      TruthJoint& tj = t.joints[k++];
      for (const auto& [key, side] : {std::pair{"parent_parts", &tj.parent}, std::pair{"child_parts", &tj.child}}) {
        if (!jt.contains(key)) continue;
        PartSet s;
        for (const auto& f : jt[key]) s.insert(stem_of(f.get<std::string>()));
        auto it = by_set.find(s);
        if (it == by_set.end()) {
          std::string name;
          for (const auto& p : s) name += (name.empty() ? "" : "+") + p;
          for (const auto& p : s)
            for (auto& [link, parts] : t.links) parts.erase(p);
          t.links[name] = s;
          it = by_set.emplace(s, name).first;
        }
        *side = it->second;
      }
    }
    for (auto it = t.links.begin(); it != t.links.end();) it = it->second.empty() ? t.links.erase(it) : std::next(it);
  } else {
    t.layout = "nop";
    // Union of the fixed entries; every other part its own link.
    std::map<std::string, std::string> link_of;
    for (const auto& jt : j["joints"])
      for (const char* k : {"parent", "child"}) link_of[jt.at(k).get<std::string>()] = jt.at(k).get<std::string>();
    auto find = [&](std::string p) {
      while (link_of[p] != p) p = link_of[p];
      return p;
    };
    for (const auto& jt : j["joints"])
      if (jt.at("type").get<std::string>() == "fixed") {
        const std::string x = find(jt["parent"].get<std::string>()), y = find(jt["child"].get<std::string>());
        if (x != y) link_of[y] = x;
      }
    for (const auto& [p, l] : link_of) t.links[find(p)].insert(p);
    for (const auto& jt : j["joints"]) {
      if (jt.at("type").get<std::string>() == "fixed") continue;
      TruthJoint tj = joint_of(jt, "axis", "point");
      tj.parent = find(tj.parent);
      tj.child = find(tj.child);
      t.joints.push_back(tj);
    }
  }
  if (t.layout != "step") {
    PartSet placed;
    for (const auto& [link, parts] : t.links) placed.insert(parts.begin(), parts.end());
    for (const auto& p : placed)
      if (!all.count(p)) t.notes.push_back(std::string("truth names part ").append(p).append(", which the input lacks"));
    for (const auto& p : all)
      if (!placed.count(p)) t.unassigned.insert(p), t.notes.push_back(std::string("part ").append(p).append(" is in no truth link (not judged)"));
  }
  return t;
}

/// One truth joint against the model.
struct JointScore {
  const TruthJoint* truth = nullptr;
  const kx::ModelJoint* got = nullptr;  ///< null: missed
  bool type_ok = false, right = false;
  double angle_deg = 0, offset_mm = 0;  ///< offset: of the true axis point from the reported line (not for prismatic)
};

struct Score {
  std::vector<JointScore> joints;
  int right = 0, wrong_types = 0, missed = 0;
  std::vector<const kx::ModelJoint*> extra;
  std::vector<std::string> split;         ///< truth links whose parts kinex put in several links
  std::vector<std::string> joined;        ///< kinex links holding parts of several truth links ("a + b")
  std::vector<std::string> not_isolated;  ///< parts the README says touch nothing that kinex found touching
  double worst_angle = 0, worst_offset = 0;
  bool pass() const { return right == static_cast<int>(joints.size()) && extra.empty() && split.empty() && not_isolated.empty(); }
};

inline std::string join(const PartSet& s, const char* sep = ", ") {
  std::string r;
  for (const auto& p : s) r.append(r.empty() ? "" : sep).append(p);
  return r;
}

inline PartSet link_parts(const kx::Model& m, const std::string& link) {
  for (const auto& l : m.links)
    if (l.name == link) return {l.parts.begin(), l.parts.end()};
  return {};
}

/// Whether a link of kinex holds exactly what the truth link may: all its sure parts, and otherwise only
/// horns that may be there or parts the truth does not place.
inline bool side_matches(const PartSet& side, const Truth& t, const std::string& link) {
  const auto it = t.links.find(link);
  const PartSet sure = it == t.links.end() ? PartSet{} : it->second;
  if (!std::includes(side.begin(), side.end(), sure.begin(), sure.end())) return false;
  for (const auto& p : side) {
    if (sure.count(p) || t.unassigned.count(p)) continue;
    const auto e = t.either.find(p);
    if (e == t.either.end() || !e->second.count(link)) return false;
  }
  return true;
}

inline double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d u = a.normalized(), v = b.normalized();
  return std::atan2(u.cross(v).norm(), std::abs(u.dot(v))) * 180.0 / std::numbers::pi;
}

/// Matches the model's joints to the truth's by the parts on each side (either way round).
inline Score score(const kx::Model& m, const Truth& t) {
  Score s;
  std::vector<bool> used(m.joints.size(), false);
  for (const auto& tj : t.joints) {
    JointScore js;
    js.truth = &tj;
    for (std::size_t k = 0; k < m.joints.size(); ++k) {
      if (used[k]) continue;
      const PartSet p = link_parts(m, m.joints[k].parent), c = link_parts(m, m.joints[k].child);
      if ((side_matches(p, t, tj.parent) && side_matches(c, t, tj.child)) ||
          (side_matches(p, t, tj.child) && side_matches(c, t, tj.parent))) {
        used[k] = true;
        js.got = &m.joints[k];
        break;
      }
    }
    if (!js.got) {
      ++s.missed;
    } else {
      js.type_ok = kx::to_string(js.got->type) == tj.type;
      if (!js.type_ok) ++s.wrong_types;
      js.angle_deg = angle_between(js.got->direction, tj.axis);
      if (tj.type != "prismatic") js.offset_mm = line_distance(tj.point, js.got->point, js.got->direction) * t.to_mm;
      js.right = js.type_ok && js.angle_deg <= kMaxAngleDeg && js.offset_mm <= kMaxOffsetMm;
      if (js.right) ++s.right;
      s.worst_angle = std::max(s.worst_angle, js.angle_deg);
      s.worst_offset = std::max(s.worst_offset, js.offset_mm);
    }
    s.joints.push_back(js);
  }
  for (std::size_t k = 0; k < m.joints.size(); ++k)
    if (!used[k]) s.extra.push_back(&m.joints[k]);
  std::map<std::string, std::string> link_of;
  for (const auto& l : m.links)
    for (const auto& p : l.parts) link_of[p] = l.name;
  for (const auto& [link, parts] : t.links) {
    std::set<std::string> in;
    for (const auto& p : parts) in.insert(link_of.count(p) ? link_of[p] : "?");
    if (in.size() > 1) s.split.push_back(link);
  }
  std::map<std::string, std::string> truth_link;
  for (const auto& [link, parts] : t.links)
    for (const auto& p : parts) truth_link[p] = link;
  for (const auto& l : m.links) {
    PartSet in;
    for (const auto& p : l.parts)
      if (truth_link.count(p)) in.insert(truth_link[p]);
    if (in.size() > 1) s.joined.push_back(join(in, " + "));
  }
  return s;
}

/// One input read, run as its README asks, and scored.
struct Outcome {
  std::string skipped;                 ///< why it was not run (a reader that refuses the format today)
  std::string error;                   ///< it failed
  Truth truth;
  kx::fit::ExtractResult result;
  Score score;
  double seconds = 0;                  ///< extraction (both runs where the README asks for two)
  std::vector<std::string> notes;
};

inline Outcome run(const RealInput& in, kx::gpu::Backend backend = kx::gpu::Backend::Cpu) {
  Outcome o;
  const RunSpec spec = run_spec(in.name);
  kx::Assembly a;
  try {
    const nlohmann::json j = read_json(in.truth);
    a = kx::read_assembly(in.input.string(), {truth_units(j)});
  } catch (const kx::InputError& e) {
    const std::string what = e.what();
    if (is_step(in.input) && what.find("unsupported file type") != std::string::npos) o.skipped = std::string("STEP not readable yet: ").append(what);
    else o.error = what;
    return o;
  } catch (const std::exception& e) {
    o.error = e.what();
    return o;
  }
  try {
    o.truth = read_truth(in.truth, a);
    o.notes = o.truth.notes;
    kx::fit::ExtractOptions opt;
    if (!spec.isolated_at_default.empty()) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto d = kx::gpu::extract(a, opt, backend);
      o.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const PartSet iso(d.model.isolated.begin(), d.model.isolated.end());
      for (const auto& p : spec.isolated_at_default)
        if (!iso.count(p)) o.score.not_isolated.push_back(p);
    }
    opt.tolerance = spec.tolerance;
    opt.base = spec.base;
    const auto t0 = std::chrono::steady_clock::now();
    o.result = kx::gpu::extract(a, opt, backend);
    o.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto not_isolated = o.score.not_isolated;
    o.score = score(o.result.model, o.truth);
    o.score.not_isolated = not_isolated;
    if (!spec.why.empty()) o.notes.insert(o.notes.begin(), spec.why);
  } catch (const std::exception& e) {
    o.error = e.what();
  }
  return o;
}

}  // namespace kxr
