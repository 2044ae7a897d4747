#include "parse.h"

#include "kx/mesh/mesh.h"
#include "weld.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <sstream>

namespace kx::detail {
namespace {

// Largest triangle count taken from a binary STL header before checking it against the file size.
constexpr std::uint64_t kStlRecord = 50;

bool starts_with_solid(std::string_view b) {
  std::size_t i = 0;
  while (i < b.size() && (b[i] == ' ' || b[i] == '\t' || b[i] == '\r' || b[i] == '\n')) ++i;
  return b.substr(i, 5) == "solid";
}

// A cursor over text that tracks line numbers for messages.
class Tokens {
 public:
  Tokens(std::string_view s, const std::string& origin) : s_(s), origin_(origin) {}
  bool next(std::string_view& tok) {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) {
      if (s_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= s_.size()) return false;
    const std::size_t start = pos_;
    while (pos_ < s_.size() && !std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
    tok = s_.substr(start, pos_ - start);
    return true;
  }
  void skip_line() {
    while (pos_ < s_.size() && s_[pos_] != '\n') ++pos_;
  }
  [[noreturn]] void fail(const std::string& what) const {
    throw InputError(origin_ + ":" + std::to_string(line_) + ": " + what);
  }
  void expect(std::string_view word) {
    std::string_view t;
    if (!next(t)) fail("file ends where '" + std::string(word) + "' was expected (truncated?)");
    if (t != word) fail("expected '" + std::string(word) + "', found '" + printable(t) + "'");
  }
  double number() {
    std::string_view t;
    if (!next(t)) fail("file ends where a number was expected (truncated?)");
    return to_double(t);
  }
  double to_double(std::string_view t) const {
    // strtod accepts nan/inf, which the part check then reports with the vertex that has them.
    std::string tmp(t);
    char* end = nullptr;
    const double v = std::strtod(tmp.c_str(), &end);
    if (end != tmp.c_str() + tmp.size() || tmp.empty()) fail(quoted(t) + " is not a number");
    return v;
  }
  /// t in quotes, unprintable bytes as '?', cut at 40 characters.
  static std::string quoted(std::string_view t) {
    std::string q(1, '\'');
    q += printable(t);
    q += '\'';
    return q;
  }
  static std::string printable(std::string_view t) {
    std::string out;
    for (char c : t.substr(0, 40)) out += (std::isprint(static_cast<unsigned char>(c)) ? c : '?');
    if (t.size() > 40) out += "...";
    return out;
  }

 private:
  std::string_view s_;
  const std::string& origin_;
  std::size_t pos_ = 0;
  std::size_t line_ = 1;
};

Soup parse_stl_ascii(std::string_view b, const std::string& origin) {
  Soup s;
  Tokens tk(b, origin);
  std::string_view t;
  tk.expect("solid");
  tk.skip_line();  // the solid's name
  bool ended = false;
  while (tk.next(t)) {
    if (t == "endsolid") {
      ended = true;
      tk.skip_line();
      continue;  // several solids in one file are one part
    }
    if (t == "solid") {
      ended = false;
      tk.skip_line();
      continue;
    }
    if (t != "facet") tk.fail("expected 'facet' or 'endsolid', found '" + Tokens::printable(t) + "'");
    tk.expect("normal");
    for (int k = 0; k < 3; ++k) tk.number();
    tk.expect("outer");
    tk.expect("loop");
    for (int v = 0; v < 3; ++v) {
      tk.expect("vertex");
      for (int k = 0; k < 3; ++k) s.V.push_back(tk.number());
      s.F.push_back(static_cast<std::int32_t>(s.V.size() / 3 - 1));
    }
    tk.expect("endloop");
    tk.expect("endfacet");
    if (s.F.size() / 3 >= static_cast<std::size_t>(INT32_MAX / 3)) tk.fail("too many triangles");
  }
  if (!ended) tk.fail("no 'endsolid': the file is truncated");
  return s;
}

// Binary STL records welded as they come: a soup of 9 doubles per triangle would cost more memory
// than the file itself.
class BinaryStl {
 public:
  explicit BinaryStl(std::uint64_t n) : weld_(static_cast<std::size_t>(n / 2 + 16)) {  // closed meshes: ~n/2 vertices
    s_.F.reserve(static_cast<std::size_t>(n) * 3);
  }
  void add(const char* records, std::size_t count) {
    for (std::size_t i = 0; i < count; ++i, records += kStlRecord) {
      float v[9];
      std::memcpy(v, records + 12, sizeof v);
      for (std::size_t k = 0; k < 3; ++k) s_.F.push_back(weld_.insert(v[3 * k], v[3 * k + 1], v[3 * k + 2]));
    }
  }
  Soup take() {
    s_.V.swap(weld_.points());
    return std::move(s_);
  }

 private:
  PointWelder weld_;
  Soup s_;
};

Soup parse_stl_binary(std::string_view b, std::uint64_t n) {
  BinaryStl st(n);
  st.add(b.data() + 84, static_cast<std::size_t>(n));
  return st.take();
}

}  // namespace

Soup parse_stl(std::string_view b, const std::string& origin) {
  if (b.empty()) throw InputError(origin + ": empty file");
  std::uint64_t n = 0;
  if (b.size() >= 84) {
    std::uint32_t n32;
    std::memcpy(&n32, b.data() + 80, 4);
    n = n32;
    if (84 + kStlRecord * n == b.size()) {
      if (n > static_cast<std::uint64_t>(INT32_MAX / 3)) throw InputError(origin + ": too many triangles (" + std::to_string(n) + ")");
      return parse_stl_binary(b, n);
    }
  }
  if (starts_with_solid(b) && b.find("facet") != std::string_view::npos) return parse_stl_ascii(b, origin);
  if (starts_with_solid(b) && b.size() < 84) return parse_stl_ascii(b, origin);  // e.g. "solid x\nendsolid"
  if (b.size() < 84) throw InputError(origin + ": " + std::to_string(b.size()) + " bytes is too short for an STL file");
  std::ostringstream m;
  const std::uint64_t need = 84 + kStlRecord * n;
  m << origin << ": binary STL header declares " << n << " triangles (" << need << " bytes) but the file has "
    << b.size() << " bytes";
  if (b.size() < need) m << " (truncated)";
  else m << " (triangle count does not match the size)";
  throw InputError(m.str());
}

Soup read_stl_file(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError(path + ": cannot open for reading (" + std::strerror(errno) + ")");
  struct Closer {
    std::FILE* f;
    ~Closer() { std::fclose(f); }
  } closer{f};
  std::string head(84, '\0');
  head.resize(std::fread(head.data(), 1, 84, f));
  std::fseek(f, 0, SEEK_END);
  const long size = std::ftell(f);
  if (head.size() == 84 && size > 0) {
    std::uint32_t n32;
    std::memcpy(&n32, head.data() + 80, 4);
    const std::uint64_t n = n32;
    if (84 + kStlRecord * n == static_cast<std::uint64_t>(size) && n <= static_cast<std::uint64_t>(INT32_MAX / 3)) {
      // Binary: streamed in chunks, so the file is never held whole.
      std::fseek(f, 84, SEEK_SET);
      BinaryStl st(n);
      constexpr std::size_t kChunk = 1 << 16;  // records per read
      std::vector<char> buf(kChunk * kStlRecord);
      for (std::uint64_t done = 0; done < n;) {
        const std::size_t want = static_cast<std::size_t>(std::min<std::uint64_t>(kChunk, n - done));
        if (std::fread(buf.data(), kStlRecord, want, f) != want) throw InputError(path + ": read error or file truncated while reading");
        st.add(buf.data(), want);
        done += want;
      }
      return st.take();
    }
  }
  // Anything else (ASCII, or malformed) goes through the byte parser, which names the problem.
  std::string bytes;
  if (size > 0) {
    bytes.resize(static_cast<std::size_t>(size));
    std::fseek(f, 0, SEEK_SET);
    bytes.resize(std::fread(bytes.data(), 1, bytes.size(), f));
  }
  return parse_stl(bytes, path);
}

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
  std::vector<std::vector<std::int32_t>> maps(1);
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
        auto& m = maps[cur];
        if (m.size() < static_cast<std::size_t>(nv)) m.resize(static_cast<std::size_t>(nv), -1);
        std::int32_t& li = m[static_cast<std::size_t>(v - 1)];
        if (li < 0) {
          li = static_cast<std::int32_t>(objects[cur].soup.V.size() / 3);
          for (int c = 0; c < 3; ++c) objects[cur].soup.V.push_back(verts[static_cast<std::size_t>(v - 1) * 3 + static_cast<std::size_t>(c)]);
        }
        idx.push_back(li);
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
        maps.emplace_back();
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

namespace {

std::vector<std::string_view> words(std::string_view line) {
  std::vector<std::string_view> w;
  for (std::size_t i = 0; i < line.size();) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    const std::size_t s = i;
    while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i > s) w.push_back(line.substr(s, i - s));
  }
  return w;
}

bool to_count(std::string_view t, std::uint64_t& n) {
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), n);
  return ec == std::errc() && p == t.data() + t.size();
}

std::size_t ply_type_size(std::string_view t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

}  // namespace

void check_ply_header(std::string_view b, const std::string& origin) {
  if (b.empty()) throw InputError(origin + ": empty file");
  std::size_t pos = 0, line_no = 0;
  bool ascii = true, have_format = false, ended = false;
  struct Element { std::string name; std::uint64_t count; std::size_t min_bytes; };
  std::vector<Element> elements;
  auto fail = [&](const std::string& what) { throw InputError(origin + ":" + std::to_string(line_no) + ": " + what); };
  while (pos < b.size() && !ended) {
    std::size_t e = b.find('\n', pos);
    if (e == std::string_view::npos) e = b.size();
    const auto w = words(b.substr(pos, e - pos));
    pos = e + 1;
    ++line_no;
    if (line_no == 1) {
      if (w.size() != 1 || w[0] != "ply") fail("not a PLY file (first line is not 'ply')");
      continue;
    }
    if (w.empty() || w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "format") {
      if (w.size() != 3 || (w[1] != "ascii" && w[1] != "binary_little_endian" && w[1] != "binary_big_endian"))
        fail("malformed 'format' line");
      ascii = w[1] == "ascii";
      have_format = true;
    } else if (w[0] == "element") {
      std::uint64_t n = 0;
      if (w.size() != 3 || !to_count(w[2], n)) fail("malformed 'element' line (count must be a whole number)");
      elements.push_back({std::string(w[1]), n, 0});
    } else if (w[0] == "property") {
      if (elements.empty()) fail("'property' before any 'element'");
      if (w.size() >= 5 && w[1] == "list") {
        if (!ply_type_size(w[2]) || !ply_type_size(w[3])) fail("unknown property type");
        elements.back().min_bytes += ascii ? 2 : ply_type_size(w[2]);
      } else {
        if (w.size() != 3 || !ply_type_size(w[1])) fail("malformed 'property' line");
        elements.back().min_bytes += ascii ? 2 : ply_type_size(w[1]);
      }
    } else if (w[0] == "end_header") {
      ended = true;
    } else {
      fail("unexpected '" + Tokens::printable(w[0]) + "' in the header");
    }
  }
  if (!have_format) throw InputError(origin + ": PLY header has no 'format' line");
  if (!ended) throw InputError(origin + ": PLY header has no 'end_header' (truncated?)");
  const std::uint64_t body = b.size() - std::min(pos, b.size());
  for (const auto& el : elements) {
    const std::uint64_t per = std::max<std::size_t>(1, el.min_bytes);
    if (el.count > body / per)
      throw InputError(origin + ": PLY header declares " + std::to_string(el.count) + " " + el.name + " elements, more than the " +
                       std::to_string(body) + " bytes after the header can hold (truncated?)");
  }
}

void check_off_header(std::string_view b, const std::string& origin) {
  if (b.empty()) throw InputError(origin + ": empty file");
  std::size_t pos = 0;
  std::vector<std::string_view> counts;
  bool magic = false;
  while (pos < b.size() && counts.size() < 2) {
    std::size_t e = b.find('\n', pos);
    if (e == std::string_view::npos) e = b.size();
    std::string_view line = b.substr(pos, e - pos);
    pos = e + 1;
    if (const auto c = line.find('#'); c != std::string_view::npos) line = line.substr(0, c);
    auto w = words(line);
    if (w.empty()) continue;
    if (!magic) {
      if (w[0].find("OFF") == std::string_view::npos) throw InputError(origin + ": not an OFF file (no 'OFF' header)");
      magic = true;
      if (w[0].find("BINARY") != std::string_view::npos) return;  // binary OFF: counts checked by OpenMesh
      w.erase(w.begin());
      if (w.empty()) continue;
    }
    counts.assign(w.begin(), w.end());
  }
  std::uint64_t nv = 0, nf = 0;
  if (counts.size() < 2 || !to_count(counts[0], nv) || !to_count(counts[1], nf))
    throw InputError(origin + ": OFF header lacks whole-number vertex and face counts");
  const std::uint64_t body = b.size() - std::min(pos, b.size());
  // Each vertex needs at least "0 0 0\n" (6 bytes), each face at least "3 0 1 2\n" (8 bytes).
  if (nv > body / 6 || nf > body / 8 || nv * 6 + nf * 8 > body)
    throw InputError(origin + ": OFF header declares " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
                     " faces, more than the file's " + std::to_string(body) + " remaining bytes can hold (truncated?)");
}

}  // namespace kx::detail
