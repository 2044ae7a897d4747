#include "testutil.h"

#include <array>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <sys/wait.h>

namespace kxt {

TempDir::TempDir() {
  std::random_device rd;
  path_ = std::filesystem::temp_directory_path() / ("kinex-test-" + std::to_string(rd()) + std::to_string(rd()));
  std::filesystem::create_directories(path_);
}
TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

void write_text(const std::string& path, const std::string& content) {
  std::ofstream o(path, std::ios::binary);
  o << content;
}

kx::Part cube(const std::string& name, double s, const Eigen::Vector3d& o) {
  kx::Part p;
  p.name = name;
  p.V.resize(8, 3);
  for (int i = 0; i < 8; ++i) p.V.row(i) = (o + s * Eigen::Vector3d(i & 1, (i >> 1) & 1, (i >> 2) & 1)).transpose();
  p.F.resize(12, 3);
  p.F << 0, 2, 1, 1, 2, 3,  // z = 0, normal -z
      4, 5, 6, 5, 7, 6,     // z = 1
      0, 1, 4, 1, 5, 4,     // y = 0
      2, 6, 3, 3, 6, 7,     // y = 1
      0, 4, 2, 2, 4, 6,     // x = 0
      1, 3, 5, 3, 7, 5;     // x = 1
  return p;
}

std::string ascii_stl(const kx::Part& p) {
  std::ostringstream s;
  s.precision(17);
  s << "solid " << p.name << "\n";
  for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
    s << " facet normal 0 0 0\n  outer loop\n";
    for (int k = 0; k < 3; ++k) s << "   vertex " << p.V(p.F(f, k), 0) << " " << p.V(p.F(f, k), 1) << " " << p.V(p.F(f, k), 2) << "\n";
    s << "  endloop\n endfacet\n";
  }
  s << "endsolid " << p.name << "\n";
  return s.str();
}

std::string read_text(const std::string& path) {
  std::ifstream i(path, std::ios::binary);
  std::ostringstream s;
  s << i.rdbuf();
  return s.str();
}

std::string shell_quote(const std::string& a) {
  std::string q = "'";
  for (char c : a) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

Run run_shell(const std::string& command) {
  TempDir tmp;
  const std::string cmd = "( " + command + " ) >" + shell_quote(tmp.file("out")) + " 2>" + shell_quote(tmp.file("err")) + " </dev/null";
  const int st = std::system(cmd.c_str());
  Run r;
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  r.out = read_text(tmp.file("out"));
  r.err = read_text(tmp.file("err"));
  return r;
}

Run run_kinex(const std::vector<std::string>& args, const std::vector<std::string>& env) {
  // exec: the shell's exit status is kinex's own (128 + signal when a signal ended it).
  std::string cmd = "exec ";
  if (!env.empty()) {
    cmd.append("env");
    for (const auto& e : env) {
      cmd.push_back(' ');
      cmd.append(shell_quote(e));
    }
    cmd.push_back(' ');
  }
  cmd.append(shell_quote(KINEX_BINARY));
  for (const auto& a : args) {
    cmd += ' ';
    cmd += shell_quote(a);
  }
  return run_shell(cmd);
}

std::string shared_dir() {
  std::error_code ec;
  const std::filesystem::path p(KINEX_SHARED_DIR);
  if (std::filesystem::is_directory(p / "data" / "real", ec)) return std::filesystem::canonical(p).string();
  return {};
}

}  // namespace kxt
