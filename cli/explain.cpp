// kinex explain INPUT A B: what kinex read between two parts or links, and what decided (CLI.md).
#include "explain.h"

#include "input.h"

#include "kx/core/errors.h"
#include "kx/gpu/contacts.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace kx::cli {
namespace {

using nlohmann::ordered_json;
using Reading = fit::ExtractResult::Reading;

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      const bool same = std::tolower(static_cast<unsigned char>(a[i - 1])) == std::tolower(static_cast<unsigned char>(b[j - 1]));
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (same ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// The parts a name stands for: a part, else a link (all its parts). InputError listing near names when
/// it is neither.
std::set<std::string> parts_named(const Model& m, const std::string& name, const std::string& input) {
  for (const auto& p : m.parts)
    if (p.name == name) return {name};
  for (const auto& l : m.links)
    if (l.name == name) return {l.parts.begin(), l.parts.end()};
  std::vector<std::pair<std::size_t, std::string>> near;
  std::set<std::string> all;
  for (const auto& p : m.parts) all.insert(p.name);
  for (const auto& l : m.links) all.insert(l.name);
  for (const auto& n : all) {
    const std::size_t d = edit_distance(n, name);
    const bool contains = lower(n).find(lower(name)) != std::string::npos || lower(name).find(lower(n)) != std::string::npos;
    if (contains || d <= std::max<std::size_t>(2, name.size() / 3)) near.push_back({contains ? 0 : d, n});
  }
  std::sort(near.begin(), near.end());
  std::string msg = input + ": no part or link named '" + name + "'";
  if (!near.empty()) {
    msg += "; near names:";
    for (std::size_t i = 0; i < near.size() && i < 8; ++i) msg += (i ? ", " : " ") + near[i].second;
  } else {
    msg += " (" + std::to_string(m.parts.size()) + " parts; `kinex info " + input + "` lists them)";
  }
  throw InputError(msg);
}

const ModelLink* link_of(const Model& m, const std::string& part) {
  for (const auto& l : m.links)
    if (std::find(l.parts.begin(), l.parts.end(), part) != l.parts.end()) return &l;
  return nullptr;
}

bool meets(const std::vector<std::string>& side, const std::set<std::string>& parts) {
  return std::any_of(side.begin(), side.end(), [&](const std::string& p) { return parts.count(p) > 0; });
}

ordered_json vec(const Eigen::Vector3d& v) { return ordered_json::array({v.x(), v.y(), v.z()}); }

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + v[i];
  return s;
}

std::string fmt(const char* f, double x) {
  char b[64];
  std::snprintf(b, sizeof b, f, x);
  return b;
}

std::string fmt_vec(const Eigen::Vector3d& v) {
  char b[128];
  std::snprintf(b, sizeof b, "(%.5f, %.5f, %.5f)", v.x(), v.y(), v.z());
  return b;
}

}  // namespace

CLI::App* add_explain_subcommand(CLI::App& app, ExplainArgs& a) {
  auto* sub = app.add_subcommand("explain", "Print what kinex read between two parts or links and what decided");
  sub->add_option("INPUT", a.input, "the assembly")->required();
  sub->add_option("A", a.a, "a part or link name")->required();
  sub->add_option("B", a.b, "a part or link name")->required();
  sub->add_option("--format", a.format, "text or json")->check(CLI::IsMember({"text", "json"}));
  sub->add_option("--units", a.units, "unit of the input's coordinates")->check(CLI::IsMember({"mm", "m", "in"}));
  sub->add_option("--tolerance", a.tolerance, "contact tolerance in model units (default 2e-4 x bounding-box diagonal)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--base", a.base, "parts that stay put (comma-separated)")->delimiter(',');
  sub->add_option("--backend", a.backend, "triangle tests on auto|opencl|cpu")->check(CLI::IsMember({"auto", "opencl", "cpu"}));
  sub->add_flag("--keep-fasteners", a.keep_fasteners, "read nuts, bolts, screws and washers as the geometry says");
  return sub;
}

int run_explain(const ExplainArgs& a) {
  fit::ExtractOptions opt;
  opt.tolerance = a.tolerance;
  opt.base = a.base;
  opt.keep_fasteners = a.keep_fasteners;
  opt.trial_depths = true;  // the free trials' deepest points are part of what explain shows
  const Extracted ext = extract_input(a.input, {a.units, a.tolerance, gpu::parse_backend(a.backend), false}, opt);
  const fit::ExtractResult& r = ext.result;
  const Model& m = r.model;
  const std::set<std::string> pa = parts_named(m, a.a, a.input), pb = parts_named(m, a.b, a.input);
  const ModelLink* la = link_of(m, *pa.begin());
  const ModelLink* lb = link_of(m, *pb.begin());

  // What the model says between them.
  std::string verdict;
  const ModelJoint* joint = nullptr;
  std::vector<const Model::Rigid*> rigid;
  std::vector<const Model::PartsReason*> stops, unresolved;
  for (const auto& j : m.joints)
    if (la && lb && ((j.parent == la->name && j.child == lb->name) || (j.parent == lb->name && j.child == la->name))) joint = &j;
  auto between = [&](const std::vector<std::string>& parts) {
    return parts.size() == 2 && ((pa.count(parts[0]) && pb.count(parts[1])) || (pa.count(parts[1]) && pb.count(parts[0])));
  };
  for (const auto& e : m.rigid)
    if (between(e.parts)) rigid.push_back(&e);
  for (const auto& e : m.stops)
    if (between(e.parts)) stops.push_back(&e);
  for (const auto& e : m.unresolved)
    if (e.parts.size() >= 2 && between({e.parts[0], e.parts[1]})) unresolved.push_back(&e);
  if (la && lb && la == lb) verdict = "one link (" + la->name + "): rigid";
  else if (joint) verdict = std::string(to_string(joint->type)) + " joint " + joint->name;
  else if (!stops.empty()) verdict = "a stop: no joint, not rigid";
  else if (!unresolved.empty()) verdict = "unresolved";
  else verdict = "no joint between their links";

  std::vector<const Reading*> rs;
  for (const auto& e : r.readings)
    if ((meets(e.parts_a, pa) && meets(e.parts_b, pb)) || (meets(e.parts_a, pb) && meets(e.parts_b, pa))) rs.push_back(&e);

  if (a.format == "json") {
    ordered_json j;
    j["input"] = a.input;
    j["a"] = {{"name", a.a}, {"parts", std::vector<std::string>(pa.begin(), pa.end())}, {"link", la ? la->name : ""}};
    j["b"] = {{"name", a.b}, {"parts", std::vector<std::string>(pb.begin(), pb.end())}, {"link", lb ? lb->name : ""}};
    j["tolerance"] = m.tolerance;
    j["units"] = m.units;
    j["verdict"] = verdict;
    if (joint) {
      ordered_json jt{{"name", joint->name}, {"type", to_string(joint->type)}, {"point", vec(joint->point)}, {"direction", vec(joint->direction)}};
      if (joint->limits) jt["limits"] = {{"lower", joint->limits->lower ? ordered_json(*joint->limits->lower) : ordered_json(nullptr)},
                                         {"upper", joint->limits->upper ? ordered_json(*joint->limits->upper) : ordered_json(nullptr)}};
      if (joint->turn_limits)
        jt["turn_limits"] = {{"lower", joint->turn_limits->lower ? ordered_json(*joint->turn_limits->lower) : ordered_json(nullptr)},
                             {"upper", joint->turn_limits->upper ? ordered_json(*joint->turn_limits->upper) : ordered_json(nullptr)}};
      auto reasons = [](const LimitReasons& w) {
        return ordered_json{{"lower", w.lower ? ordered_json(*w.lower) : ordered_json(nullptr)},
                            {"upper", w.upper ? ordered_json(*w.upper) : ordered_json(nullptr)}};
      };
      if (joint->limit_reasons) jt["limit_reasons"] = reasons(*joint->limit_reasons);
      if (joint->turn_limit_reasons) jt["turn_limit_reasons"] = reasons(*joint->turn_limit_reasons);
      jt["reason"] = joint->reason;
      if (joint->needs_check) jt["needs_check"] = true;
      jt["sweeps"] = ordered_json::array();
      for (const auto& sw : r.sweeps)
        if (sw.joint == joint->name)
          jt["sweeps"].push_back({{"motion", sw.turn ? "turn" : "slide"}, {"sign", sw.sign}, {"queries", sw.queries}, {"limited", sw.limited}, {"seconds", sw.seconds}});
      j["joint"] = jt;
    }
    j["rigid"] = ordered_json::array();
    for (const auto* e : rigid) j["rigid"].push_back({{"parts", e->parts}, {"kind", e->kind}, {"reason", e->reason}});
    j["stops"] = ordered_json::array();
    for (const auto* e : stops) j["stops"].push_back({{"parts", e->parts}, {"reason", e->reason}});
    j["readings"] = ordered_json::array();
    for (const Reading* e : rs) {
      ordered_json x{{"parts_a", e->parts_a}, {"parts_b", e->parts_b}, {"area", e->area}, {"surface", e->surface},
                     {"outcome", e->outcome}, {"reason", e->reason}};
      if (!e->rigid_kind.empty()) x["rigid_kind"] = e->rigid_kind;
      x["cues"] = ordered_json::array();
      for (const auto& c : e->cues) {
        ordered_json cj{{"kind", c.kind}, {"point", vec(c.point)}, {"direction", vec(c.direction)}, {"area", c.area}};
        if (c.radius) cj["radius"] = *c.radius, cj["rms"] = c.rms;
        x["cues"].push_back(cj);
      }
      x["motions"] = ordered_json::array();
      for (const auto& t : e->trials) {
        ordered_json tj{{"motion", t.motion}, {"sign", t.sign}, {"direction", vec(t.direction)}, {"step", t.step},
                        {"depth", t.depth}, {"allowance", t.allowance}, {"blocked", t.blocked}, {"keeps_contact", t.keeps}, {"verdict", t.verdict}};
        if (t.motion == "turn") tj["point"] = vec(t.point);
        if (!t.into.empty()) tj["into"] = t.into;
        if (t.at) tj["at"] = vec(*t.at);
        if (t.travel) tj["travel"] = *t.travel;
        x["motions"].push_back(tj);
      }
      j["readings"].push_back(x);
    }
    std::cout << j.dump(2) << "\n";
    return 0;
  }

  std::ostringstream o;
  o << a.a << " (" << (la ? "link " + la->name : "no link") << ") and " << a.b << " (" << (lb ? "link " + lb->name : "no link") << ")\n";
  o << "tolerance " << m.tolerance << " " << m.units << "\n";
  o << "verdict: " << verdict << "\n";
  if (joint) {
    o << "  axis " << fmt_vec(joint->point) << " direction " << fmt_vec(joint->direction);
    if (joint->radius) o << ", radius " << fmt("%.4f", *joint->radius);
    o << ", cue " << (joint->axis_cue.empty() ? "-" : joint->axis_cue) << "\n";
    o << "  reason: " << joint->reason << "\n";
    auto lim = [&](const char* what, const std::optional<Limits>& l, const std::optional<LimitReasons>& why, bool turn) {
      if (!l) return;
      auto side = [&](const std::optional<double>& v, const std::optional<std::string>& reason) {
        if (!v) return std::string("free");
        return fmt("%.4f", turn ? *v * 180.0 / 3.14159265358979323846 : *v) + (reason && !reason->empty() ? " (" + *reason + ")" : "");
      };
      if (turn && !l->lower && !l->upper) {
        o << "  " << what << " limits: free all the way round\n";
        return;
      }
      o << "  " << what << " limits: " << side(l->lower, why ? why->lower : std::nullopt) << " .. " << side(l->upper, why ? why->upper : std::nullopt)
        << (turn ? " degrees" : " " + m.units) << "\n";
    };
    const bool turn_only = joint->type == JointType::Revolute;
    lim(turn_only ? "turn" : "slide", joint->limits, joint->limit_reasons, turn_only);
    lim("turn", joint->turn_limits, joint->turn_limit_reasons, true);
    for (const auto& sw : r.sweeps)
      if (sw.joint == joint->name)
        o << "  swept " << (sw.turn ? "turn" : "slide") << (sw.sign > 0 ? " +" : " -") << ": " << sw.queries << " collision queries in "
          << fmt("%.3g", sw.seconds) << " s, " << (sw.limited ? "stopped (the limit above)" : "free over the whole range") << "\n";
  }
  for (const auto* e : rigid) o << "  rigid " << e->parts[0] << " / " << e->parts[1] << " [" << (e->kind.empty() ? "-" : e->kind) << "]: " << e->reason << "\n";
  for (const auto* e : stops) o << "  stop " << join(e->parts) << ": " << e->reason << "\n";
  for (const auto* e : unresolved) o << "  unresolved " << join(e->parts) << ": " << e->reason << "\n";
  if (rs.empty()) o << "their parts never touched at the tolerance: no contact was read\n";
  for (const Reading* e : rs) {
    o << "\ncontact read between [" << join(e->parts_a) << "] and [" << join(e->parts_b) << "]: area " << fmt("%.4g", e->area) << ", surface "
      << e->surface << "\n";
    for (const auto& c : e->cues) {
      o << "  cue " << c.kind << ": " << (c.kind == "plane" ? "normal " : "axis ") << fmt_vec(c.direction) << " through " << fmt_vec(c.point);
      if (c.radius) o << ", radius " << fmt("%.4f", *c.radius) << ", rms " << fmt("%.2g", c.rms);
      o << ", area " << fmt("%.4g", c.area) << (c.kind == "plane" ? " (both sides)" : "") << "\n";
    }
    for (const auto& t : e->trials) {
      o << "  " << t.motion << (t.sign > 0 ? " +" : " -") << " along " << fmt_vec(t.direction) << " by "
        << (t.motion == "turn" ? fmt("%.4g deg", t.step * 180.0 / 3.14159265358979323846) : fmt("%.4g", t.step)) << ": " << t.verdict;
      if (t.blocked) {
        o << ", " << fmt("%.4g", t.depth) << " deeper into " << t.into;
        if (t.at) o << " at " << fmt_vec(*t.at);
        if (t.allowance > 0) o << " (of which " << fmt("%.3g", t.allowance) << " is the tessellations' chordal error)";
      } else
        o << " (deepest " << fmt("%.3g", t.depth) << (t.at ? " at " + fmt_vec(*t.at) : std::string()) << ", " << fmt("%.0f", 100 * t.keeps)
          << " % of the contact slides on itself)";
      if (t.travel) o << ", contact ends after " << fmt("%.4g", *t.travel);
      o << "\n";
    }
    o << "  decided: " << e->outcome << (e->rigid_kind.empty() ? "" : " (" + e->rigid_kind + ")") << ": " << e->reason << "\n";
  }
  std::cout << o.str();
  return 0;
}

}  // namespace kx::cli
