// Names in XML outputs: what XML can hold, escaping, unique names.
#pragma once

#include <cctype>
#include <cstddef>
#include <set>
#include <string>

namespace kx::exporter {

constexpr std::size_t kMaxFileName = 100;

/// Length of the valid UTF-8 sequence starting at s[i] (its code point in cp), or 0.
inline std::size_t utf8_char(const std::string& s, std::size_t i, char32_t& cp) {
  const auto c0 = static_cast<unsigned char>(s[i]);
  if (c0 < 0x80) {
    cp = c0;
    return 1;
  }
  std::size_t n = 0;
  char32_t least = 0;
  if ((c0 & 0xE0) == 0xC0) {
    n = 2, cp = c0 & 0x1F, least = 0x80;
  } else if ((c0 & 0xF0) == 0xE0) {
    n = 3, cp = c0 & 0x0F, least = 0x800;
  } else if ((c0 & 0xF8) == 0xF0) {
    n = 4, cp = c0 & 0x07, least = 0x10000;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k) {
    const auto c = static_cast<unsigned char>(s[i + k]);
    if ((c & 0xC0) != 0x80) return 0;
    cp = cp << 6 | (c & 0x3F);
  }
  if (cp < least || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  return n;
}

/// The name with what XML 1.0 cannot hold (invalid UTF-8, control characters other than tab, LF, CR,
/// U+FFFE, U+FFFF) replaced by '_'.
inline std::string xml_clean(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size();) {
    char32_t cp = 0;
    const std::size_t n = utf8_char(s, i, cp);
    const bool ok = n > 0 && (cp >= 0x20 || cp == '\t' || cp == '\n' || cp == '\r') && cp != 0xFFFE && cp != 0xFFFF;
    if (ok)
      out.append(s, i, n);
    else
      out += '_';
    i += n > 0 ? n : 1;
  }
  return out;
}

/// Escaped for a double-quoted XML attribute (tab, LF and CR as references, which attribute
/// normalisation would otherwise turn into spaces).
inline std::string attr(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      case '\t': out += "&#9;"; break;
      case '\n': out += "&#10;"; break;
      case '\r': out += "&#13;"; break;
      default: out += c;
    }
  }
  return out;
}

/// A name for one-line warnings.
inline std::string display(const std::string& s) {
  std::string out = xml_clean(s);
  for (char& c : out)
    if (c == '\t' || c == '\n' || c == '\r') c = ' ';
  return "'" + out + "'";
}

inline std::string lower_ascii(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// Hands out unique names: the wanted one, else with _2, _3 ... appended (kept within max_len).
class Names {
 public:
  explicit Names(bool fold_case, std::size_t max_len = std::string::npos) : fold_(fold_case), max_(max_len) {}
  bool free(const std::string& n) const { return !used_.count(key(n)); }
  std::string take(const std::string& want) {
    if (free(want)) return keep(want);
    for (int k = 2;; ++k) {
      std::string suffix(1, '_');
      suffix += std::to_string(k);
      std::string base = want;
      if (max_ != std::string::npos && base.size() + suffix.size() > max_) base.resize(max_ - suffix.size());
      if (free(base + suffix)) return keep(base + suffix);
    }
  }

 private:
  std::string key(const std::string& n) const { return fold_ ? lower_ascii(n) : n; }
  std::string keep(const std::string& n) {
    used_.insert(key(n));
    return n;
  }
  bool fold_;
  std::size_t max_;
  std::set<std::string> used_;
};

}  // namespace kx::exporter
