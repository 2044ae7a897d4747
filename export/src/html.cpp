#include "kx/export/html.h"

#include "names.h"
#include "palette.h"

#include <Eigen/Geometry>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <numbers>
#include <set>

namespace kx {
namespace exporter {
extern const char* const kThreeJs;
extern const char* const kOrbitControlsJs;
}  // namespace exporter

namespace {

using Vec3 = Eigen::Vector3d;
using json = nlohmann::ordered_json;

std::string base64(const std::string& in) {
  static constexpr char k[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const std::uint32_t v = static_cast<std::uint8_t>(in[i]) << 16 | static_cast<std::uint8_t>(in[i + 1]) << 8 |
                            static_cast<std::uint8_t>(in[i + 2]);
    out += k[v >> 18 & 63], out += k[v >> 12 & 63], out += k[v >> 6 & 63], out += k[v & 63];
  }
  if (i + 1 == in.size()) {
    const std::uint32_t v = static_cast<std::uint8_t>(in[i]) << 16;
    out += k[v >> 18 & 63], out += k[v >> 12 & 63], out += "==";
  } else if (i + 2 == in.size()) {
    const std::uint32_t v = static_cast<std::uint8_t>(in[i]) << 16 | static_cast<std::uint8_t>(in[i + 1]) << 8;
    out += k[v >> 18 & 63], out += k[v >> 12 & 63], out += k[v >> 6 & 63], out += '=';
  }
  return out;
}

json vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }

std::pair<Vec3, Vec3> plane_basis(const Vec3& n) {
  const Vec3 pick = std::abs(n.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 u = (pick - pick.dot(n) * n).normalized();
  return {u, n.cross(u)};
}

json dof(const std::string& name, const char* type, const Vec3& axis, double lo, double hi, bool limited) {
  return json{{"name", name}, {"type", type}, {"axis", vec(axis)}, {"lower", lo}, {"upper", hi}, {"limited", limited}};
}

const char* kind_name(TreeJointKind k) {
  switch (k) {
    case TreeJointKind::Fixed: return "fixed";
    case TreeJointKind::Revolute: return "revolute";
    case TreeJointKind::Prismatic: return "prismatic";
    case TreeJointKind::Cylindrical: return "cylindrical";
    case TreeJointKind::Spherical: return "spherical";
    case TreeJointKind::Planar: return "planar";
  }
  return "fixed";
}

std::string fmt_limits(const std::optional<std::pair<double, double>>& l, double to_unit, const char* unit) {
  if (!l) return "free";
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.4g .. %.4g %s", l->first * to_unit, l->second * to_unit, unit);
  return buf;
}

/// The page's data: links (meshes per part), joints with their degrees of freedom, the joint table.
json page_data(const RobotTree& t, const Model& m) {
  std::set<std::string> unresolved;
  for (const auto& u : m.unresolved) unresolved.insert(u.parts.begin(), u.parts.end());
  // The scene's extent, for axis lengths and planar slides.
  Vec3 lo = Vec3::Constant(INFINITY), hi = -lo;
  for (const TreeLink& l : t.links)
    if (l.F.rows() > 0) {
      lo = lo.cwiseMin(l.V.colwise().minCoeff().transpose() + l.origin);
      hi = hi.cwiseMax(l.V.colwise().maxCoeff().transpose() + l.origin);
    }
  const double diagonal = lo.allFinite() && hi.allFinite() ? (hi - lo).norm() : 1.0;

  json d;
  d["name"] = t.name;
  d["units"] = t.units;
  d["diagonal"] = diagonal;
  d["centre"] = lo.allFinite() ? vec((lo + hi) / 2) : vec(Vec3::Zero());
  d["links"] = json::array();
  for (std::size_t i = 0; i < t.links.size(); ++i) {
    const TreeLink& l = t.links[i];
    json jl{{"name", l.name}, {"parent_joint", l.parent_joint ? json(*l.parent_joint) : json(nullptr)}};
    const auto c = exporter::link_colour(i == 0 ? 0 : i - 1);
    jl["colour"] = json::array({c[0], c[1], c[2]});
    jl["parts"] = json::array();
    Eigen::Index f0 = 0;
    for (std::size_t p = 0; p < l.part_faces.size(); ++p) {
      const Eigen::Index nf = l.part_faces[p];
      std::string raw(static_cast<std::size_t>(nf) * 9 * sizeof(float), '\0');
      char* w = raw.data();
      for (Eigen::Index f = f0; f < f0 + nf; ++f)
        for (int k = 0; k < 3; ++k)
          for (int x = 0; x < 3; ++x) {
            const float v = static_cast<float>(l.V(l.F(f, k), x));
            std::memcpy(w, &v, sizeof v);
            w += sizeof v;
          }
      f0 += nf;
      jl["parts"].push_back({{"name", l.parts[p]}, {"unresolved", unresolved.count(l.parts[p]) > 0}, {"triangles", base64(raw)}});
    }
    d["links"].push_back(jl);
  }
  d["joints"] = json::array();
  for (const TreeJoint& j : t.joints) {
    json jj{{"name", j.name},       {"kind", kind_name(j.kind)},  {"parent", j.parent},
            {"child", j.child},     {"xyz", vec(j.xyz)},           {"axis", vec(j.axis)},
            {"needs_check", j.needs_check}};
    json dofs = json::array();
    const double pi = std::numbers::pi;
    auto turn = [&](const std::string& n, const Vec3& a, const std::optional<std::pair<double, double>>& l) {
      dofs.push_back(l ? dof(n, "turn", a, l->first, l->second, true) : dof(n, "turn", a, -pi, pi, false));
    };
    auto slide = [&](const std::string& n, const Vec3& a, const std::optional<std::pair<double, double>>& l) {
      dofs.push_back(l ? dof(n, "slide", a, l->first, l->second, true) : dof(n, "slide", a, -diagonal, diagonal, false));
    };
    switch (j.kind) {
      case TreeJointKind::Fixed: break;
      case TreeJointKind::Revolute: turn(j.name, j.axis, j.turn); break;
      case TreeJointKind::Prismatic: slide(j.name, j.axis, j.slide); break;
      case TreeJointKind::Cylindrical:
        slide(j.aux_joints[0], j.axis, j.slide);
        turn(j.aux_joints[1], j.axis, j.turn);
        break;
      case TreeJointKind::Spherical:
        turn(j.aux_joints[0], Vec3::UnitX(), std::nullopt);
        turn(j.aux_joints[1], Vec3::UnitY(), std::nullopt);
        turn(j.aux_joints[2], Vec3::UnitZ(), std::nullopt);
        break;
      case TreeJointKind::Planar: {
        const auto [u, v] = plane_basis(j.axis);
        slide(j.aux_joints[0], u, std::nullopt);
        slide(j.aux_joints[1], v, std::nullopt);
        turn(j.aux_joints[2], j.axis, std::nullopt);
        break;
      }
    }
    jj["dofs"] = dofs;
    // The table row: the model's own words where there is a model joint.
    std::string reason;
    if (j.model_joint) reason = m.joints[*j.model_joint].reason;
    const double to_unit = 1 / t.scale;
    std::string limits;
    if (j.kind == TreeJointKind::Revolute) limits = fmt_limits(j.turn, 180 / pi, "deg");
    else if (j.kind == TreeJointKind::Prismatic) limits = fmt_limits(j.slide, to_unit, t.units.c_str());
    else if (j.kind == TreeJointKind::Cylindrical)
      limits = fmt_limits(j.slide, to_unit, t.units.c_str()) + "; turn " + fmt_limits(j.turn, 180 / pi, "deg");
    else if (j.kind != TreeJointKind::Fixed) limits = "free";
    jj["limits"] = limits;
    jj["reason"] = reason;
    d["joints"].push_back(jj);
  }
  d["unresolved"] = json::array();
  for (const auto& u : m.unresolved) d["unresolved"].push_back({{"parts", u.parts}, {"reason", u.reason}});
  return d;
}

/// JSON safe inside a <script> element: every '<' (only ever inside strings) as \u003c.
std::string script_json(const json& d) {
  const std::string s = d.dump(-1, ' ', false, json::error_handler_t::replace);
  std::string out;
  out.reserve(s.size());
  for (const char c : s)
    if (c == '<') out += "\\u003c";
    else out += c;
  return out;
}

constexpr const char* kStyle = R"css(
html, body { margin: 0; height: 100%; font: 13px sans-serif; color: #222; }
body { display: flex; }
#view { flex: 1; position: relative; min-width: 200px; background: #f4f4f4; }
#view canvas { display: block; }
#nowebgl { position: absolute; top: 1em; left: 1em; color: #a00; }
#side { width: 560px; overflow: auto; padding: 8px; border-left: 1px solid #ccc; }
table { border-collapse: collapse; width: 100%; }
td, th { border-bottom: 1px solid #ddd; padding: 2px 4px; text-align: left; vertical-align: top; }
tr.check td { background: #fde0e0; }
.sw { display: inline-block; width: 10px; height: 10px; margin-right: 4px; }
input[type=range] { width: 110px; }
#kinex-errors { color: #a00; white-space: pre-wrap; }
)css";

constexpr const char* kScript = R"js(
(function () {
  'use strict';
  const errors = [];
  const errBox = document.getElementById('kinex-errors');
  function fail(msg) { errors.push(String(msg)); errBox.textContent = errors.join('\n'); }
  window.addEventListener('error', function (e) { fail(e.message || e); });
  const origError = console.error;
  console.error = function () { fail(Array.prototype.join.call(arguments, ' ')); origError.apply(console, arguments); };

  const data = JSON.parse(document.getElementById('kinex-data').textContent);
  const view = document.getElementById('view');
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf4f4f4);
  // kinex's frame (metres, z up by convention) inside three's (y up).
  const world = new THREE.Group();
  world.rotation.x = -Math.PI / 2;
  scene.add(world);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x666666, 0.9));
  const sun = new THREE.DirectionalLight(0xffffff, 0.6);
  sun.position.set(1, 2, 1.5);
  scene.add(sun);

  function decode(b64) {
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
    return new Float32Array(bytes.buffer);
  }

  // node[i]: the link's frame in its parent's moving frame (at the joint); move[i]: the joint's motion.
  const node = [], move = [];
  let meshes = 0, unresolvedMeshes = 0;
  data.links.forEach(function (l, i) {
    node[i] = new THREE.Group();
    move[i] = new THREE.Group();
    move[i].matrixAutoUpdate = false;
    node[i].add(move[i]);
    node[i].name = l.name;
    l.parts.forEach(function (p) {
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(decode(p.triangles), 3));
      g.computeVertexNormals();
      const colour = p.unresolved ? new THREE.Color(1, 0, 1) : new THREE.Color(l.colour[0], l.colour[1], l.colour[2]);
      const mat = new THREE.MeshLambertMaterial({ color: colour, side: THREE.DoubleSide });
      const mesh = new THREE.Mesh(g, mat);
      mesh.name = p.name;
      move[i].add(mesh);
      ++meshes;
      if (p.unresolved) ++unresolvedMeshes;
    });
  });
  world.add(node[0]);
  const axisLength = 0.25 * data.diagonal;
  data.joints.forEach(function (j) {
    node[j.child].position.set(j.xyz[0], j.xyz[1], j.xyz[2]);
    move[j.parent].add(node[j.child]);
    if (j.kind === 'fixed') return;
    const colour = j.needs_check ? 0xd00000 : 0x202020;
    j.dofs.forEach(function (d) {
      const dir = new THREE.Vector3(d.axis[0], d.axis[1], d.axis[2]);
      const arrow = new THREE.ArrowHelper(dir, new THREE.Vector3(0, 0, 0), axisLength, colour, 0.15 * axisLength, 0.06 * axisLength);
      node[j.child].add(arrow);  // fixed to the parent: the axis stays put while the child moves
    });
  });

  // Degrees of freedom and their sliders.
  const dofs = [];
  data.joints.forEach(function (j) { j.dofs.forEach(function (d) { dofs.push({ joint: j, dof: d, value: 0 }); }); });
  function applyJoint(j) {
    const m = new THREE.Matrix4(), step = new THREE.Matrix4();
    dofs.forEach(function (x) {
      if (x.joint !== j) return;
      const a = new THREE.Vector3(x.dof.axis[0], x.dof.axis[1], x.dof.axis[2]);
      if (x.dof.type === 'turn') step.makeRotationAxis(a, x.value);
      else step.makeTranslation(a.x * x.value, a.y * x.value, a.z * x.value);
      m.multiply(step);
    });
    move[j.child].matrix.copy(m);
    move[j.child].matrixWorldNeedsUpdate = true;
  }
  const tbody = document.getElementById('joints');
  const inputs = [];
  data.joints.forEach(function (j) {
    if (j.kind === 'fixed') return;
    const tr = document.createElement('tr');
    if (j.needs_check) tr.className = 'check';
    const c = data.links[j.child].colour;
    const sw = '<span class="sw" style="background: rgb(' + c.map(function (v) { return Math.round(v * 255); }).join(',') + ')"></span>';
    const cells = [j.name, j.kind, data.links[j.parent].name + ' \u2192 ' + data.links[j.child].name, j.limits];
    cells.forEach(function (text, k) {
      const td = document.createElement('td');
      if (k === 2) td.innerHTML = sw;
      td.appendChild(document.createTextNode(text));
      tr.appendChild(td);
    });
    const td = document.createElement('td');
    dofs.forEach(function (x, index) {
      if (x.joint !== j) return;
      const input = document.createElement('input');
      input.type = 'range';
      input.min = x.dof.lower;
      input.max = x.dof.upper;
      input.step = 'any';
      input.value = 0;
      input.title = x.dof.name + ' (' + x.dof.type + (x.dof.type === 'turn' ? ', rad)' : ', m)');
      input.dataset.dof = index;
      input.addEventListener('input', function () { x.value = parseFloat(input.value); applyJoint(j); render(); });
      inputs[index] = input;
      td.appendChild(input);
      td.appendChild(document.createElement('br'));
    });
    tr.appendChild(td);
    const why = document.createElement('td');
    why.textContent = (j.needs_check ? 'needs check. ' : '') + j.reason;
    tr.appendChild(why);
    tbody.appendChild(tr);
  });
  data.unresolved.forEach(function (u) {
    const li = document.createElement('li');
    li.textContent = u.parts.join(', ') + ': ' + u.reason;
    document.getElementById('unresolved').appendChild(li);
  });

  // Drawing: WebGL where the browser has it; the scene graph and the sliders work without it.
  let renderer = null, camera = null, controls = null;
  const probe = document.createElement('canvas');
  const gl = probe.getContext('webgl') || probe.getContext('experimental-webgl');
  if (gl) {
    renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    view.appendChild(renderer.domElement);
    camera = new THREE.PerspectiveCamera(40, 1, data.diagonal / 1000, data.diagonal * 100);
    const c = new THREE.Vector3(data.centre[0], data.centre[1], data.centre[2]).applyMatrix4(world.matrix.compose(world.position, world.quaternion, world.scale));
    camera.position.set(c.x + data.diagonal * 1.1, c.y + data.diagonal * 0.8, c.z + data.diagonal * 1.3);
    camera.lookAt(c);
    controls = new THREE.OrbitControls(camera, renderer.domElement);
    controls.target.copy(c);
    controls.addEventListener('change', render);
    window.addEventListener('resize', resize);
    resize();
  } else {
    document.getElementById('nowebgl').textContent = 'This browser offers no WebGL: the view cannot be drawn (the joint table and sliders still work).';
  }
  function resize() {
    if (!renderer) return;
    const w = Math.max(view.clientWidth, 200), h = Math.max(view.clientHeight, 200);
    renderer.setSize(w, h);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    render();
  }
  function render() { if (renderer) renderer.render(scene, camera); }
  if (controls) controls.update();
  render();

  // The child's transform in kinex's frame, column-major.
  function pose(link) {
    scene.updateMatrixWorld(true);
    const inv = new THREE.Matrix4().getInverse(world.matrixWorld);
    return Array.from(new THREE.Matrix4().multiplyMatrices(inv, node[link].children[0].matrixWorld).elements);
  }
  if (location.hash === '#selftest') {
    const out = [];
    dofs.forEach(function (x, index) {
      const rest = pose(x.joint.child);
      const input = inputs[index];
      const value = x.dof.lower + 0.7 * (x.dof.upper - x.dof.lower);
      input.value = value;
      input.dispatchEvent(new Event('input'));
      out.push({ dof: x.dof.name, joint: x.joint.name, link: data.links[x.joint.child].name, type: x.dof.type,
                 axis: x.dof.axis, value: parseFloat(input.value), rest: rest, moved: pose(x.joint.child) });
      input.value = 0;
      input.dispatchEvent(new Event('input'));
    });
    document.getElementById('kinex-selftest').textContent = JSON.stringify(out);
  }
  document.body.dataset.meshes = meshes;
  document.body.dataset.unresolvedMeshes = unresolvedMeshes;
  document.body.dataset.checkRows = tbody.querySelectorAll('tr.check').length;
  document.body.dataset.sliders = inputs.filter(function (x) { return x; }).length;
  document.body.dataset.webgl = renderer ? 'yes' : 'no';
  document.body.dataset.kinex = 'ready';
})();
)js";

}  // namespace

ExportResult write_html(const RobotTree& t, const Model& m, const std::string& path) {
  ExportResult r;
  const json d = page_data(t, m);
  r.files = write_model_files(t, path, false, [&](const std::string&) {
    std::string o;
    o += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>";
    o += xml_attr(t.name);
    o += " - kinex</title>\n<!-- Written by kinex from a kinex-model/1 model; three.js r111 (MIT licence) inlined. -->\n<style>";
    o += kStyle;
    o += "</style>\n</head>\n<body>\n<div id=\"view\"><div id=\"nowebgl\"></div></div>\n<div id=\"side\">\n<h3>";
    o += xml_attr(t.name);
    o += "</h3>\n<p>Lengths in the table in ";
    o += xml_attr(t.units);
    o += "; the view in metres. Drag to turn the view, scroll to zoom. Red rows and axes: joints to check; magenta parts: "
         "contacts kinex could not classify.</p>\n<table>\n<thead><tr><th>joint</th><th>type</th><th>parent \u2192 child</th>"
         "<th>limits</th><th>move</th><th>reason</th></tr></thead>\n<tbody id=\"joints\"></tbody>\n</table>\n"
         "<ul id=\"unresolved\"></ul>\n<pre id=\"kinex-errors\"></pre>\n<pre id=\"kinex-selftest\" hidden></pre>\n</div>\n"
         "<script id=\"kinex-data\" type=\"application/json\">";
    o += script_json(d);
    o += "</script>\n<script>";
    o += exporter::kThreeJs;
    o += "</script>\n<script>";
    o += exporter::kOrbitControlsJs;
    o += "</script>\n<script>";
    o += kScript;
    o += "</script>\n</body>\n</html>\n";
    return o;
  });
  return r;
}

}  // namespace kx
