// Extraction: the run, links and the readings between them, pins, links held by a face, the model.
#include "extractor.h"

#ifdef __GLIBC__
#include <malloc.h>
#endif

namespace kx::fit::detail {

ExtractResult Extractor::run() {
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); };
  ExtractResult out;
  out.backend = g_.backend_name();
  auto t0 = Clock::now();
  for (auto& c : g_.contacts(tol_)) contacts_[{c.a, c.b}] = std::move(c);
  out.phases.push_back({"contacts", since(t0)});
  t0 = Clock::now();
  // How far each part's tessellation strays from its curved surfaces: what a trial motion may change
  // in penetration without any surface moving into another (MODEL.md: a collision is a patch, not a
  // vertex of a coarse tessellation).
  // A patch keeps no samples once its sagitta is known (contact_patches makes them again). Sides are not
  // read at once: on the 2 M scene two threads' patches raised the peak by 20 to 30 MB, over 200 bytes a
  // triangle.
  for (const auto& [k, c] : contacts_) {
    std::array<double, 2> sag{0.0, 0.0};
    std::array<std::vector<Patch>, 2> sides{patches(c.a, c.elems_a, &sag[0]), patches(c.b, c.elems_b, &sag[1])};
    for (int side = 0; side < 2; ++side) {
      double& e = sagitta_[side ? k.second : k.first];
      e = std::max(e, sag[static_cast<std::size_t>(side)]);
    }
    patch_cache_.emplace(k, std::move(sides));
  }
  Model& m = out.model;
  m.units = g_.units();
  m.source = g_.source();
  m.tolerance = tol_;
  for (const PartInfo& p : info_) m.parts.push_back({p.name, p.source, p.triangles, p.points});

  // Base parts are one rigid group.
  for (const auto& b : opt_.base) {
    auto it = by_name_.find(b);
    if (it == by_name_.end()) throw InputError("--base: no part named '" + b + "' in " + g_.source());
    base_.insert(it->second);
  }
  for (int b : base_) {
    note_rigid(uf_.find(b), uf_.find(*base_.begin()), "", "both named as --base parts");
    uf_.unite(b, *base_.begin());
  }

  if (!opt_.keep_fasteners) fasten_stacks();
  // Merge fixed pairs and pins until nothing changes.
  auto settle = [&] {
    for (int round = 0; round < 64; ++round) {
      bool changed = false;
      for (auto& [key, r] : readings())
        if (r.type == Outcome::Fixed && uf_.find(key.first) != uf_.find(key.second)) {
          note_rigid(uf_.find(key.first), uf_.find(key.second), r.rigid_kind, r.reason);
          changed |= uf_.unite(key.first, key.second);
        }
      if (changed) continue;
      if (merge_pins(m)) continue;
      if (fasten_floating(m)) continue;
      if (merge_spinners(m)) continue;
      break;
    }
  };
  settle();
  const bool meshes = !info_.empty() && info_.front().triangles >= 0;
  if (meshes) enclose_isolated(m);
  const std::vector<std::string> warnings_before = out.warnings;
  build_model(m, out.warnings);
  const double reading = since(t0);
  out.phases.push_back({"patches and fits", std::max(0.0, reading - trial_seconds_)});
  out.phases.push_back({"trial motions", trial_seconds_});
  // Limits are swept on meshes; a point cloud's penetration query has no conservative advancement yet,
  // which would make its sweeps many times slower than the rest of its extraction.
  if (opt_.limits && meshes) {
    t0 = Clock::now();
    // The sweeps read no patches, and their penetration baselines are the largest allocation that follows:
    // the contacts' patches are let go here (a pair read again after a merge below reads them again).
    patch_cache_.clear();
#ifdef __GLIBC__
    // What the phases before let go goes back to the system before the sweeps' baselines are built (the
    // 2 M scene's peak 6 MB lower).
    malloc_trim(0);
#endif
    sweep_limits(m);
    // A joint the sweeps find turning only a few degrees is play or a held part: the model again
    // without it (sweeps whose parts and obstacles did not change are not swept again).
    for (int round = 0; round < 8 && merge_play(m); ++round) {
      Model again;
      again.units = m.units;
      again.source = m.source;
      again.tolerance = m.tolerance;
      again.parts = m.parts;
      again.merged = m.merged;
      m = std::move(again);
      out.warnings = warnings_before;
      sweeps_.clear();
      sweep_log_.clear();
      settle();
      build_model(m, out.warnings);
      sweep_limits(m);
    }
    out.phases.push_back({"limits", since(t0)});
    out.sweeps = std::move(sweep_log_);
  }
  for (const auto& [sig, r] : cache_) {
    ExtractResult::Reading e;
    for (int p : r.parts_a) e.parts_a.push_back(info_[static_cast<std::size_t>(p)].name);
    for (int p : r.parts_b) e.parts_b.push_back(info_[static_cast<std::size_t>(p)].name);
    e.area = r.area;
    e.surface = r.surface;
    e.outcome = to_string(r.type);
    e.reason = r.reason;
    e.rigid_kind = r.rigid_kind;
    e.cues = r.cues;
    e.trials = r.trials;
    out.readings.push_back(std::move(e));
  }
  return out;
}

void Extractor::note_rigid(int la, int lb, const std::string& kind, const std::string& reason) {
  for (const auto& [k, c] : contacts_) {
    const int x = uf_.find(k.first), y = uf_.find(k.second);
    if ((x == la && y == lb) || (x == lb && y == la)) rigid_.emplace(k, std::make_pair(kind, reason));
  }
}

std::vector<int> Extractor::parts_of(int link) {
  std::vector<int> ps;
  for (int i = 0; i < static_cast<int>(info_.size()); ++i)
    if (uf_.find(i) == link) ps.push_back(i);
  return ps;
}

double Extractor::link_volume(int link) {
  double v = 0;
  for (int p : parts_of(link)) v += volume_[static_cast<std::size_t>(p)];
  return v;
}

std::string Extractor::link_name(int link) {
  // The largest part names the link (ties by name).
  int best = -1;
  for (int p : parts_of(link))
    if (best < 0 || volume_[static_cast<std::size_t>(p)] > volume_[static_cast<std::size_t>(best)] ||
        (volume_[static_cast<std::size_t>(p)] == volume_[static_cast<std::size_t>(best)] && info_[static_cast<std::size_t>(p)].name < info_[static_cast<std::size_t>(best)].name))
      best = p;
  return info_[static_cast<std::size_t>(best)].name;
}

std::map<std::pair<int, int>, PairReading>& Extractor::readings() {
  current_.clear();
  std::map<std::pair<int, int>, std::vector<const Contact*>> by_links;
  for (const auto& [k, c] : contacts_) {
    int la = uf_.find(k.first), lb = uf_.find(k.second);
    if (la == lb) continue;
    if (la > lb) std::swap(la, lb);
    by_links[{la, lb}].push_back(&c);
  }
  for (const auto& [key, cs] : by_links) {
    const std::string sig = signature(key.first, key.second);
    auto it = cache_.find(sig);
    if (it == cache_.end()) {
      it = cache_.emplace(sig, read_pair(key.first, key.second, cs)).first;
      release_patch_samples();
      // Only the sweeps of a joint that slides ask where its contact ends.
      if (is_joint(it->second.type) && it->second.type != Outcome::Revolute) it->second.contact = contact_points(key.first, cs);
    }
    current_[key] = it->second;
  }
  return current_;
}

std::string Extractor::signature(int la, int lb) {
  std::ostringstream s;
  for (int p : parts_of(la)) s << p << ',';
  s << '|';
  for (int p : parts_of(lb)) s << p << ',';
  return s.str();
}

bool Extractor::merge_pins(Model& m) {
  auto& rs = readings();
  std::map<int, std::vector<std::pair<int, const PairReading*>>> by_link;
  for (const auto& [k, r] : rs) {
    by_link[k.first].push_back({k.second, &r});
    by_link[k.second].push_back({k.first, &r});
  }
  for (const auto& [link, nb] : by_link) {
    if (nb.size() < 2 || base_.count(link)) continue;
    // One part, with the screws that hold things to it (a servo horn with its screw).
    int own = 0, body = -1;
    for (int p : parts_of(link))
      if (!fastener_parts_.count(p)) ++own, body = p;
    if (own != 1) continue;
    bool coaxial = true;
    const PairReading* first = nb.front().second;
    for (const auto& [other, r] : nb) {
      // A shaft's cylinder or a flat ring (a horn between its servo and the next link, a thrust washer).
      coaxial &= (r->kind == PairReading::Axis || r->kind == PairReading::Ring) && is_joint(r->type);
      if (!coaxial) break;
      coaxial &= on_one_line(*first, *r, first->radius.value_or(0));
    }
    if (!coaxial) continue;
    // On a flat ring, only a body of revolution about the line is a pin (a horn, a washer): a hinge's leaf
    // touches the other leaf's knuckles on flat rings and its pin in its bore, all about one line.
    bool ring = false;
    for (const auto& [other, r] : nb) ring |= r->kind == PairReading::Ring;
    if (ring && !revolved_about(body, first->point, first->direction).ok) continue;
    // Into the link it fits tightest (smallest surface gap: negative where the pin interferes), else the
    // larger (nearer the root). Gaps within half the smallest's size of it (plus 2 % of the tolerance)
    // are a tie.
    double min_gap = nb.front().second->gap;
    for (const auto& e : nb) min_gap = std::min(min_gap, e.second->gap);
    const auto tight = [&](const PairReading* r) { return r->gap <= min_gap + 0.5 * std::abs(min_gap) + 0.02 * tol_; };
    const std::pair<int, const PairReading*>* best = nullptr;
    for (const auto& e : nb)
      if (tight(e.second) && (!best || larger_link(e.first, best->first)))
        best = &e;
    const std::string pin = info_[static_cast<std::size_t>(link)].name;
    const std::string into = link_name(best->first);
    std::ostringstream why;
    why << "all its contacts are coaxial and reach " << nb.size() << " links; it fits " << into << " tightest (median surface gap "
        << best->second->gap << ")";
    m.merged.push_back({pin, into, why.str()});
    note_rigid(link, uf_.find(best->first), "pin", "a pin: " + why.str());
    for (const auto& e : nb)
      if (e.first != best->first && tight(e.second)) clamp_links_.insert(e.first);
    uf_.unite(link, best->first);
    return true;
  }
  return false;
}

std::map<int, int> Extractor::roots_by_group(std::map<std::pair<int, int>, PairReading>& rs, UnionFind& groups) {
  std::map<int, int> root;
  for (int l = 0; l < static_cast<int>(info_.size()); ++l) {
    if (uf_.find(l) != l) continue;
    const int g = groups.find(l);
    auto it = root.find(g);
    if (it == root.end()) {
      root[g] = l;
      continue;
    }
    const int cur = it->second;
    if (base_.count(cur)) continue;
    const double v = link_volume(l), vc = link_volume(cur);
    if (base_.count(l) || v > vc || (v == vc && link_name(l) < link_name(cur))) it->second = l;
  }
  (void)rs;
  return root;
}

bool Extractor::fasten_floating(Model& m) {
  auto& rs = readings();
  UnionFind groups(info_.size());
  for (const auto& [k, r] : rs) groups.unite(k.first, k.second);
  const auto roots = roots_by_group(rs, groups);
  std::set<int> reached;
  std::vector<int> queue;
  for (const auto& [g, r] : roots) reached.insert(r), queue.push_back(r);
  for (std::size_t qi = 0; qi < queue.size(); ++qi)
    for (const auto& [k, r] : rs) {
      if (!is_joint(r.type) || (k.first != queue[qi] && k.second != queue[qi])) continue;
      const int other = k.first == queue[qi] ? k.second : k.first;
      if (reached.insert(other).second) queue.push_back(other);
    }
  const PairReading* best = nullptr;
  std::pair<int, int> best_key;
  for (const auto& [k, r] : rs) {
    if (r.type != Outcome::Stop || reached.count(k.first) == reached.count(k.second)) continue;
    if (!best || r.area > best->area) best = &r, best_key = k;
  }
  if (!best) return false;
  const int floating = reached.count(best_key.first) ? best_key.second : best_key.first;
  const int onto = floating == best_key.first ? best_key.second : best_key.first;
  std::ostringstream why;
  why << "no joint reaches it; it lies on " << link_name(onto) << " with one flat face (area " << best->area
      << ") that defines no axis: read as fastened there";
  m.merged.push_back({link_name(floating), link_name(onto), why.str()});
  note_rigid(uf_.find(floating), uf_.find(onto), "fastened_face", why.str());
  uf_.unite(floating, onto);
  return true;
}

bool Extractor::merge_spinners(Model& m) {
  auto& rs = readings();
  std::map<int, std::vector<std::pair<int, const PairReading*>>> joints;
  for (const auto& [k, r] : rs)
    if (is_joint(r.type)) {
      joints[k.first].push_back({k.second, &r});
      joints[k.second].push_back({k.first, &r});
    }
  for (const auto& [link, js] : joints) {
    if (js.size() != 2 || base_.count(link) || js[0].first == js[1].first) continue;
    const PairReading& a = *js[0].second;
    const PairReading& b = *js[1].second;
    if (a.type != Outcome::Revolute || b.type != Outcome::Revolute) continue;
    if (!on_one_line(a, b, std::max(a.radius.value_or(0), b.radius.value_or(0)))) continue;
    // Held by the larger contact; equal areas go to the larger link, then by name.
    const bool first = a.area > b.area || (a.area == b.area && larger_link(js[0].first, js[1].first));
    const int onto = first ? js[0].first : js[1].first, other = first ? js[1].first : js[0].first;
    const PairReading& held = first ? a : b;
    const PairReading& free = first ? b : a;
    std::ostringstream why;
    why << "its only joints, to " << link_name(onto) << " and to " << link_name(other)
        << ", turn about one line, so it adds no motion of its own: held by the larger contact (area " << held.area << " against "
        << free.area << "), read as fastened there";
    m.merged.push_back({link_name(link), link_name(onto), why.str()});
    note_rigid(link, uf_.find(onto), "fastened_face", why.str());
    uf_.unite(link, onto);
    return true;
  }
  return false;
}

void Extractor::build_model(Model& m, std::vector<std::string>& warnings) {
  auto& rs = readings();
  std::vector<int> links;
  for (int i = 0; i < static_cast<int>(info_.size()); ++i)
    if (uf_.find(i) == i) links.push_back(i);
  std::map<int, std::string> names;
  for (int l : links) names[l] = link_name(l);
  std::set<int> touched;
  for (const auto& [k, c] : contacts_) touched.insert(k.first), touched.insert(k.second);
  // Not touching, or sunk into another part with no contact that faces: say which, and guess nothing.
  std::set<int> sunk_pair;
  for (int i = 0; i < static_cast<int>(info_.size()); ++i) {
    if (touched.count(i)) continue;
    int into = -1;
    double share = 0;
    for (int j = 0; j < static_cast<int>(info_.size()); ++j)
      if (j != i) {
        const double s = g_.inside_share(i, j, kPressDepthTolerances * tol_);
        if (s > share) share = s, into = j;
      }
    if (into < 0 || share < 0.2) continue;
    std::ostringstream why;
    why << "lies inside " << info_[static_cast<std::size_t>(into)].name << " (" << static_cast<int>(std::lround(100 * share))
        << " % of its surface deeper than " << kPressDepthTolerances << " tolerances) with no contact that faces: not read; check its pose";
    m.unresolved.push_back({{info_[static_cast<std::size_t>(i)].name, info_[static_cast<std::size_t>(into)].name}, why.str()});
    warnings.push_back("part " + info_[static_cast<std::size_t>(i)].name + " " + why.str());
    sunk_pair.insert(i);
    sunk_pair.insert(into);
  }
  for (int i = 0; i < static_cast<int>(info_.size()); ++i)
    if (!touched.count(i) && !sunk_pair.count(i)) m.isolated.push_back(info_[static_cast<std::size_t>(i)].name);

  // Groups of touching links, each with its root.
  UnionFind groups(info_.size());
  for (const auto& [k, r] : rs) groups.unite(k.first, k.second);
  std::map<int, std::vector<int>> members;
  for (int l : links) members[groups.find(l)].push_back(l);
  struct Group { int root; double volume; std::vector<int> links; };
  std::vector<Group> gs;
  for (auto& [g, ls] : members) {
    int root = -1;
    for (int l : ls)
      if (base_.count(l)) root = l;
    if (root < 0)
      for (int l : ls) {
        const double v = link_volume(l);
        if (root < 0 || v > link_volume(root) || (v == link_volume(root) && names[l] < names[root])) root = l;
      }
    gs.push_back({root, link_volume(root), ls});
  }
  std::sort(gs.begin(), gs.end(), [&](const Group& x, const Group& y) {
    return x.volume > y.volume || (x.volume == y.volume && names[x.root] < names[y.root]);
  });

  for (const auto& g : gs) {
    m.roots.push_back(names[g.root]);
    // Spanning tree over joints, breadth first from the root.
    std::set<int> seen{g.root};
    auto grow = [&](int top) {
      std::vector<int> queue{top};
      for (std::size_t qi = 0; qi < queue.size(); ++qi) {
        const int here = queue[qi];
        for (const auto& [k, r] : rs) {
          if (k.first != here && k.second != here) continue;
          const int other = k.first == here ? k.second : k.first;
          const bool joint = is_joint(r.type);
          if (!joint) continue;
          if (seen.count(other)) continue;  // a second path to a link: reported as a loop below
          seen.insert(other);
          queue.push_back(other);
          m.joints.push_back(joint_of(here, other, r, k.first == here, names));
          const bool child_is_a = k.first == other;
          sweeps_.push_back({m.joints.size() - 1, other, here, child_is_a ? &r.contact->a : &r.contact->b, child_is_a ? &r.contact->b : &r.contact->a});
        }
      }
    };
    grow(g.root);
    // Links that no joint reaches from the root touch the tree only through stops or unreadable contacts.
    // The joints between them are written all the same, each such part of the group from the link of it
    // that touches the tree (the largest where several do), which is reported.
    for (;;) {
      int top = -1;
      for (const auto& [k, r] : rs)
        for (const auto& [in, out] : {std::pair{k.first, k.second}, std::pair{k.second, k.first}})
          if (seen.count(in) && !seen.count(out)) {
            const double v = link_volume(out);
            if (top < 0 || v > link_volume(top) || (v == link_volume(top) && names[out] < names[top])) top = out;
          }
      if (top < 0) break;
      m.unresolved.push_back({{names[top]}, "no joint reaches this link from its root; it touches its group only through stops or unreadable contacts"});
      warnings.push_back("link " + names[top] + " is not joined to its root " + names[g.root]);
      seen.insert(top);
      grow(top);
    }
    // Joint edges not in the tree close loops.
    for (const auto& [k, r] : rs) {
      if (!seen.count(k.first) || !seen.count(k.second)) continue;
      const bool joint = is_joint(r.type);
      if (!joint) continue;
      const std::string pa = names[k.first], pb = names[k.second];
      bool in_tree = false;
      for (const auto& j : m.joints) in_tree |= (j.parent == pa && j.child == pb) || (j.parent == pb && j.child == pa);
      if (!in_tree) m.loops.push_back({{pa, pb}, "a " + std::string(to_string(r.type)) + " contact between links already joined through others: closed loop"});
    }
  }
  for (int l : links) {
    ModelLink ml{names[l], {}};
    for (int p : parts_of(l)) ml.parts.push_back(info_[static_cast<std::size_t>(p)].name);
    m.links.push_back(ml);
  }
  // Every touching pair of parts in one link, with why.
  for (const auto& [k, c] : contacts_) {
    if (uf_.find(k.first) != uf_.find(k.second)) continue;
    Model::Rigid e;
    e.parts = {info_[static_cast<std::size_t>(k.first)].name, info_[static_cast<std::size_t>(k.second)].name};
    const auto it = rigid_.find(k);
    if (it != rigid_.end()) {
      e.kind = it->second.first;
      e.reason = it->second.second;
    } else {
      e.reason = "in one link through their other contacts";
    }
    m.rigid.push_back(std::move(e));
  }
  for (const auto& [k, r] : rs) {
    const std::vector<std::string> parts{info_[static_cast<std::size_t>(r.part_a)].name, info_[static_cast<std::size_t>(r.part_b)].name};
    if (r.type == Outcome::Stop) m.stops.push_back({parts, r.reason});
    if (r.type == Outcome::Unresolved) {
      m.unresolved.push_back({parts, r.reason});
      warnings.push_back("contact " + parts[0] + " / " + parts[1] + ": " + r.reason);
    }
  }
}

ModelJoint Extractor::joint_of(int parent, int child, const PairReading& r, bool parent_is_a, std::map<int, std::string>& names) {
  ModelJoint j;
  j.parent = names[parent];
  j.child = names[child];
  j.name = j.parent + "__" + j.child;
  j.type = joint_type(r.type);
  j.point = r.point;
  j.direction = r.direction;
  // Trial motions moved link a; seen from the child moving, the signs flip when the child is b.
  const bool sp = parent_is_a ? r.slide_neg : r.slide_pos, sn = parent_is_a ? r.slide_pos : r.slide_neg;
  const bool tp = parent_is_a ? r.turn_neg : r.turn_pos, tn = parent_is_a ? r.turn_pos : r.turn_neg;
  auto one_way = [](bool pos_blocked, bool neg_blocked) -> std::optional<Limits> {
    if (pos_blocked == neg_blocked) return std::nullopt;
    Limits l;
    if (pos_blocked) l.upper = 0.0;
    else l.lower = 0.0;
    return l;
  };
  if (r.type == Outcome::Revolute) j.limits = one_way(tp, tn);
  if (r.type == Outcome::Prismatic) j.limits = one_way(sp, sn);
  if (r.type == Outcome::Cylindrical) {
    j.limits = one_way(sp, sn);
    j.turn_limits = one_way(tp, tn);
  }
  const int pc = parent_is_a ? r.part_a : r.part_b, cc = parent_is_a ? r.part_b : r.part_a;
  j.contact_parts = {info_[static_cast<std::size_t>(pc)].name, info_[static_cast<std::size_t>(cc)].name};
  j.contact_triangles = parent_is_a ? std::array<long, 2>{r.tris_a, r.tris_b} : std::array<long, 2>{r.tris_b, r.tris_a};
  j.contact_points = info_[static_cast<std::size_t>(pc)].points >= 0;
  j.contact_area = r.area;
  j.surface = r.surface;
  j.radius = r.radius;
  j.rms = r.rms;
  j.direction_sigma_deg = r.sigma_deg;
  j.reason = r.reason;
  j.axis_cue = r.cue;
  j.cue_agreement_deg = r.cue_agreement_deg;
  if (r.needs_check) {
    j.needs_check = true;
    j.reason += " (read from one ring alone)";
  }
  if (clamp_links_.count(parent) || clamp_links_.count(child)) {
    j.needs_check = true;
    j.reason += "; read through a merged pin that fits this link as tightly as its own (a clamp or press fit?)";
  }
  return j;
}

}  // namespace kx::fit::detail

namespace kx::fit {

ExtractResult extract(Geometry& g, const ExtractOptions& opt) {
  if (opt.step_tolerances <= 1) throw UsageError("trial-motion step must exceed the tolerance");
  return detail::Extractor(g, opt).run();
}

}  // namespace kx::fit
