#include "kx/model/compare.h"

#include "kx/core/errors.h"

#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <set>
#include <sstream>

namespace kx {
namespace {

using PartSet = std::set<std::string>;

std::map<std::string, PartSet> link_parts(const Model& m) {
  std::map<std::string, PartSet> out;
  for (const auto& l : m.links) out[l.name].insert(l.parts.begin(), l.parts.end());
  // A link not listed (a truth file may list joints only) is the part of the same name.
  for (const auto& j : m.joints)
    for (const auto* n : {&j.parent, &j.child})
      if (!out.count(*n)) out[*n] = {*n};
  return out;
}

bool overlap(const PartSet& x, const PartSet& y) {
  for (const auto& p : x)
    if (y.count(p)) return true;
  return false;
}

double axis_angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double c = std::abs(a.normalized().dot(b.normalized()));
  return std::acos(std::min(1.0, c)) * 180.0 / std::numbers::pi;
}

double line_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& d, const Eigen::Vector3d& q) {
  const Eigen::Vector3d u = d.normalized(), v = q - p;
  return (v - v.dot(u) * u).norm();
}

}  // namespace

Comparison compare(const Model& a, const Model& b, double max_deg, double max_dist) {
  if (a.units != b.units) throw InputError("the models are in different units (" + a.units + " and " + b.units + ")");
  Comparison c;
  c.max_deg = max_deg;
  c.max_dist = max_dist;
  c.units = a.units;
  const auto la = link_parts(a), lb = link_parts(b);
  std::vector<bool> used(b.joints.size(), false);
  for (const auto& ja : a.joints) {
    int best = -1;
    double best_key = INFINITY;
    for (std::size_t k = 0; k < b.joints.size(); ++k) {
      if (used[k]) continue;
      const auto& jb = b.joints[k];
      const bool same = overlap(la.at(ja.parent), lb.at(jb.parent)) && overlap(la.at(ja.child), lb.at(jb.child));
      const bool swapped = overlap(la.at(ja.parent), lb.at(jb.child)) && overlap(la.at(ja.child), lb.at(jb.parent));
      if (!same && !swapped) continue;
      const bool same_contact = !ja.contact_parts[0].empty() &&
                                PartSet(ja.contact_parts.begin(), ja.contact_parts.end()) == PartSet(jb.contact_parts.begin(), jb.contact_parts.end());
      // Same contact first (keys below 1000), then the smaller angle.
      const double key = (same_contact ? 0 : 1000) + axis_angle_deg(ja.direction, jb.direction);
      if (key < best_key) best_key = key, best = static_cast<int>(k);
    }
    JointComparison r;
    r.name_a = ja.name;
    r.type_a = ja.type;
    if (best >= 0) {
      used[static_cast<std::size_t>(best)] = true;
      const auto& jb = b.joints[static_cast<std::size_t>(best)];
      r.name_b = jb.name;
      r.type_b = jb.type;
      r.matched = true;
      r.types_agree = ja.type == jb.type;
      r.angle_deg = axis_angle_deg(ja.direction, jb.direction);
      if (ja.type != JointType::Prismatic && jb.type != JointType::Prismatic)
        r.offset = std::max(line_distance(ja.point, ja.direction, jb.point), line_distance(jb.point, jb.direction, ja.point));
      if (ja.radius && jb.radius) r.radius_diff = *jb.radius - *ja.radius;
      r.within = r.types_agree && *r.angle_deg <= max_deg && (!r.offset || *r.offset <= max_dist);
    }
    c.joints.push_back(r);
  }
  for (std::size_t k = 0; k < b.joints.size(); ++k)
    if (!used[k]) {
      JointComparison r;
      r.name_b = b.joints[k].name;
      r.type_b = b.joints[k].type;
      c.joints.push_back(r);
    }
  c.all_within = std::all_of(c.joints.begin(), c.joints.end(), [](const JointComparison& r) { return r.within; });
  return c;
}

std::string comparison_table(const Comparison& c) {
  std::ostringstream s;
  char line[512];
  const std::string offset_head = "offset " + c.units, radius_head = "radius diff " + c.units;
  std::snprintf(line, sizeof line, "%-32s %-32s %-12s %-12s %10s %12s %14s  %s\n", "joint (a)", "joint (b)", "type (a)", "type (b)",
                "angle deg", offset_head.c_str(), radius_head.c_str(), "verdict");
  s << line;
  for (const auto& r : c.joints) {
    char ang[32] = "-", off[32] = "-", rad[32] = "-";
    if (r.angle_deg) std::snprintf(ang, sizeof ang, "%.4g", *r.angle_deg);
    if (r.offset) std::snprintf(off, sizeof off, "%.4g", *r.offset);
    if (r.radius_diff) std::snprintf(rad, sizeof rad, "%.4g", *r.radius_diff);
    const char* verdict = !r.matched ? (r.name_a.empty() ? "only in b" : "only in a")
                          : !r.types_agree ? "types differ"
                          : r.within ? "ok"
                                     : "beyond limits";
    std::snprintf(line, sizeof line, "%-32s %-32s %-12s %-12s %10s %12s %14s  %s\n", r.name_a.empty() ? "-" : r.name_a.c_str(),
                  r.name_b.empty() ? "-" : r.name_b.c_str(), r.type_a ? to_string(*r.type_a) : "-",
                  r.type_b ? to_string(*r.type_b) : "-", ang, off, rad, verdict);
    s << line;
  }
  std::snprintf(line, sizeof line, "%s: limits %.4g deg angle, %.4g %s offset\n", c.all_within ? "match" : "no match", c.max_deg,
                c.max_dist, c.units.c_str());
  s << line;
  return s.str();
}

std::string comparison_json(const Comparison& c) {
  nlohmann::ordered_json j;
  j["match"] = c.all_within;
  j["max_deg"] = c.max_deg;
  j["max_dist"] = c.max_dist;
  j["units"] = c.units;
  j["joints"] = nlohmann::ordered_json::array();
  auto opt = [](const std::optional<double>& v) { return v ? nlohmann::ordered_json(*v) : nlohmann::ordered_json(nullptr); };
  auto str = [](const std::string& v) { return v.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(v); };
  auto type = [](const std::optional<JointType>& t) { return t ? nlohmann::ordered_json(to_string(*t)) : nlohmann::ordered_json(nullptr); };
  for (const auto& r : c.joints)
    j["joints"].push_back({{"a", str(r.name_a)},
                           {"b", str(r.name_b)},
                           {"type_a", type(r.type_a)},
                           {"type_b", type(r.type_b)},
                           {"matched", r.matched},
                           {"types_agree", r.types_agree},
                           {"angle_deg", opt(r.angle_deg)},
                           {"offset", opt(r.offset)},
                           {"radius_diff", opt(r.radius_diff)},
                           {"within", r.within}});
  return j.dump(2) + "\n";
}

}  // namespace kx
