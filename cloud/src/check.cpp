#include "check.h"

#include "kx/core/assembly.h"
#include "kx/mesh/check.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>

namespace kx::cloud::detail {
namespace {

std::vector<std::string_view> words(std::string_view line) {
  std::vector<std::string_view> w;
  std::size_t i = 0;
  auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; };
  while (i < line.size()) {
    while (i < line.size() && space(line[i])) ++i;
    const std::size_t s = i;
    while (i < line.size() && !space(line[i])) ++i;
    if (i > s) w.push_back(line.substr(s, i - s));
  }
  return w;
}

// A token as it may appear in a message: printable ASCII, at most 40 characters, quoted.
std::string quoted(std::string_view t) {
  std::string s = "'";
  for (std::size_t i = 0; i < t.size() && i < 40; ++i) {
    const unsigned char c = static_cast<unsigned char>(t[i]);
    s += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (t.size() > 40) s += "...";
  return s + "'";
}

std::string_view strip_plus(std::string_view t) {
  if (t.size() > 1 && t[0] == '+' && t[1] != '-' && t[1] != '+') t.remove_prefix(1);
  return t;
}

bool to_count(std::string_view t, std::uint64_t& n) {
  t = strip_plus(t);
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), n);
  return ec == std::errc() && p == t.data() + t.size();
}

// A floating-point token: false when it is not a number at all; values beyond double range read as
// infinite (as nan/inf spelled out do).
bool to_real(std::string_view t, double& v) {
  t = strip_plus(t);
  const auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (p != t.data() + t.size()) return false;
  if (ec == std::errc::result_out_of_range) {
    // from_chars leaves v unchanged on overflow and underflow: tell them apart by the exponent's sign.
    const bool tiny = t.find("e-") != std::string_view::npos || t.find("E-") != std::string_view::npos;
    v = tiny ? 0.0 : (t[0] == '-' ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity());
    return true;
  }
  return ec == std::errc();
}

bool to_integer(std::string_view t, const PcdField& f) {
  t = strip_plus(t);
  if (f.type == 'U') {
    std::uint64_t u = 0;
    auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), u);
    if (ec != std::errc() || p != t.data() + t.size()) return false;
    return f.size == 8 || u < (std::uint64_t{1} << (8 * f.size));
  }
  std::int64_t s = 0;
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), s);
  if (ec != std::errc() || p != t.data() + t.size()) return false;
  if (f.size == 8) return true;
  const std::int64_t lim = std::int64_t{1} << (8 * f.size - 1);
  return s >= -lim && s < lim;
}

std::string coord_text(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::uint32_t le32(const char* p) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}

const char* type_name(PcdData d) {
  return d == PcdData::ascii ? "ascii" : d == PcdData::binary ? "binary" : "binary_compressed";
}

}  // namespace

PcdLayout check_pcd(std::string_view b, const std::string& origin) {
  if (b.empty()) throw InputError(origin + ": empty file");
  std::size_t pos = 0, line_no = 0;
  auto fail = [&](const std::string& what) -> void { throw InputError(origin + ":" + std::to_string(line_no) + ": " + what); };

  std::optional<std::vector<std::string>> names;
  std::optional<std::vector<int>> sizes;
  std::optional<std::vector<char>> types;
  std::optional<std::vector<std::int64_t>> counts;
  std::size_t counts_line = 0;
  std::optional<std::uint64_t> width, height, points;
  std::size_t names_line = 0, points_line = 0, data_line = 0;
  std::optional<PcdData> data;
  bool seen_version = false, seen_viewpoint = false, any_keyword = false;
  std::size_t body = b.size();

  while (pos < b.size() && !data) {
    std::size_t e = b.find('\n', pos);
    const bool last = e == std::string_view::npos;
    if (last) e = b.size();
    const auto w = words(b.substr(pos, e - pos));
    pos = last ? b.size() : e + 1;
    ++line_no;
    if (w.empty() || w[0][0] == '#') continue;
    const std::string_view kw = w[0];
    auto once = [&](bool& seen) {
      if (seen) fail("repeated '" + std::string(kw) + "' line in the header");
      seen = true;
    };
    auto field_list = [&](const char* what) {
      if (!names) fail(std::string("'") + what + "' before 'FIELDS'");
      if (w.size() - 1 != names->size())
        fail(std::string(what) + " lists " + std::to_string(w.size() - 1) + " values, but FIELDS names " + std::to_string(names->size()));
    };
    auto one_count = [&](std::optional<std::uint64_t>& v) {
      if (v) fail("repeated '" + std::string(kw) + "' line in the header");
      std::uint64_t n = 0;
      if (w.size() != 2 || !to_count(w[1], n)) {
        std::string m(kw);
        m += " needs one whole number";
        if (w.size() > 1) m += ", not " + quoted(w[1]);
        fail(m);
      }
      v = n;
    };
    if (kw == "VERSION") {
      once(seen_version);
      if (w.size() != 2) fail("malformed 'VERSION' line");
    } else if (kw == "FIELDS" || kw == "COLUMNS") {
      if (names) fail("repeated 'FIELDS' line in the header");
      if (w.size() < 2) fail("'FIELDS' names no field");
      names.emplace();
      names_line = line_no;
      for (std::size_t i = 1; i < w.size(); ++i) {
        const std::string n(w[i]);
        if (n != "_" && std::find(names->begin(), names->end(), n) != names->end()) fail("field " + quoted(n) + " appears twice in FIELDS");
        names->push_back(n);
      }
    } else if (kw == "SIZE") {
      if (sizes) fail("repeated 'SIZE' line in the header");
      field_list("SIZE");
      sizes.emplace();
      for (std::size_t i = 1; i < w.size(); ++i) {
        if (w[i] != "1" && w[i] != "2" && w[i] != "4" && w[i] != "8") fail("SIZE " + quoted(w[i]) + " is not 1, 2, 4 or 8");
        sizes->push_back(w[i][0] - '0');
      }
    } else if (kw == "TYPE") {
      if (types) fail("repeated 'TYPE' line in the header");
      field_list("TYPE");
      types.emplace();
      for (std::size_t i = 1; i < w.size(); ++i) {
        if (w[i] != "I" && w[i] != "U" && w[i] != "F") fail("TYPE " + quoted(w[i]) + " is not I, U or F");
        types->push_back(w[i][0]);
      }
    } else if (kw == "COUNT") {
      if (counts) fail("repeated 'COUNT' line in the header");
      field_list("COUNT");
      counts.emplace();
      counts_line = line_no;
      for (std::size_t i = 1; i < w.size(); ++i) {
        // PCL's writer gives padding ('_') a negative count where its fields are out of offset order: the
        // offsets are running sums, and such a count steps back. Only padding may do that.
        std::int64_t n = 0;
        const std::string_view t = strip_plus(w[i]);
        const auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), n);
        const std::int64_t lim = static_cast<std::int64_t>(kMaxPcdPointBytes);
        if (ec != std::errc() || p != t.data() + t.size() || n > lim || n < -lim || (n < 1 && (*names)[i - 1] != "_"))
          fail("COUNT " + quoted(w[i]) + " is not a whole number from 1 to 1048576");
        counts->push_back(n);
      }
    } else if (kw == "WIDTH") {
      one_count(width);
    } else if (kw == "HEIGHT") {
      one_count(height);
    } else if (kw == "POINTS") {
      one_count(points);
      points_line = line_no;
    } else if (kw == "VIEWPOINT") {
      once(seen_viewpoint);
      double v = 0;
      if (w.size() != 8) fail("'VIEWPOINT' needs 7 numbers (tx ty tz qw qx qy qz)");
      for (std::size_t i = 1; i < w.size(); ++i)
        if (!to_real(w[i], v) || !std::isfinite(v)) fail("VIEWPOINT value " + quoted(w[i]) + " is not a finite number");
    } else if (kw == "DATA") {
      if (w.size() != 2) fail("malformed 'DATA' line");
      if (w[1] == "ascii") data = PcdData::ascii;
      else if (w[1] == "binary") data = PcdData::binary;
      else if (w[1] == "binary_compressed") data = PcdData::binary_compressed;
      else fail("DATA " + quoted(w[1]) + " is not ascii, binary or binary_compressed");
      body = pos;
      data_line = line_no;
    } else if (!any_keyword) {
      throw InputError(origin + ": not a PCD file (its header starts with " + quoted(kw) + ")");
    } else {
      fail("unexpected " + quoted(kw) + " in the header");
    }
    any_keyword = true;
  }
  if (!data) {
    if (!any_keyword) throw InputError(origin + ": not a PCD file (no header)");
    throw InputError(origin + ": PCD header has no 'DATA' line (truncated?)");
  }
  if (!names) throw InputError(origin + ": PCD header has no 'FIELDS' line");
  if (!points) throw InputError(origin + ": PCD header has no 'POINTS' line");

  PcdLayout L;
  L.data = *data;
  L.body = body;
  const std::size_t nf = names->size();
  std::int64_t offset = 0;  // running, in bytes; a padding field may step back (see COUNT)
  for (std::size_t i = 0; i < nf; ++i) {
    PcdField f;
    f.name = (*names)[i];
    f.size = sizes ? (*sizes)[i] : 4;
    f.type = types ? (*types)[i] : 'F';
    f.count = counts ? (*counts)[i] : 1;
    f.offset = offset;
    line_no = names_line;
    if (f.type == 'F' && f.size != 4 && f.size != 8) fail("field " + quoted(f.name) + " is TYPE F of SIZE " + std::to_string(f.size) + " (F needs 4 or 8)");
    offset += f.size * f.count;
    line_no = counts_line ? counts_line : names_line;
    if (offset < 0 || offset > static_cast<std::int64_t>(kMaxPcdPointBytes))
      fail("the fields' SIZE x COUNT sum to " + std::to_string(offset) + " bytes after field " + quoted(f.name) + " (0 to " +
           std::to_string(kMaxPcdPointBytes) + " bytes a point)");
    if (f.count < 0 && L.data != PcdData::binary) fail("a negative COUNT of padding is possible in binary data only");
    L.fields.push_back(std::move(f));
  }
  L.point_step = static_cast<std::size_t>(offset);
  for (const auto& f : L.fields)
    if (f.name != "_" && f.offset + f.size * f.count > offset)
      fail("field " + quoted(f.name) + " ends after the point's " + std::to_string(offset) + " bytes");
  if (L.point_step == 0) fail("the fields take no bytes");
  auto index_of = [&](const char* n) {
    for (std::size_t i = 0; i < nf; ++i)
      if (L.fields[i].name == n) return static_cast<int>(i);
    return -1;
  };
  line_no = names_line;
  L.x = index_of("x");
  L.y = index_of("y");
  L.z = index_of("z");
  for (const char* c : {"x", "y", "z"}) {
    const int i = index_of(c);
    if (i < 0) fail(std::string("no '") + c + "' field (a point cloud needs x, y and z)");
    const PcdField& f = L.fields[static_cast<std::size_t>(i)];
    if (f.type != 'F' || f.count != 1) fail(std::string("field '") + c + "' must be TYPE F (SIZE 4 or 8) with COUNT 1");
  }
  L.nx = index_of("normal_x");
  L.ny = index_of("normal_y");
  L.nz = index_of("normal_z");
  const bool normals = L.nx >= 0 && L.ny >= 0 && L.nz >= 0;
  for (int i : {L.nx, L.ny, L.nz})
    if (normals && (L.fields[static_cast<std::size_t>(i)].type != 'F' || L.fields[static_cast<std::size_t>(i)].count != 1))
      fail("fields normal_x, normal_y, normal_z must be TYPE F with COUNT 1");
  if (!normals) L.nx = L.ny = L.nz = -1;

  // Counts: POINTS = WIDTH x HEIGHT (WIDTH defaults to POINTS, HEIGHT to 1), each within PCL's 32 bits.
  line_no = points_line;
  constexpr std::uint64_t kMax32 = std::numeric_limits<std::uint32_t>::max();
  if (*points > kMax32) fail("POINTS " + std::to_string(*points) + " is more than the 4294967295 a PCD can hold");
  const std::uint64_t w = width.value_or(*points), h = height.value_or(1);
  if (w > kMax32 || h > kMax32) fail("WIDTH or HEIGHT is more than 4294967295");
  if (static_cast<unsigned __int128>(w) * h != *points)
    fail("POINTS " + std::to_string(*points) + ", but WIDTH x HEIGHT = " + std::to_string(w) + " x " + std::to_string(h) + " = " +
         std::to_string(static_cast<std::uint64_t>(static_cast<unsigned __int128>(w) * h)) + " (count mismatch)");
  L.width = static_cast<std::uint32_t>(w);
  L.height = static_cast<std::uint32_t>(h);
  L.points = static_cast<std::uint32_t>(*points);

  // The body against the header.
  const std::uint64_t have = b.size() - body;
  const std::uint64_t need = static_cast<std::uint64_t>(L.points) * L.point_step;  // < 2^52
  const std::string declares = "declares " + std::to_string(L.points) + " points (" + std::to_string(need) +
                               (L.data == PcdData::binary ? " bytes of binary data)" : " bytes uncompressed)");
  if (L.data == PcdData::binary) {
    if (have < need) throw InputError(origin + ": " + declares + " but the file has " + std::to_string(have) + " bytes after the header (truncated)");
    // PCL's writer leaves the file a page longer than its data, the rest zeros: zeros after the data are
    // padding; anything else there is data the header does not count.
    if (have > need && std::any_of(b.begin() + static_cast<std::ptrdiff_t>(body + need), b.end(), [](char c) { return c != 0; }))
      throw InputError(origin + ": " + declares + " but the file has " + std::to_string(have) +
                       " bytes after the header, not all of them zero padding (point count does not match the size)");
  } else if (L.data == PcdData::binary_compressed) {
    for (const auto& f : L.fields)
      if (f.name == "_") throw InputError(origin + ": padding fields ('_') are not supported in binary_compressed data");
    if (have < 8) throw InputError(origin + ": binary_compressed data lacks its compressed and uncompressed sizes (truncated)");
    const std::uint32_t comp = le32(b.data() + body), raw = le32(b.data() + body + 4);
    if (need > kMax32) throw InputError(origin + ": " + declares + ", more than binary_compressed data can hold (4294967295 bytes)");
    if (raw != need)
      throw InputError(origin + ": binary_compressed data says " + std::to_string(raw) + " bytes uncompressed, but the header " + declares +
                       " (point count does not match the data)");
    if (comp > have - 8)
      throw InputError(origin + ": binary_compressed data says " + std::to_string(comp) + " compressed bytes, but the file has " +
                       std::to_string(have - 8) + " bytes after the sizes (truncated)");
    if (comp < have - 8 && std::any_of(b.begin() + static_cast<std::ptrdiff_t>(body + 8 + comp), b.end(), [](char c) { return c != 0; }))
      throw InputError(origin + ": binary_compressed data says " + std::to_string(comp) + " compressed bytes, but the file has " +
                       std::to_string(have - 8) + " bytes after the sizes, not all of them zero padding (compressed size does not match the file)");
    // LZF writes at most 264 bytes per 3-byte back reference: about 88 times expansion at best.
    if (need > 0 && (comp == 0 || need > 100 * static_cast<std::uint64_t>(comp) + 64))
      throw InputError(origin + ": " + declares + ", more than " + std::to_string(comp) + " LZF-compressed bytes can expand to (corrupt)");
  } else {
    // ascii: one line of values per point; blank lines are skipped.
    std::size_t per_point = 0;
    for (const auto& f : L.fields) per_point += static_cast<std::size_t>(f.count);
    if (L.points > (have + 1) / (2 * per_point) + 1)
      throw InputError(origin + ": " + std::string("declares ") + std::to_string(L.points) + " points of " + std::to_string(per_point) +
                       " values, more than the " + std::to_string(have) + " bytes after the header can hold (truncated?)");
    std::vector<int> role(per_point, 0);  // 1..3: x y z; 0: other
    std::vector<const PcdField*> field_of(per_point);
    for (std::size_t i = 0, t = 0; i < nf; ++i)
      for (std::int64_t c = 0; c < L.fields[i].count; ++c, ++t) {
        field_of[t] = &L.fields[i];
        const int fi = static_cast<int>(i);
        role[t] = fi == L.x ? 1 : fi == L.y ? 2 : fi == L.z ? 3 : 0;
      }
    L.canonical_ascii.reserve(static_cast<std::size_t>(have));
    line_no = data_line;
    std::uint32_t idx = 0;
    std::size_t at = body;
    while (at < b.size()) {
      std::size_t e = b.find('\n', at);
      if (e == std::string_view::npos) e = b.size();
      const auto v = words(b.substr(at, e - at));
      at = e + 1;
      ++line_no;
      if (v.empty()) continue;
      if (idx >= L.points)
        fail("more points than the header's POINTS " + std::to_string(L.points) + " (count mismatch)");
      if (v.size() != per_point)
        fail(std::to_string(v.size()) + " values on the line, but a point has " + std::to_string(per_point) + " (FIELDS and COUNT)");
      for (std::size_t t = 0; t < per_point; ++t) {
        const PcdField& f = *field_of[t];
        std::string_view out = strip_plus(v[t]);
        if (f.type == 'F') {
          double d = 0;
          if (!to_real(v[t], d)) fail(quoted(v[t]) + " is not a number (field " + quoted(f.name) + ")");
          const bool finite = std::isfinite(d) && (f.size == 8 || std::abs(d) <= std::numeric_limits<float>::max());
          if (role[t] >= 1 && role[t] <= 3) {
            if (!finite) fail("point " + std::to_string(idx) + " has a non-finite coordinate (" + coord_text(d) + ")");
            if (std::abs(d) > kMaxCoordinate)
              fail("point " + std::to_string(idx) + " has an absurd coordinate (" + coord_text(d) + "; limit " + coord_text(kMaxCoordinate) +
                   " model units)");
          } else if (!finite) {
            out = "nan";
          }
        } else if (!to_integer(v[t], f)) {
          fail(quoted(v[t]) + " is not a whole number that fits field " + quoted(f.name) + " (TYPE " + std::string(1, f.type) + " SIZE " +
               std::to_string(f.size) + ")");
        }
        if (t) L.canonical_ascii += ' ';
        L.canonical_ascii.append(out.data(), out.size());
      }
      L.canonical_ascii += '\n';
      ++idx;
    }
    if (idx < L.points)
      throw InputError(origin + ": the file ends after " + std::to_string(idx) + " of " + std::to_string(L.points) + " points (truncated?)");
  }

  // The header for PCL: ascii as declared (the values' order on the line); binary as its layout, the
  // fields in offset order with padding ('_', U 1) of positive counts between them, since PCL's reader
  // takes a negative count as a huge unsigned one. Fields that overlap are corrupt.
  std::vector<PcdField> listed;
  if (L.data == PcdData::ascii) {
    listed = L.fields;
  } else {
    std::vector<const PcdField*> real;
    for (const auto& f : L.fields)
      if (f.name != "_" && f.count > 0) real.push_back(&f);
    std::stable_sort(real.begin(), real.end(), [](const PcdField* a, const PcdField* b) { return a->offset < b->offset; });
    std::int64_t at = 0;
    auto pad = [&](std::int64_t n) {
      if (n > 0) listed.push_back({"_", 1, 'U', n, at});
      at += n;
    };
    for (const PcdField* f : real) {
      if (f->offset < at) throw InputError(origin + ": field " + quoted(f->name) + " overlaps the field before it in the point's bytes (corrupt header)");
      pad(f->offset - at);
      listed.push_back(*f);
      at = f->offset + f->size * f->count;
    }
    pad(static_cast<std::int64_t>(L.point_step) - at);
  }
  std::ostringstream hd;
  hd << "VERSION 0.7\nFIELDS";
  for (const auto& f : listed) hd << ' ' << f.name;
  hd << "\nSIZE";
  for (const auto& f : listed) hd << ' ' << f.size;
  hd << "\nTYPE";
  for (const auto& f : listed) hd << ' ' << f.type;
  hd << "\nCOUNT";
  for (const auto& f : listed) hd << ' ' << f.count;
  hd << "\nWIDTH " << L.width << "\nHEIGHT " << L.height << "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << L.points << "\nDATA " << type_name(L.data)
    << "\n";
  L.canonical_header = hd.str();
  return L;
}

PlyKind scan_ply_header(std::string_view b) {
  PlyKind k;
  std::size_t pos = 0, line_no = 0;
  bool format = false;
  while (pos < b.size()) {
    std::size_t e = b.find('\n', pos);
    if (e == std::string_view::npos) return k;  // the header does not end within these bytes
    const auto w = words(b.substr(pos, e - pos));
    pos = e + 1;
    if (++line_no == 1) {
      if (w.size() != 1 || w[0] != "ply") return k;
      continue;
    }
    if (w.empty()) continue;
    if (w[0] == "format") format = true;
    if (w[0] == "element") {
      std::uint64_t n = 0;
      if (w.size() != 3 || !to_count(w[2], n)) return k;
      k.elements.emplace_back(w[1]);
      if (w[1] == "vertex" && n > 0) k.has_vertices = true;
      if (w[1] == "face" && n > 0) k.has_faces = true;
    }
    if (w[0] == "end_header") {
      k.header_ok = format;
      return k;
    }
  }
  return k;
}

void check_ply_cloud(std::string_view bytes, const std::string& origin) {
  kx::check_ply(bytes, origin);
  std::size_t pos = 0, line_no = 0;
  while (pos < bytes.size()) {
    std::size_t e = bytes.find('\n', pos);
    if (e == std::string_view::npos) e = bytes.size();
    const auto w = words(bytes.substr(pos, e - pos));
    pos = e + 1;
    ++line_no;
    if (w.empty()) continue;
    if (w[0] == "end_header") break;
    if (w[0] != "element" || w.size() != 3) continue;
    std::uint64_t n = 0;
    to_count(w[2], n);
    auto fail = [&](const std::string& what) { throw InputError(origin + ":" + std::to_string(line_no) + ": " + what); };
    if (w[1] == "face") {
      if (n > 0) fail("a PLY with faces is a mesh, not a point cloud");
    } else if (w[1] != "vertex" && w[1] != "camera") {  // PCL's writer adds a camera element
      fail("element " + quoted(w[1]) + " is not supported in a point-cloud PLY (only 'vertex', 'camera' and an empty 'face')");
    }
  }
}

}  // namespace kx::cloud::detail
