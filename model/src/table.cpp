#include "kx/model/table.h"

#include "kx/core/angles.h"

#include <cstdio>
#include <sstream>

namespace kx {

std::string joint_table(const Model& m) {
  std::ostringstream s;
  char line[512];
  std::snprintf(line, sizeof line, "%zu parts, %zu links, %zu joints, tolerance %.6g %s\n", m.parts.size(), m.links.size(), m.joints.size(),
                m.tolerance, m.units.c_str());
  s << line;
  std::snprintf(line, sizeof line, "%-30s %-12s %-20s %-20s %-30s %-26s %10s %10s\n", "joint", "type", "parent", "child", "axis point",
                "axis direction", "radius", "rms");
  s << line;
  for (const auto& j : m.joints) {
    char pt[64], dir[64], rad[32];
    // + 0.0 prints a negative zero as 0.
    std::snprintf(pt, sizeof pt, "(%.4f, %.4f, %.4f)", j.point.x() + 0.0, j.point.y() + 0.0, j.point.z() + 0.0);
    std::snprintf(dir, sizeof dir, "(%.5f, %.5f, %.5f)", j.direction.x() + 0.0, j.direction.y() + 0.0, j.direction.z() + 0.0);
    if (j.radius) std::snprintf(rad, sizeof rad, "%.4f", *j.radius);
    else std::snprintf(rad, sizeof rad, "-");
    std::snprintf(line, sizeof line, "%-30s %-12s %-20s %-20s %-30s %-26s %10s %10.2g%s\n", j.name.c_str(), to_string(j.type), j.parent.c_str(),
                  j.child.c_str(), pt, dir, rad, j.rms, j.needs_check ? "  needs check" : "");
    s << line;
  }
  // Limits, where they were swept: each side, and why it is there.
  for (const auto& j : m.joints) {
    auto range = [&](const std::optional<Limits>& l, const std::optional<LimitReasons>& why, bool turn) {
      if (!l) return std::string();
      if (!l->lower && !l->upper) return std::string(turn ? "turn free all the way round" : "slide free");
      auto side = [&](const std::optional<double>& v, const std::optional<std::string>& r) {
        if (!v) return std::string("free");
        char b[64];
        std::snprintf(b, sizeof b, "%.4f", (turn ? *v * kDegPerRad : *v) + 0.0);
        return std::string(b) + (r ? " (" + *r + ")" : std::string());
      };
      return std::string(turn ? "turn " : "slide ") + side(l->lower, why ? why->lower : std::nullopt) + " .. " +
             side(l->upper, why ? why->upper : std::nullopt) + (turn ? " degrees" : " " + m.units);
    };
    const bool turn_only = j.type == JointType::Revolute;
    const std::string a = range(j.limits, j.limit_reasons, turn_only);
    const std::string b = j.type == JointType::Cylindrical ? range(j.turn_limits, j.turn_limit_reasons, true) : std::string();
    if (a.empty() && b.empty()) continue;
    s << "limits " << j.name << ": " << a << (a.empty() || b.empty() ? "" : "; ") << b << "\n";
  }
  for (const auto& l : m.links)
    if (l.parts.size() > 1) {
      s << "link " << l.name << ":";
      for (const auto& p : l.parts) s << " " << p;
      s << "\n";
    }
  for (const auto& e : m.merged) s << "merged " << e.part << " into " << e.into << ": " << e.reason << "\n";
  for (const auto& e : m.stops) s << "stop " << e.parts[0] << " / " << e.parts[1] << ": " << e.reason << "\n";
  for (const auto& e : m.loops) s << "loop " << e.parts[0] << " / " << e.parts[1] << ": " << e.reason << "\n";
  for (const auto& e : m.unresolved) {
    s << "unresolved";
    for (const auto& p : e.parts) s << " " << p;
    s << ": " << e.reason << "\n";
  }
  for (const auto& p : m.isolated) s << "isolated: " << p << " touches nothing at tolerance " << m.tolerance << "\n";
  return s.str();
}

}  // namespace kx
