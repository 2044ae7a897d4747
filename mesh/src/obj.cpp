// OBJ: vertices, faces (fan-triangulated polygons, negative indices) and objects, parsed here so every
// malformation gets a precise message and the parser can be fuzzed.
#include "parse.h"

#include "kx/core/assembly.h"
#include "text.h"

#include <algorithm>
#include <map>
#include <unordered_map>
#include <cstdlib>
#include <cmath>
#include <cctype>
#include <charconv>
#include <cstdint>
#include <string>
#include <vector>

namespace kx::detail {

std::vector<ObjObject> parse_obj(std::string_view b, const std::string& origin) {
  if (b.empty()) throw InputError(origin + ": empty file");
  // First pass: does the file name objects with `o`? Then `g` is a material/smoothing group only.
  bool has_o = false;
  for (std::size_t pos = 0; pos < b.size();) {
    std::size_t e = b.find('\n', pos);
    if (e == std::string_view::npos) e = b.size();
    std::string_view line = b.substr(pos, e - pos);
    std::size_t i = 0;
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (line.size() > i + 1 && line[i] == 'o' && (line[i + 1] == ' ' || line[i + 1] == '\t')) {
      has_o = true;
      break;
    }
    pos = e + 1;
  }
  std::vector<double> verts;
  std::vector<ObjObject> objects(1);
  std::map<std::string, std::size_t> by_name;
  // Where each file vertex sits in an object: the object that used it last holds it in owner/local; the
  // others keep theirs in a map of their own, so memory follows the faces, not objects times vertices.
  std::vector<std::int32_t> owner, local;
  std::vector<std::unordered_map<std::int32_t, std::int32_t>> others(1);
  std::size_t cur = 0, line_no = 0;
  auto fail = [&](const std::string& what) -> void { throw InputError(origin + ":" + std::to_string(line_no) + ": " + what); };
  auto parse_num = [&](std::string_view t) {
    std::string tmp(t);
    char* end = nullptr;
    const double v = std::strtod(tmp.c_str(), &end);
    if (tmp.empty() || end != tmp.c_str() + tmp.size()) fail(Tokens::quoted(t) + " is not a number");
    return v;
  };
  std::vector<std::string_view> tok;
  for (std::size_t pos = 0; pos < b.size();) {
    std::size_t e = b.find('\n', pos);
    if (e == std::string_view::npos) e = b.size();
    std::string_view line = b.substr(pos, e - pos);
    pos = e + 1;
    ++line_no;
    if (const auto c = line.find('#'); c != std::string_view::npos) line = line.substr(0, c);
    tok.clear();
    for (std::size_t i = 0; i < line.size();) {
      while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
      const std::size_t s = i;
      while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
      if (i > s) tok.push_back(line.substr(s, i - s));
    }
    if (tok.empty()) continue;
    if (tok[0] == "v") {
      if (tok.size() < 4) fail("vertex needs three coordinates");
      for (int k = 1; k <= 3; ++k) verts.push_back(parse_num(tok[static_cast<std::size_t>(k)]));
    } else if (tok[0] == "f") {
      if (tok.size() < 4) fail("face needs at least three vertices");
      const long nv = static_cast<long>(verts.size() / 3);
      std::vector<std::int32_t> idx;
      for (std::size_t k = 1; k < tok.size(); ++k) {
        std::string_view t = tok[k].substr(0, tok[k].find('/'));
        long v = 0;
        auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
        if (ec != std::errc() || p != t.data() + t.size()) fail(Tokens::quoted(tok[k]) + " is not a vertex index");
        if (v < 0) v = nv + v + 1;  // relative index
        if (v < 1 || v > nv) fail("face refers to vertex " + std::string(t) + ", but only " + std::to_string(nv) + " are defined so far");
        const auto g = static_cast<std::size_t>(v - 1);
        const auto me = static_cast<std::int32_t>(cur);
        if (owner.size() < static_cast<std::size_t>(nv)) {
          owner.resize(static_cast<std::size_t>(nv), -1);
          local.resize(static_cast<std::size_t>(nv), -1);
        }
        if (owner[g] != me) {
          auto& mine = others[cur];
          std::int32_t li;
          if (auto it = mine.find(static_cast<std::int32_t>(g)); it != mine.end()) {
            li = it->second;
            mine.erase(it);
          } else {
            li = static_cast<std::int32_t>(objects[cur].soup.V.size() / 3);
            for (int c = 0; c < 3; ++c) objects[cur].soup.V.push_back(verts[g * 3 + static_cast<std::size_t>(c)]);
          }
          if (owner[g] >= 0) others[static_cast<std::size_t>(owner[g])].emplace(static_cast<std::int32_t>(g), local[g]);
          owner[g] = me;
          local[g] = li;
        }
        idx.push_back(local[g]);
      }
      for (std::size_t k = 2; k < idx.size(); ++k) {
        objects[cur].soup.F.push_back(idx[0]);
        objects[cur].soup.F.push_back(idx[k - 1]);
        objects[cur].soup.F.push_back(idx[k]);
      }
    } else if ((tok[0] == "o" && has_o) || (tok[0] == "g" && !has_o)) {
      std::string name;
      for (std::size_t k = 1; k < tok.size(); ++k) {
        if (k > 1) name += ' ';
        name.append(tok[k].data(), tok[k].size());
      }
      if (name.empty()) name = "unnamed";
      auto [it, inserted] = by_name.emplace(name, objects.size());
      if (inserted) {
        objects.push_back({name, {}});
        others.emplace_back();
      }
      cur = it->second;  // a repeated name continues the same object
    }
  }
  std::vector<ObjObject> out;
  for (auto& o : objects)
    if (!o.soup.F.empty()) out.push_back(std::move(o));
  if (out.empty()) throw InputError(origin + ": no faces");
  return out;
}

}  // namespace kx::detail
