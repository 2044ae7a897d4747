// Helpers shared by the test executables.
#pragma once

#include "kx/core/assembly.h"

#include <filesystem>
#include <string>
#include <vector>

namespace kxt {

/// A fresh folder under the system temp dir, removed with the object.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

void write_text(const std::string& path, const std::string& content);
/// The whole file as bytes (empty when it cannot be read).
std::string read_text(const std::string& path);

/// Unit cube [0,1]^3 (or scaled/offset), closed, outward, 12 triangles.
kx::Part cube(const std::string& name, double size = 1.0, const Eigen::Vector3d& origin = {0, 0, 0});

/// ASCII STL text of a part.
std::string ascii_stl(const kx::Part& p);

/// Result of running the kinex binary.
struct Run {
  int code = -1;
  std::string out, err;
};
/// Runs the built kinex with the given arguments (each shell-quoted here), and with the environment
/// variables `env` (NAME=VALUE each) set for it alone. Safe to call from several threads at once.
Run run_kinex(const std::vector<std::string>& args, const std::vector<std::string>& env = {});
/// Runs a shell command line; its exit code (128 + signal when killed) and output.
Run run_shell(const std::string& command);
/// `a` quoted for the shell.
std::string shell_quote(const std::string& a);

/// The shared data folder (../shared), or empty when absent (as on a user's fresh clone).
std::string shared_dir();

}  // namespace kxt
