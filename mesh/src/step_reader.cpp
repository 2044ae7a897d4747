// The parent's side of the STEP reader: the file's envelope, the child process, the answer read back. No
// OpenCASCADE here, and none mapped into this process: the child program (kx_step_reader) loads it.
//
// OpenCASCADE's transfer trusts the file's references: a hostile or damaged file can make it dereference
// null or recurse without end (fuzz_step found both). The transfer and tessellation therefore run in a
// child (fork and exec; stdout to /dev/null, killed with its parent, a time limit), which sends the
// assembly back through a pipe; a child that dies is a file OpenCASCADE could not read.
#include "step.h"

#include "kx/core/reading.h"

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <cctype>
#include <fcntl.h>
#include <filesystem>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#ifndef KINEX_STEP_MODULE
#define KINEX_STEP_MODULE ""
#endif
#ifndef KINEX_STEP_READER
#define KINEX_STEP_READER ""
#endif

namespace fs = std::filesystem;

namespace kx::detail {
namespace {

// Reads the first bytes and the last ones: a STEP file starts "ISO-10303-21;" and ends "END-ISO-10303-21;".
void check_envelope(const std::string& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) throw InputError(path + ": cannot read its size (" + ec.message() + ")");
  if (size == 0) throw InputError(path + ": empty file");
  if (size > kMaxStepBytes)
    throw InputError(path + ": " + std::to_string(size) + " bytes, more than the " + std::to_string(kMaxStepBytes >> 20) +
                     " MiB kinex reads from a STEP file");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError(path + ": cannot open for reading");
  std::string head(256, '\0'), tail(256, '\0');
  head.resize(std::fread(head.data(), 1, head.size(), f));
  const long back = static_cast<long>(std::min<std::uintmax_t>(size, 256));
  std::fseek(f, -back, SEEK_END);
  tail.resize(std::fread(tail.data(), 1, tail.size(), f));
  std::fclose(f);
  std::size_t i = 0;
  while (i < head.size() && std::isspace(static_cast<unsigned char>(head[i]))) ++i;
  if (head.compare(i, 13, "ISO-10303-21;") != 0) throw InputError(path + ": not a STEP file (it does not start with 'ISO-10303-21;')");
  std::size_t j = tail.size();
  while (j > 0 && std::isspace(static_cast<unsigned char>(tail[j - 1]))) --j;
  tail.resize(j);
  if (tail.size() < 17 || tail.compare(tail.size() - 17, 17, "END-ISO-10303-21;") != 0)
    throw InputError(path + ": the STEP file does not end with 'END-ISO-10303-21;' (truncated?)");
}

struct Reader {
  const std::string& b;
  std::size_t at = 0;
  void need(std::size_t n) {
    if (b.size() - at < n) throw RuntimeFailure("the STEP reader's child sent a short message");
  }
  std::uint64_t u64() {
    need(8);
    std::uint64_t v;
    std::memcpy(&v, b.data() + at, 8);
    at += 8;
    return v;
  }
  double f64() {
    need(8);
    double v;
    std::memcpy(&v, b.data() + at, 8);
    at += 8;
    return v;
  }
  std::string str() {
    const std::uint64_t n = u64();
    need(n);
    std::string s = b.substr(at, n);
    at += n;
    return s;
  }
  Eigen::Vector3d vec() {
    Eigen::Vector3d v;
    for (int k = 0; k < 3; ++k) v[k] = f64();
    return v;
  }
};

StepNode node(Reader& r, std::size_t parts, int depth) {
  if (depth > 70) throw RuntimeFailure("the STEP reader's child sent a tree too deep");
  StepNode n;
  n.name = r.str();
  n.product = r.str();
  n.assembly = r.u64() != 0;
  for (std::uint64_t k = 0, m = r.u64(); k < m; ++k) {
    const std::uint64_t s = r.u64();
    if (s >= parts) throw RuntimeFailure("the STEP reader's child sent a solid out of range");
    n.solids.push_back(static_cast<std::size_t>(s));
  }
  for (std::uint64_t k = 0, m = r.u64(); k < m; ++k) n.children.push_back(node(r, parts, depth + 1));
  return n;
}

Assembly deserialise(const std::string& b, const std::string& path, StepTree* tree) {
  Reader r{b};
  Assembly a;
  a.source = path;
  a.units = r.str();
  for (std::uint64_t n = r.u64(), i = 0; i < n; ++i) a.warnings.push_back(r.str());
  const std::uint64_t parts = r.u64();
  for (std::uint64_t i = 0; i < parts; ++i) {
    Part p;
    p.name = r.str();
    p.source = r.str();
    const std::uint64_t nv = r.u64();
    r.need(nv * 3 * sizeof(double));
    p.V.resize(static_cast<Eigen::Index>(nv), 3);
    if (nv) std::memcpy(p.V.data(), b.data() + r.at, nv * 3 * sizeof(double));  // no null pointer to memcpy
    r.at += nv * 3 * sizeof(double);
    const std::uint64_t nf = r.u64();
    r.need(nf * 4 * sizeof(std::int32_t));  // the triangles and their face ids
    p.F.resize(static_cast<Eigen::Index>(nf), 3);
    if (nf) std::memcpy(p.F.data(), b.data() + r.at, nf * 3 * sizeof(std::int32_t));
    r.at += nf * 3 * sizeof(std::int32_t);
    p.face_of_triangle.resize(nf);
    if (nf) std::memcpy(p.face_of_triangle.data(), b.data() + r.at, nf * sizeof(std::int32_t));
    r.at += nf * sizeof(std::int32_t);
    for (std::uint64_t n = r.u64(), k = 0; k < n; ++k) {
      BrepFace f;
      const std::uint64_t kind = r.u64();
      if (kind > static_cast<std::uint64_t>(BrepFace::Kind::Other)) throw RuntimeFailure("the STEP reader's child sent a bad face");
      f.kind = static_cast<BrepFace::Kind>(kind);
      f.point = r.vec();
      f.direction = r.vec();
      f.radius = r.f64();
      for (std::uint64_t m = r.u64(), c = 0; c < m; ++c) {
        BrepCircle ci;
        ci.centre = r.vec();
        ci.normal = r.vec();
        ci.radius = r.f64();
        f.circles.push_back(ci);
      }
      p.brep_faces.push_back(std::move(f));
    }
    a.parts.push_back(std::move(p));
  }
  StepTree t;
  t.products = static_cast<std::size_t>(r.u64());
  t.instances = static_cast<std::size_t>(r.u64());
  for (std::uint64_t k = 0, m = r.u64(); k < m; ++k) t.roots.push_back(node(r, a.parts.size(), 0));
  if (tree) *tree = std::move(t);
  return a;
}

// The first of the candidates that exists: an environment variable's, the build's, then beside the running
// executable.
std::string locate(const char* env_name, const char* built, const char* file_name, const char* what) {
  std::vector<std::string> tried;
  if (const char* env = std::getenv(env_name); env && *env) tried.emplace_back(env);
  if (*built) tried.emplace_back(built);
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) tried.push_back((self.parent_path() / file_name).string());
  for (const auto& p : tried)
    if (fs::is_regular_file(p, ec)) return p;
  std::string list;
  for (const auto& p : tried) list += (list.empty() ? "" : ", ") + p;
  throw RuntimeFailure(std::string("cannot find the STEP reader's ") + what + " (" + file_name + "; looked for " + list + ")");
}

}  // namespace

Assembly read_step(const std::string& path, const ReadOptions& opt, StepTree* tree) { return read_step_with(path, opt, nullptr, tree); }

Assembly read_step_with(const std::string& path, const ReadOptions& opt, StepChildFn fn, StepTree* tree) {
  require_regular_file(path, "a STEP file");
  check_envelope(path);
  // The child: `fn` run in a fork (the fuzz target's, single-threaded), else the reader program, which
  // loads the module in a fresh image (a fork of this threaded process could inherit a lock that another
  // thread held, and hang on it). Everything the exec needs is made before the fork.
  const auto threads = static_cast<unsigned>(std::min<std::size_t>(opt.threads, 1024));
  std::vector<std::string> args;
  if (!fn) {
    args = {locate("KINEX_STEP_READER", KINEX_STEP_READER, "kx_step_reader", "program"),
            locate("KINEX_STEP_MODULE", KINEX_STEP_MODULE, "libkx_step.so", "module"), "", path, opt.units, "", ""};
    char tol[64];
    std::snprintf(tol, sizeof tol, "%.17g", opt.tolerance);
    args[5] = tol;
    args[6] = std::to_string(threads);
  }
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) throw RuntimeFailure(std::string("cannot open a pipe for the STEP reader (") + std::strerror(errno) + ")");
  if (!fn) args[2] = std::to_string(fds[1]);
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int err = errno;
    ::close(fds[0]);
    ::close(fds[1]);
    throw RuntimeFailure(std::string("cannot start the STEP reader's process (") + std::strerror(err) + ")");
  }
  if (pid == 0) {  // the child: only async-signal-safe calls until the exec (or fn, then _exit)
    ::close(fds[0]);
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    const int null = ::open("/dev/null", O_WRONLY);
    if (null >= 0) ::dup2(null, STDOUT_FILENO);  // whatever OpenCASCADE prints, it is not kinex's output
    if (fn) ::_exit(fn(fds[1], path.c_str(), opt.units.c_str(), opt.tolerance, threads));
    ::fcntl(fds[1], F_SETFD, 0);  // the pipe's write end is the program's, across the exec
    ::execv(argv[0], argv.data());
    ::_exit(127);  // no answer: the parent reports a reader that stopped without one
  }
  ::close(fds[1]);
  // Read everything the child sends, within the time limit (a margin beyond the child's own).
  std::string got;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(kMaxStepSeconds + 30));
  bool timed_out = false;
  for (char buf[1 << 16];;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd pfd{fds[0], POLLIN, 0};
    const int pr = ::poll(&pfd, 1, static_cast<int>(std::min<long long>(left, 1000)));
    if (pr < 0 && errno == EINTR) continue;
    if (pr <= 0) continue;
    const ssize_t n = ::read(fds[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    got.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out)
    throw InputError(path + ": reading the STEP file took more than " + std::to_string(static_cast<int>(kMaxStepSeconds)) + " s (stopped)");
  if (!fn && got.empty() && WIFEXITED(status) && WEXITSTATUS(status) == 127)
    throw RuntimeFailure("cannot start the STEP reader (" + args[0] + ")");
  std::uint64_t n = 0;
  if (got.size() < 9 || (std::memcpy(&n, got.data() + 1, 8), got.size() - 9 != n)) {
    if (WIFSIGNALED(status))
      throw InputError(path + ": malformed STEP data (OpenCASCADE's reader died on it with signal " + std::to_string(WTERMSIG(status)) + ")");
    throw InputError(path + ": malformed STEP data (OpenCASCADE's reader stopped without an answer)");
  }
  const std::string body = got.substr(9);
  switch (got[0]) {
    case 'A': return deserialise(body, path, tree);
    case 'E': throw InputError(body);
    case 'M': throw std::bad_alloc();
    default: throw RuntimeFailure("the STEP reader failed: " + body);
  }
}

}  // namespace kx::detail
