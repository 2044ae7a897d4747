#include "kx/model/model.h"

#include <nlohmann/json.hpp>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <random>
#include <unistd.h>

namespace kx {
namespace {

using nlohmann::ordered_json;

ordered_json vec(const Eigen::Vector3d& v) { return ordered_json::array({v.x(), v.y(), v.z()}); }

ordered_json limits_json(const std::optional<Limits>& l) {
  if (!l) return nullptr;
  ordered_json j;
  j["lower"] = l->lower ? ordered_json(*l->lower) : ordered_json(nullptr);
  j["upper"] = l->upper ? ordered_json(*l->upper) : ordered_json(nullptr);
  return j;
}

ordered_json reasons_json(const LimitReasons& r) {
  ordered_json j;
  j["lower"] = r.lower ? ordered_json(*r.lower) : ordered_json(nullptr);
  j["upper"] = r.upper ? ordered_json(*r.upper) : ordered_json(nullptr);
  return j;
}

std::optional<LimitReasons> reasons_from(const ordered_json& j) {
  if (!j.is_object()) return std::nullopt;
  LimitReasons r;
  if (j.contains("lower") && j["lower"].is_string()) r.lower = j["lower"].get<std::string>();
  if (j.contains("upper") && j["upper"].is_string()) r.upper = j["upper"].get<std::string>();
  return r;
}

std::optional<Limits> limits_from(const ordered_json& j) {
  if (j.is_null()) return std::nullopt;
  Limits l;
  if (!j.at("lower").is_null()) l.lower = j.at("lower").get<double>();
  if (!j.at("upper").is_null()) l.upper = j.at("upper").get<double>();
  return l;
}

Eigen::Vector3d vec_from(const ordered_json& j) {
  if (!j.is_array() || j.size() != 3) throw std::runtime_error("expected an array of 3 numbers");
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

ordered_json parts_reason(const std::vector<Model::PartsReason>& v, const char* key) {
  ordered_json a = ordered_json::array();
  for (const auto& e : v) a.push_back({{key, e.parts}, {"reason", e.reason}});
  return a;
}

}  // namespace

std::string to_json(const Model& m) {
  ordered_json j;
  j["format"] = "kinex-model/1";
  j["units"] = m.units;
  j["source"] = m.source;
  if (m.tolerance > 0) j["tolerance"] = m.tolerance;
  j["parts"] = ordered_json::array();
  for (const auto& p : m.parts) {
    ordered_json e{{"name", p.name}, {"source", p.source}};
    if (p.triangles >= 0) e["triangles"] = p.triangles;
    if (p.points >= 0) e["points"] = p.points;
    j["parts"].push_back(e);
  }
  j["links"] = ordered_json::array();
  for (const auto& l : m.links) j["links"].push_back({{"name", l.name}, {"parts", l.parts}});
  j["roots"] = m.roots;
  j["joints"] = ordered_json::array();
  for (const auto& jt : m.joints) {
    ordered_json e;
    e["name"] = jt.name;
    e["type"] = to_string(jt.type);
    e["parent"] = jt.parent;
    e["child"] = jt.child;
    e["axis"] = {{"point", vec(jt.point)}, {"direction", vec(jt.direction)}};
    e["limits"] = limits_json(jt.limits);
    if (jt.type == JointType::Cylindrical) e["turn_limits"] = limits_json(jt.turn_limits);
    if (jt.limit_reasons) e["limit_reasons"] = reasons_json(*jt.limit_reasons);
    if (jt.turn_limit_reasons) e["turn_limit_reasons"] = reasons_json(*jt.turn_limit_reasons);
    e["contact"] = {{"parts", jt.contact_parts},
                    {jt.contact_points ? "points" : "triangles", jt.contact_triangles},
                    {"area", jt.contact_area},
                    {"surface", jt.surface}};
    ordered_json fit;
    fit["radius"] = jt.radius ? ordered_json(*jt.radius) : ordered_json(nullptr);
    fit["rms"] = jt.rms;
    fit["direction_sigma_deg"] = jt.direction_sigma_deg ? ordered_json(*jt.direction_sigma_deg) : ordered_json(nullptr);
    e["fit"] = fit;
    if (!jt.reason.empty()) e["reason"] = jt.reason;
    if (jt.needs_check) e["needs_check"] = true;
    if (!jt.axis_cue.empty()) e["axis_cue"] = jt.axis_cue;
    if (jt.cue_agreement_deg) e["cue_agreement_deg"] = *jt.cue_agreement_deg;
    j["joints"].push_back(e);
  }
  if (!m.isolated.empty()) j["isolated"] = m.isolated;
  if (!m.merged.empty()) {
    j["merged"] = ordered_json::array();
    for (const auto& e : m.merged) j["merged"].push_back({{"part", e.part}, {"into", e.into}, {"reason", e.reason}});
  }
  if (!m.rigid.empty()) {
    j["rigid"] = ordered_json::array();
    for (const auto& e : m.rigid) {
      ordered_json r{{"parts", e.parts}, {"reason", e.reason}};
      if (!e.kind.empty()) r["kind"] = e.kind;
      j["rigid"].push_back(r);
    }
  }
  if (!m.stops.empty()) j["stops"] = parts_reason(m.stops, "parts");
  if (!m.loops.empty()) j["loops"] = parts_reason(m.loops, "links");
  if (!m.unresolved.empty()) j["unresolved"] = parts_reason(m.unresolved, "parts");
  return j.dump(2) + "\n";
}

const char* to_string(JointType t) {
  switch (t) {
    case JointType::Revolute: return "revolute";
    case JointType::Prismatic: return "prismatic";
    case JointType::Cylindrical: return "cylindrical";
    case JointType::Spherical: return "spherical";
    case JointType::Planar: return "planar";
  }
  return "?";
}

std::optional<JointType> parse_joint_type(std::string_view name) {
  for (JointType t : {JointType::Revolute, JointType::Prismatic, JointType::Cylindrical, JointType::Spherical, JointType::Planar})
    if (name == to_string(t)) return t;
  return std::nullopt;
}

std::ostream& operator<<(std::ostream& o, JointType t) { return o << to_string(t); }

Model model_from_json(const std::string& text, const std::string& origin) {
  try {
    const ordered_json j = ordered_json::parse(text);
    if (j.value("format", "") != "kinex-model/1") throw std::runtime_error("not a kinex-model/1 document (\"format\")");
    Model m;
    m.units = j.at("units").get<std::string>();
    m.source = j.value("source", "");
    m.tolerance = j.value("tolerance", 0.0);
    for (const auto& p : j.at("parts")) {
      ModelPart mp;
      mp.name = p.at("name").get<std::string>();
      mp.source = p.value("source", "");
      mp.triangles = p.value("triangles", -1L);
      mp.points = p.value("points", -1L);
      m.parts.push_back(mp);
    }
    for (const auto& l : j.at("links")) m.links.push_back({l.at("name").get<std::string>(), l.at("parts").get<std::vector<std::string>>()});
    m.roots = j.at("roots").get<std::vector<std::string>>();
    for (const auto& e : j.at("joints")) {
      ModelJoint jt;
      jt.name = e.at("name").get<std::string>();
      const std::string type = e.at("type").get<std::string>();
      const std::optional<JointType> t = parse_joint_type(type);
      if (!t) throw std::runtime_error("joint '" + jt.name + "': unknown type '" + type + "'");
      jt.type = *t;
      jt.parent = e.at("parent").get<std::string>();
      jt.child = e.at("child").get<std::string>();
      jt.point = vec_from(e.at("axis").at("point"));
      jt.direction = vec_from(e.at("axis").at("direction"));
      if (e.contains("limits")) jt.limits = limits_from(e["limits"]);
      if (e.contains("turn_limits")) jt.turn_limits = limits_from(e["turn_limits"]);
      if (e.contains("limit_reasons")) jt.limit_reasons = reasons_from(e["limit_reasons"]);
      if (e.contains("turn_limit_reasons")) jt.turn_limit_reasons = reasons_from(e["turn_limit_reasons"]);
      if (e.contains("contact")) {
        const auto& c = e["contact"];
        if (c.contains("parts") && c["parts"].size() == 2) jt.contact_parts = {c["parts"][0].get<std::string>(), c["parts"][1].get<std::string>()};
        if (c.contains("triangles") && c["triangles"].size() == 2) jt.contact_triangles = {c["triangles"][0].get<long>(), c["triangles"][1].get<long>()};
        if (c.contains("points") && c["points"].size() == 2) {
          jt.contact_triangles = {c["points"][0].get<long>(), c["points"][1].get<long>()};
          jt.contact_points = true;
        }
        jt.contact_area = c.value("area", 0.0);
        jt.surface = c.value("surface", "");
      }
      if (e.contains("fit")) {
        const auto& f = e["fit"];
        if (f.contains("radius") && !f["radius"].is_null()) jt.radius = f["radius"].get<double>();
        if (f.contains("rms") && !f["rms"].is_null()) jt.rms = f["rms"].get<double>();
        if (f.contains("direction_sigma_deg") && !f["direction_sigma_deg"].is_null()) jt.direction_sigma_deg = f["direction_sigma_deg"].get<double>();
      }
      jt.reason = e.value("reason", "");
      jt.needs_check = e.value("needs_check", false);
      jt.axis_cue = e.value("axis_cue", "");
      if (e.contains("cue_agreement_deg")) jt.cue_agreement_deg = e["cue_agreement_deg"].get<double>();
      m.joints.push_back(jt);
    }
    if (j.contains("isolated")) m.isolated = j["isolated"].get<std::vector<std::string>>();
    if (j.contains("merged"))
      for (const auto& e : j["merged"]) m.merged.push_back({e.value("part", ""), e.value("into", ""), e.value("reason", "")});
    if (j.contains("rigid"))
      for (const auto& e : j["rigid"])
        m.rigid.push_back({e.value("parts", std::vector<std::string>{}), e.value("reason", ""), e.value("kind", "")});
    auto read_pr = [&](const char* field, const char* key, std::vector<Model::PartsReason>& out) {
      if (!j.contains(field)) return;
      for (const auto& e : j[field]) out.push_back({e.value(key, std::vector<std::string>{}), e.value("reason", "")});
    };
    read_pr("stops", "parts", m.stops);
    read_pr("loops", "links", m.loops);
    read_pr("unresolved", "parts", m.unresolved);
    return m;
  } catch (const std::exception& e) {
    throw InputError(origin + ": not a valid kinex model: " + e.what());
  }
}

}  // namespace kx
