#include "kx/core/files.h"

#include "kx/core/errors.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>
#include <set>

#include <unistd.h>

namespace kx {
namespace {

constexpr std::size_t kMaxFileName = 100;

std::string lower_ascii(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

void throw_write_error(const std::string& path, const std::string& what, int err) {
  if (err == ENOSPC || err == EDQUOT) throw RuntimeFailure(path + ": " + what + ": no space left on device");
  if (err == EFBIG || err == EIO) throw RuntimeFailure(path + ": " + what + " (" + std::strerror(err) + ")");
  throw InputError(path + ": " + what + " (" + std::strerror(err) + ")");
}

int write_whole_file(const std::string& path, const std::string& content, bool* opened) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (opened) *opened = f != nullptr;
  if (!f) return errno;
  int err = 0;
  if (std::fwrite(content.data(), 1, content.size(), f) != content.size() || std::fflush(f) != 0 || ::fsync(fileno(f)) != 0) err = errno;
  if (std::fclose(f) != 0 && err == 0) err = errno;
  if (err != 0) std::remove(path.c_str());
  return err;
}

void write_file_atomic(const std::string& path, const std::string& content) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  std::random_device rd;
  const fs::path tmp = target.parent_path() / (".kinex-tmp-" + std::to_string(::getpid()) + "-" + std::to_string(rd()) + "-" + target.filename().string());
  bool opened = false;
  if (const int err = write_whole_file(tmp.string(), content, &opened)) throw_write_error(path, opened ? "write failed" : "cannot write", err);
  if (std::rename(tmp.c_str(), target.c_str()) != 0) {
    const int err = errno;
    std::remove(tmp.c_str());
    throw_write_error(path, "cannot rename into place", err);
  }
}

std::string safe_file_name(const std::string& name) {
  std::string s;
  s.reserve(std::min(name.size(), kMaxFileName));
  for (const char c : name) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == '-';
    s += ok ? c : '_';
  }
  if (s.empty()) s.push_back('_');
  if (s.front() == '.' || s.front() == '-') s.front() = '_';
  const std::string device = lower_ascii(s.substr(0, s.find('.')));
  static const std::set<std::string> devices{"con",  "prn",  "aux",  "nul",  "com1", "com2", "com3", "com4",
                                             "com5", "com6", "com7", "com8", "com9", "lpt1", "lpt2", "lpt3",
                                             "lpt4", "lpt5", "lpt6", "lpt7", "lpt8", "lpt9"};
  if (devices.count(device)) s.insert(s.begin(), '_');
  if (s.size() > kMaxFileName) s.resize(kMaxFileName);
  if (s.back() == '.') s.back() = '_';
  return s;
}

}  // namespace kx
