// kinex batch: each assembly runs in a child process (this binary's hidden worker subcommand), so a
// failing or crashing assembly never stops the others; a time limit kills the child's process group.
#include "batch.h"

#include "input.h"

#include "kx/core/parallel.h"
#include "kx/fit/extract.h"
#include "kx/gpu/contacts.h"
#include "kx/mesh/io.h"
#include "kx/mesh/mesh.h"
#include "kx/model/model.h"
#include "kx/export/urdf.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/prctl.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

namespace kx::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr int kExitOk = 0;
constexpr int kExitSomeFailed = 4;
constexpr int kExitInterrupted = 130;

constexpr const char* kWorkerCommand = "batch-worker";
constexpr const char* kModelStem = "model";
constexpr const char* kTempPrefix = ".kinex-tmp-";  // write_file_atomic's temporary names
constexpr std::size_t kKeepStderr = 64 * 1024;     // the tail of a worker's stderr that is kept

const std::vector<std::string> kColumns = {"assembly", "status",  "parts",       "links",     "joints",
                                           "revolute", "prismatic", "cylindrical", "other",     "needs_check",
                                           "worst_rms", "seconds",  "error"};

// ---- counts of a model ------------------------------------------------------------------------------

struct Counts {
  long parts = 0, links = 0, joints = 0, revolute = 0, prismatic = 0, cylindrical = 0, other = 0, needs_check = 0;
  std::optional<double> worst_rms;  ///< largest joint RMS residual; none without joints
};

Counts counts_of(const Model& m) {
  Counts c;
  c.parts = static_cast<long>(m.parts.size());
  c.links = static_cast<long>(m.links.size());
  c.joints = static_cast<long>(m.joints.size());
  for (const ModelJoint& j : m.joints) {
    if (j.type == JointType::Revolute) ++c.revolute;
    else if (j.type == JointType::Prismatic) ++c.prismatic;
    else if (j.type == JointType::Cylindrical) ++c.cylindrical;
    else ++c.other;
    if (j.needs_check) ++c.needs_check;
    if (std::isfinite(j.rms)) c.worst_rms = std::max(c.worst_rms.value_or(j.rms), j.rms);
  }
  return c;
}

nlohmann::ordered_json counts_json(const Counts& c) {
  nlohmann::ordered_json j;
  j["parts"] = c.parts;
  j["links"] = c.links;
  j["joints"] = c.joints;
  j["revolute"] = c.revolute;
  j["prismatic"] = c.prismatic;
  j["cylindrical"] = c.cylindrical;
  j["other"] = c.other;
  j["needs_check"] = c.needs_check;
  j["worst_rms"] = c.worst_rms ? nlohmann::ordered_json(*c.worst_rms) : nlohmann::ordered_json(nullptr);
  return j;
}

std::optional<Counts> counts_from_json(const nlohmann::json& j) {
  if (!j.is_object()) return std::nullopt;
  Counts c;
  const std::pair<const char*, long*> fields[] = {{"parts", &c.parts},         {"links", &c.links},
                                                  {"joints", &c.joints},       {"revolute", &c.revolute},
                                                  {"prismatic", &c.prismatic}, {"cylindrical", &c.cylindrical},
                                                  {"other", &c.other},         {"needs_check", &c.needs_check}};
  for (const auto& [key, value] : fields) {
    const auto it = j.find(key);
    if (it == j.end() || !it->is_number_integer()) return std::nullopt;
    *value = it->get<long>();
  }
  const auto rms = j.find("worst_rms");
  if (rms != j.end() && rms->is_number()) c.worst_rms = rms->get<double>();
  return c;
}

// ---- small helpers ----------------------------------------------------------------------------------

std::string lower(std::string s) {
  for (char& ch : s) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return s;
}

std::string join(const std::vector<std::string>& v, char sep) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? std::string(1, sep) : std::string()) + v[i];
  return s;
}

std::optional<std::string> slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) return std::nullopt;
  return s.str();
}

std::string format_number(const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

std::string format_duration(double secs) {
  const long s = static_cast<long>(std::llround(std::max(0.0, secs)));
  char buf[32];
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  else std::snprintf(buf, sizeof buf, "%ld:%02ld", s / 60, s % 60);
  return buf;
}


/// The formats in a fixed order (json, then urdf), each once.
std::vector<std::string> normalised_formats(const std::vector<std::string>& formats) {
  std::vector<std::string> out;
  for (const char* f : {"json", "urdf"})
    if (std::find(formats.begin(), formats.end(), f) != formats.end()) out.emplace_back(f);
  for (const std::string& f : formats)
    if (f != "json" && f != "urdf") throw UsageError("--format " + f + ": expected json, urdf or json,urdf");
  if (out.empty()) out.emplace_back("json");
  return out;
}

// ---- shards, inputs and names -----------------------------------------------------------------------

/// Empty when s is a valid K/N; else the message.
std::string shard_error(const std::string& s) {
  const std::string msg = "'" + s + "' is not K/N with 1 <= K <= N (for example 2/8)";
  const std::size_t slash = s.find('/');
  if (slash == std::string::npos) return msg;
  auto number = [](const std::string& t) -> long {
    if (t.empty() || t.size() > 9) return -1;
    for (char ch : t)
      if (ch < '0' || ch > '9') return -1;
    return std::stol(t);
  };
  const long k = number(s.substr(0, slash)), n = number(s.substr(slash + 1));
  if (k < 1 || n < 1 || k > n) return msg;
  return {};
}

std::pair<long, long> parse_shard(const std::string& s) {
  if (const std::string e = shard_error(s); !e.empty()) throw UsageError("--shard: " + e);
  const std::size_t slash = s.find('/');
  return {std::stol(s.substr(0, slash)), std::stol(s.substr(slash + 1))};
}

fs::path comparable(const fs::path& p) {
  std::error_code ec;
  fs::path c = fs::weakly_canonical(fs::absolute(p, ec), ec);
  return ec ? p.lexically_normal() : c;
}

/// The output folder name of an input: its base name (a file's without its extension), made safe.
std::string base_name(const std::string& input) {
  std::string s = input;
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  fs::path p(s);
  std::string name = p.filename().string();
  if (name.empty() || name == "." || name == "..") name = comparable(p).filename().string();
  std::error_code ec;
  std::string ext = p.extension().string();
  for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (!fs::is_directory(p, ec) && (is_mesh_file(p.string()) || is_step_file(p.string()) || ext == ".pcd") && !p.stem().empty())
    name = p.stem().string();
  return safe_file_name(name);
}

std::vector<std::string> entries_of(const std::string& dir, const std::string& out) {
  std::error_code ec;
  const fs::file_status st = fs::status(dir, ec);
  if (!fs::exists(st)) throw InputError(dir + ": no such folder (--each)");
  if (!fs::is_directory(st)) throw InputError(dir + ": not a folder (--each)");
  const fs::path out_c = comparable(out);
  std::vector<std::string> v;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path p = fs::path(dir) / it->path().filename();
    if (comparable(p) == out_c) continue;  // the output folder inside the input folder
    v.push_back(p.string());
  }
  if (ec) throw InputError(dir + ": cannot list folder (" + ec.message() + ")");
  return v;
}

// ---- outputs ----------------------------------------------------------------------------------------

fs::path model_path(const fs::path& dir, const std::string& format) { return dir / (std::string(kModelStem) + "." + format); }
fs::path meshes_dir(const fs::path& dir) { return dir / (std::string(kModelStem) + "_meshes"); }

/// True when every format's model file is present and valid: a kinex-model/1 of this input, a URDF
/// whose meshes all exist. Fills counts from the JSON when there is one.
bool complete_output(const fs::path& dir, const std::vector<std::string>& formats, const std::string& input,
                     std::optional<Counts>& counts) {
  for (const std::string& f : formats) {
    const fs::path file = model_path(dir, f);
    std::error_code ec;
    if (!fs::is_regular_file(file, ec)) return false;
    const std::optional<std::string> text = slurp(file);
    if (!text) return false;
    if (f == "json") {
      try {
        const Model m = model_from_json(*text, file.string());
        if (!m.source.empty() && comparable(m.source) != comparable(input)) return false;
        counts = counts_of(m);
      } catch (...) {
        return false;
      }
    } else {
      if (text->find("</robot>") == std::string::npos) return false;
      const std::string key = "filename=\"";
      for (std::size_t at = text->find(key); at != std::string::npos; at = text->find(key, at)) {
        at += key.size();
        const std::size_t end = text->find('"', at);
        if (end == std::string::npos) return false;
        if (!fs::is_regular_file(dir / text->substr(at, end - at), ec)) return false;
      }
    }
  }
  return true;
}

void remove_temporaries(const fs::path& dir) {
  for (const fs::path& d : {dir, meshes_dir(dir)}) {
    std::error_code ec;
    for (fs::directory_iterator it(d, ec), end; !ec && it != end; it.increment(ec))
      if (it->path().filename().string().rfind(kTempPrefix, 0) == 0) {
        std::error_code rm;
        fs::remove(it->path(), rm);
      }
  }
}

/// Removes what a batch killed outright left of its own summaries in OUT: temporaries of `summary.csv` and
/// `summary.json` whose writer (the process id in the temporary's name) no longer runs.
void remove_stale_summary_temporaries(const fs::path& out) {
  std::error_code ec;
  for (fs::directory_iterator it(out, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string f = it->path().filename().string();
    if (f.rfind(kTempPrefix, 0) != 0) continue;
    const bool summary = f.size() > 12 && (f.compare(f.size() - 12, 12, "-summary.csv") == 0 ||
                                           (f.size() > 13 && f.compare(f.size() - 13, 13, "-summary.json") == 0));
    if (!summary) continue;
    const std::string rest = f.substr(std::char_traits<char>::length(kTempPrefix));
    char* stop = nullptr;
    const long pid = std::strtol(rest.c_str(), &stop, 10);
    if (pid <= 0 || stop == rest.c_str() || *stop != '-') continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // its writer still runs
    std::error_code rm;
    fs::remove(it->path(), rm);
  }
}

/// Removes the URDF mesh folder of a worker that did not finish its URDF (a worker killed between its
/// meshes and its URDF leaves whole meshes that no URDF names).
void remove_orphan_meshes(const fs::path& dir) {
  std::error_code ec;
  if (fs::exists(model_path(dir, "urdf"), ec) || !fs::is_directory(meshes_dir(dir), ec)) return;
  fs::remove_all(meshes_dir(dir), ec);
}

// ---- rows and summaries -----------------------------------------------------------------------------

struct Row {
  std::string input, name, status, error;
  std::optional<Counts> counts;
  double seconds = 0;
  bool done = false;
};

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

std::string summary_csv(const std::vector<Row>& rows) {
  std::string s = join(kColumns, ',') + "\n";
  for (const Row& r : rows) {
    if (!r.done) continue;
    std::vector<std::string> f{r.name, r.status};
    if (r.counts) {
      const Counts& c = *r.counts;
      for (long v : {c.parts, c.links, c.joints, c.revolute, c.prismatic, c.cylindrical, c.other, c.needs_check})
        f.push_back(std::to_string(v));
      f.push_back(c.worst_rms ? format_number("%.3g", *c.worst_rms) : std::string());
    } else {
      f.insert(f.end(), 9, std::string());
    }
    f.push_back(format_number("%.2f", r.seconds));
    f.push_back(r.error);
    for (std::string& x : f) x = csv_field(x);
    s += join(f, ',') + "\n";
  }
  return s;
}

std::string summary_json(const std::vector<Row>& rows) {
  nlohmann::ordered_json a = nlohmann::ordered_json::array();
  for (const Row& r : rows) {
    if (!r.done) continue;
    nlohmann::ordered_json j;
    j["assembly"] = r.name;
    j["status"] = r.status;
    const nlohmann::ordered_json c = r.counts ? counts_json(*r.counts) : nlohmann::ordered_json();
    for (std::size_t k = 2; k + 2 < kColumns.size(); ++k)
      j[kColumns[k]] = r.counts ? c[kColumns[k]] : nlohmann::ordered_json(nullptr);
    j["seconds"] = std::round(r.seconds * 1000) / 1000;
    j["error"] = r.error.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(r.error);
    a.push_back(std::move(j));
  }
  return a.dump(2) + "\n";
}

/// Counts of the rows of an earlier summary.json in OUT that finished with a model (for URDF-only
/// outputs, whose counts cannot be read back from the model file).
std::map<std::string, Counts> earlier_counts(const fs::path& out) {
  std::map<std::string, Counts> m;
  const std::optional<std::string> text = slurp(out / "summary.json");
  if (!text) return m;
  const nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (!j.is_array()) return m;
  for (const auto& row : j) {
    if (!row.is_object() || !row.contains("assembly") || !row["assembly"].is_string()) continue;
    const std::string status = row.value("status", "");
    if (status != "ok" && status != "skipped") continue;
    if (auto c = counts_from_json(row)) m[row["assembly"].get<std::string>()] = *c;
  }
  return m;
}

/// The line of a worker's stderr that says what went wrong: its last "kinex: ..." line (without
/// "kinex: error: "), else (unless only_kinex) its last non-empty line.
std::string error_line(const std::string& err, bool only_kinex) {
  std::vector<std::string> lines;
  std::istringstream in(err);
  for (std::string l; std::getline(in, l);) {
    while (!l.empty() && (l.back() == '\r' || l.back() == ' ')) l.pop_back();
    if (!l.empty()) lines.push_back(l);
  }
  for (auto it = lines.rbegin(); it != lines.rend(); ++it) {
    for (const char* prefix : {"kinex: error: ", "kinex: "})
      if (it->rfind(prefix, 0) == 0) return it->substr(std::strlen(prefix));
  }
  return lines.empty() || only_kinex ? std::string() : lines.back();
}

// ---- signals ----------------------------------------------------------------------------------------

volatile sig_atomic_t g_stop = 0;

extern "C" void on_stop(int sig) { g_stop = sig; }
extern "C" void on_child(int) {}

class SignalScope {
 public:
  SignalScope() {
    struct sigaction sa {};
    sigemptyset(&sa.sa_mask);
    sa.sa_handler = on_stop;
    for (int i = 0; i < 3; ++i) sigaction(kStops[i], &sa, &old_[i]);
    sa.sa_handler = on_child;
    sa.sa_flags = SA_NOCLDSTOP;
    sigaction(SIGCHLD, &sa, &old_[3]);
  }
  ~SignalScope() {
    for (int i = 0; i < 3; ++i) sigaction(kStops[i], &old_[i], nullptr);
    sigaction(SIGCHLD, &old_[3], nullptr);
  }
  SignalScope(const SignalScope&) = delete;
  SignalScope& operator=(const SignalScope&) = delete;

 private:
  static constexpr int kStops[3] = {SIGINT, SIGTERM, SIGHUP};
  struct sigaction old_[4];
};

// ---- progress ---------------------------------------------------------------------------------------

class Progress {
 public:
  Progress(bool quiet, std::size_t total) : quiet_(quiet), tty_(!quiet && ::isatty(STDERR_FILENO)), total_(total) {}

  void row_done(const Row& r) {
    ++done_;
    if (r.status == "skipped") ++skipped_;
    else ++processed_;
    if (r.status == "failed" || r.status == "timeout") ++failures_;
    if (quiet_) return;
    std::string line = r.status + std::string(r.status.size() < 7 ? 7 - r.status.size() : 0, ' ') + " " + r.name + " " +
                       format_number("%.2f", r.seconds) + " s";
    if (!r.error.empty()) line += ": " + r.error;
    if (tty_) {
      if (r.status == "failed" || r.status == "timeout") {
        clear_bar();
        std::fprintf(stderr, "%s\n", line.c_str());
      }
      draw(true);
    } else {
      std::fprintf(stderr, "%s\n", line.c_str());
    }
  }

  void tick() {
    if (tty_) draw(false);
  }

  void finish(const std::string& last_line) {
    if (quiet_) return;
    if (tty_) {
      draw(true);
      std::fputc('\n', stderr);
    }
    std::fprintf(stderr, "%s\n", last_line.c_str());
  }

 private:
  void clear_bar() {
    if (drawn_) std::fputs("\r\033[K", stderr);
    drawn_ = false;
  }

  void draw(bool now) {
    const auto t = Clock::now();
    if (!now && drawn_ && t - last_ < std::chrono::milliseconds(200)) return;
    last_ = t;
    const double elapsed = std::chrono::duration<double>(t - start_).count();
    const double rate = elapsed > 0 ? static_cast<double>(processed_) / elapsed : 0;
    const std::size_t left = total_ - done_;
    constexpr int kWidth = 24;
    const int filled = total_ ? static_cast<int>(kWidth * static_cast<double>(done_) / static_cast<double>(total_)) : kWidth;
    std::string s = "[" + std::string(static_cast<std::size_t>(filled), '#') + std::string(static_cast<std::size_t>(kWidth - filled), '.') +
                    "] " + std::to_string(done_) + "/" + std::to_string(total_);
    s += ", " + std::to_string(failures_) + " failed";
    if (skipped_) s += ", " + std::to_string(skipped_) + " skipped";
    s += ", " + format_number("%.2f", rate) + "/s";
    s += ", " + (left == 0 ? std::string("0:00") : rate > 0 ? format_duration(static_cast<double>(left) / rate) : std::string("--:--")) + " left";
    struct winsize ws {};
    if (::ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 1 && s.size() >= ws.ws_col) s.resize(ws.ws_col - 1u);
    std::fprintf(stderr, "\r\033[K%s", s.c_str());
    std::fflush(stderr);
    drawn_ = true;
  }

  bool quiet_, tty_;
  std::size_t total_, done_ = 0, processed_ = 0, skipped_ = 0, failures_ = 0;
  Clock::time_point start_ = Clock::now(), last_{};
  bool drawn_ = false;
};

// ---- workers ----------------------------------------------------------------------------------------

struct Worker {
  std::size_t row = 0;
  pid_t pid = -1;
  int fd_out = -1, fd_err = -1;
  std::string out, err;
  Clock::time_point start;
  bool timed_out = false, created_dir = false;
};

void close_fd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

/// Reads what is available on fd into buf; closes fd at end of file or on error.
void drain(int& fd, std::string& buf, std::size_t keep) {
  char chunk[8192];
  while (fd >= 0) {
    const ssize_t n = ::read(fd, chunk, sizeof chunk);
    if (n > 0) {
      buf.append(chunk, static_cast<std::size_t>(n));
      if (keep && buf.size() > 2 * keep) buf.erase(0, buf.size() - keep);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      return;
    } else {
      close_fd(fd);
    }
  }
}

std::vector<std::string> worker_argv(const Row& r, const fs::path& dir, const std::vector<std::string>& formats,
                                     const ExtractOptionsArgs& x) {
  std::vector<std::string> v{"kinex", kWorkerCommand, "--dir", dir.string(), "--format", join(formats, ','),
                             "--units", x.units, "--backend", x.backend};
  if (x.tolerance > 0) {
    v.emplace_back("--tolerance");
    v.push_back(format_number("%.17g", x.tolerance));
  }
  if (!x.base.empty()) {
    v.emplace_back("--base");
    v.push_back(join(x.base, ','));
  }
  v.emplace_back("--");
  v.push_back(r.input);
  return v;
}

/// Starts the worker of a row; false (with the row's error set) when it cannot be started.
bool spawn(Worker& w, Row& r, const std::vector<std::string>& args) {
  int po[2], pe[2];
  if (::pipe2(po, O_CLOEXEC) != 0) {
    r.error = std::string("cannot start a worker: pipe: ") + std::strerror(errno);
    return false;
  }
  if (::pipe2(pe, O_CLOEXEC) != 0) {
    r.error = std::string("cannot start a worker: pipe: ") + std::strerror(errno);
    ::close(po[0]);
    ::close(po[1]);
    return false;
  }
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setpgid(0, 0);
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(127);
    const int null_fd = ::open("/dev/null", O_RDONLY);
    if (null_fd >= 0) ::dup2(null_fd, STDIN_FILENO);
    ::dup2(po[1], STDOUT_FILENO);
    ::dup2(pe[1], STDERR_FILENO);
    ::execv("/proc/self/exe", argv.data());
    static const char msg[] = "kinex: cannot run: cannot start the worker (exec /proc/self/exe failed)\n";
    [[maybe_unused]] const ssize_t n = ::write(STDERR_FILENO, msg, sizeof msg - 1);
    ::_exit(127);
  }
  const int fork_errno = errno;
  ::close(po[1]);
  ::close(pe[1]);
  if (pid < 0) {
    ::close(po[0]);
    ::close(pe[0]);
    r.error = std::string("cannot start a worker: fork: ") + std::strerror(fork_errno);
    return false;
  }
  ::setpgid(pid, pid);  // also done in the child; whichever runs first
  for (int fd : {po[0], pe[0]}) ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
  w.pid = pid;
  w.fd_out = po[0];
  w.fd_err = pe[0];
  w.start = Clock::now();
  return true;
}

/// True when the worker has exited (not yet reaped).
bool has_exited(pid_t pid) {
  siginfo_t info{};
  return ::waitid(P_PID, static_cast<id_t>(pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == pid;
}

int reap(pid_t pid) {
  int st = 0;
  while (::waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  return st;
}

/// The row of a worker that has exited with status st.
void settle(Row& r, Worker& w, int st, const fs::path& dir, const std::vector<std::string>& formats, double limit) {
  r.seconds = std::chrono::duration<double>(Clock::now() - w.start).count();
  if (w.timed_out) {
    r.status = "timeout";
    r.error = "killed after " + format_number("%g", limit) + " s (--timeout " + format_number("%g", limit) + ")";
  } else if (WIFEXITED(st) && WEXITSTATUS(st) == 0) {
    std::optional<Counts> from_file;
    if (!complete_output(dir, formats, r.input, from_file)) {
      r.status = "failed";
      r.error = "the worker ended without writing " + model_path(dir, formats.back()).string();
    } else {
      r.status = "ok";
      const std::size_t nl = w.out.find_last_of('\n', w.out.size() > 1 ? w.out.size() - 2 : 0);
      const std::string last = w.out.substr(nl == std::string::npos ? 0 : nl + 1);
      r.counts = counts_from_json(nlohmann::json::parse(last, nullptr, false));
      if (!r.counts) r.counts = from_file;
    }
  } else {
    r.status = "failed";
    const std::string line = error_line(w.err, WIFSIGNALED(st));
    if (WIFSIGNALED(st)) {
      r.error = "crashed (signal " + std::to_string(WTERMSIG(st)) + ", " + ::strsignal(WTERMSIG(st)) + ")";
      if (!line.empty()) r.error += ": " + line;
    } else {
      r.error = line.empty() ? "exit code " + std::to_string(WEXITSTATUS(st)) : line;
    }
  }
  if (r.status != "ok") {
    remove_temporaries(dir);
    remove_orphan_meshes(dir);
    if (w.created_dir) {
      std::error_code ec;
      fs::remove(dir, ec);  // only when empty
    }
  }
  r.done = true;
}

void write_summaries(const fs::path& out, const std::vector<Row>& rows) {
  write_file_atomic((out / "summary.csv").string(), summary_csv(rows));
  write_file_atomic((out / "summary.json").string(), summary_json(rows));
}

void add_extract_options(CLI::App* sub, ExtractOptionsArgs& x) {
  sub->add_option("--units", x.units, "unit of the input's coordinates")->check(CLI::IsMember({"mm", "m", "in"}));
  sub->add_option("--tolerance", x.tolerance, "contact tolerance in model units (default 2e-4 x bounding-box diagonal)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--base", x.base, "parts that stay put (comma-separated)")->delimiter(',');
  sub->add_option("--backend", x.backend, "triangle tests on auto|opencl|cpu")->check(CLI::IsMember({"auto", "opencl", "cpu"}));
}

}  // namespace

CLI::App* add_batch_subcommand(CLI::App& app, BatchArgs& a) {
  auto* sub = app.add_subcommand("batch", "Extract many assemblies, one worker process each, resumably; write summary.csv/.json");
  sub->add_option("INPUT", a.inputs, "assemblies: folders of part files or multi-object OBJ files");
  sub->add_option("-o,--out", a.out, "output folder: OUT/<name>/model.<format>, summary.csv, summary.json")->required();
  sub->add_option("--each", a.each, "take every entry of this folder as one assembly");
  sub->add_option("--jobs", a.jobs, "assemblies at a time (default: the number of cores)")->check(CLI::Range(1, 4096));
  sub->add_option("--format", a.formats, "json, urdf or json,urdf (default json)")
      ->delimiter(',')
      ->check(CLI::IsMember({"json", "urdf"}));
  sub->add_option("--shard", a.shard, "K/N: every N-th input of the sorted list, from the K-th")
      ->check(CLI::Validator([](std::string& s) { return shard_error(s); }, "K/N"));
  sub->add_flag("--force", a.force, "redo assemblies whose outputs are already complete");
  sub->add_option("--timeout", a.timeout, "seconds per assembly before its worker is killed (default 600; 0: no limit)")
      ->check(CLI::Validator(
          [](std::string& s) {
            double v = -1;
            return CLI::detail::lexical_cast(s, v) && v >= 0 && std::isfinite(v) ? std::string()
                                                                                 : "'" + s + "' is not 0 (no limit) or a number of seconds";
          },
          "SECONDS"));
  sub->add_flag("-q,--quiet", a.quiet, "no progress bar or log lines on stderr");
  add_extract_options(sub, a.extract);
  return sub;
}

CLI::App* add_worker_subcommand(CLI::App& app, WorkerArgs& w) {
  auto* sub = app.add_subcommand(kWorkerCommand, "");
  sub->group("");  // internal: how batch runs one assembly
  sub->add_option("INPUT", w.input)->required();
  sub->add_option("--dir", w.dir)->required();
  sub->add_option("--format", w.formats)->delimiter(',')->check(CLI::IsMember({"json", "urdf"}));
  add_extract_options(sub, w.extract);
  return sub;
}

int run_worker(const WorkerArgs& w) {
  const auto t0 = Clock::now();
  const std::vector<std::string> formats = normalised_formats(w.formats);
  const gpu::Backend backend = gpu::parse_backend(w.extract.backend);
  fit::ExtractOptions opt;
  opt.tolerance = w.extract.tolerance;
  opt.base = w.extract.base;
  opt.backend = backend;
  const bool urdf = std::find(formats.begin(), formats.end(), "urdf") != formats.end();
  const Extracted ext = extract_input(w.input, w.extract.units, opt, urdf);
  const fit::ExtractResult& r = ext.result;
  const Assembly& a = ext.mesh;
  const fs::path dir(w.dir);
  // The URDF first: it is the one that can refuse a model; a JSON beside a missing URDF is redone on resume.
  if (std::find(formats.begin(), formats.end(), "urdf") != formats.end()) {
    const UrdfResult u = write_urdf(r.model, a, model_path(dir, "urdf").string());
    for (const auto& s : u.warnings) std::cerr << "warning: " << s << "\n";
  }
  if (std::find(formats.begin(), formats.end(), "json") != formats.end())
    write_file_atomic(model_path(dir, "json").string(), to_json(r.model));
  std::cout << counts_json(counts_of(r.model)).dump() << std::endl;
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  std::fprintf(stderr, "%zu joints, %zu links; tolerance %.6g %s; backend %s; %.3f s\n", r.model.joints.size(), r.model.links.size(),
               r.model.tolerance, r.model.units.c_str(), r.backend.c_str(), secs);
  return kExitOk;
}

int run_batch(const BatchArgs& a) {
  const auto t0 = Clock::now();
  if (a.inputs.empty() && a.each.empty()) throw UsageError("batch: give INPUT... or --each DIR");
  if (a.out.empty()) throw UsageError("batch: --out DIR is required");
  if (a.timeout < 0 || !std::isfinite(a.timeout)) throw UsageError("--timeout must be 0 or a positive number of seconds");
  const std::vector<std::string> formats = normalised_formats(a.formats);
  const auto [shard_k, shard_n] = a.shard.empty() ? std::pair<long, long>{1, 1} : parse_shard(a.shard);
  const std::size_t jobs = a.jobs > 0 ? static_cast<std::size_t>(a.jobs) : hardware_threads();

  // Inputs in sorted path order; names over the whole list, so an assembly keeps its folder in every shard.
  std::vector<std::string> inputs = a.inputs;
  if (!a.each.empty()) {
    std::vector<std::string> e = entries_of(a.each, a.out);
    inputs.insert(inputs.end(), e.begin(), e.end());
  }
  std::sort(inputs.begin(), inputs.end());
  std::set<std::string> taken{"summary.csv", "summary.json"};  // compared case-insensitively
  std::vector<Row> rows;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const std::string base = base_name(inputs[i]);
    std::string name = base;
    for (int k = 2; taken.count(lower(name)); ++k) name = base + "_" + std::to_string(k);
    taken.insert(lower(name));
    if (static_cast<long>(i % static_cast<std::size_t>(shard_n)) == shard_k - 1) rows.push_back(Row{inputs[i], name, {}, {}, {}, 0, false});
  }

  const fs::path out(a.out);
  std::error_code ec;
  fs::create_directories(out, ec);
  std::error_code is_dir;
  if (!fs::is_directory(out, is_dir)) throw InputError(a.out + ": cannot create the output folder" + (ec ? " (" + ec.message() + ")" : ""));
  const std::map<std::string, Counts> earlier = earlier_counts(out);
  remove_stale_summary_temporaries(out);

  SignalScope signals;
  g_stop = 0;
  Progress progress(a.quiet, rows.size());
  std::vector<Worker> running;
  std::size_t next = 0;
  auto last_write = Clock::now();
  bool dirty = true;

  auto finish_row = [&](Row& r) {
    r.done = true;
    dirty = true;
    progress.row_done(r);
  };

  // Rows that need no worker settle at once (skipped, missing input, unusable output folder).
  auto start = [&](std::size_t i) {
    Row& r = rows[i];
    const fs::path dir = out / r.name;
    std::optional<Counts> counts;
    if (!a.force && complete_output(dir, formats, r.input, counts)) {
      r.status = "skipped";
      if (!counts) {
        const auto it = earlier.find(r.name);
        if (it != earlier.end()) counts = it->second;
      }
      r.counts = counts;
      return finish_row(r);
    }
    std::error_code e;
    if (!fs::exists(r.input, e)) {
      r.status = "failed";
      r.error = r.input + ": no such file or folder";
      return finish_row(r);
    }
    Worker w;
    w.row = i;
    const fs::file_status st = fs::symlink_status(dir, e);
    if (fs::is_symlink(st) || (fs::exists(st) && !fs::is_directory(st))) {
      r.status = "failed";
      r.error = dir.string() + ": exists and is not a folder";
      return finish_row(r);
    }
    // What a batch killed outright (SIGKILL, a lost node) left of this row: its workers' temporaries and
    // meshes without their URDF.
    remove_temporaries(dir);
    remove_orphan_meshes(dir);
    w.created_dir = fs::create_directory(dir, e);
    if (e) {
      r.status = "failed";
      r.error = dir.string() + ": cannot create folder (" + e.message() + ")";
      return finish_row(r);
    }
    if (!spawn(w, r, worker_argv(r, dir, formats, a.extract))) {
      r.status = "failed";
      if (w.created_dir) fs::remove(dir, e);
      return finish_row(r);
    }
    running.push_back(std::move(w));
  };

  // Stops every running worker and removes what it had begun: on an interrupt, and before an error (such
  // as a full disk under the summaries) leaves this function.
  auto stop_workers = [&] {
    for (Worker& w : running) {
      ::kill(-w.pid, SIGKILL);
      reap(w.pid);
      close_fd(w.fd_out);
      close_fd(w.fd_err);
      const fs::path dir = out / rows[w.row].name;
      remove_temporaries(dir);
      remove_orphan_meshes(dir);
      std::error_code e;
      if (w.created_dir) fs::remove(dir, e);
    }
    running.clear();
  };

  try {
    while (!g_stop) {
      while (!g_stop && running.size() < jobs && next < rows.size()) start(next++);
      if (running.empty() && next >= rows.size()) break;

      const auto now = Clock::now();
      int wait_ms = 200;
      if (a.timeout > 0)
        for (const Worker& w : running) {
          const double left = a.timeout - std::chrono::duration<double>(now - w.start).count();
          wait_ms = std::clamp(static_cast<int>(std::ceil(left * 1000)), 0, wait_ms);
        }
      std::vector<pollfd> fds;
      for (const Worker& w : running)
        for (int fd : {w.fd_out, w.fd_err})
          if (fd >= 0) fds.push_back(pollfd{fd, POLLIN, 0});
      ::poll(fds.data(), fds.size(), wait_ms);
      for (Worker& w : running) {
        drain(w.fd_out, w.out, 0);
        drain(w.fd_err, w.err, kKeepStderr);
      }

      const auto t = Clock::now();
      for (Worker& w : running)
        if (!w.timed_out && a.timeout > 0 && std::chrono::duration<double>(t - w.start).count() >= a.timeout) {
          ::kill(-w.pid, SIGKILL);
          w.timed_out = true;
        }
      for (auto it = running.begin(); it != running.end();) {
        if (!has_exited(it->pid)) {
          ++it;
          continue;
        }
        ::kill(-it->pid, SIGKILL);  // anything the worker left running in its group
        const int st = reap(it->pid);
        drain(it->fd_out, it->out, 0);
        drain(it->fd_err, it->err, kKeepStderr);
        close_fd(it->fd_out);
        close_fd(it->fd_err);
        Row& r = rows[it->row];
        settle(r, *it, st, out / r.name, formats, a.timeout);
        finish_row(r);
        it = running.erase(it);
      }
      progress.tick();
      if (dirty && Clock::now() - last_write >= std::chrono::milliseconds(250)) {
        write_summaries(out, rows);
        last_write = Clock::now();
        dirty = false;
      }
    }
  } catch (...) {
    stop_workers();
    throw;
  }

  const bool interrupted = g_stop != 0;
  stop_workers();
  write_summaries(out, rows);

  std::size_t n_ok = 0, n_skipped = 0, n_failed = 0, n_timeout = 0, n_done = 0;
  for (const Row& r : rows) {
    if (!r.done) continue;
    ++n_done;
    if (r.status == "ok") ++n_ok;
    else if (r.status == "skipped") ++n_skipped;
    else if (r.status == "timeout") ++n_timeout;
    else ++n_failed;
  }
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  const std::string summary = (out / "summary.csv").string();
  if (interrupted) {
    progress.finish("batch: interrupted (" + std::string(::strsignal(g_stop)) + "); " + std::to_string(n_done) + " of " +
                    std::to_string(rows.size()) + " assemblies finished; summary in " + summary);
    return kExitInterrupted;
  }
  progress.finish("batch: " + std::to_string(rows.size()) + (rows.size() == 1 ? " assembly: " : " assemblies: ") + std::to_string(n_ok) + " ok, " +
                  std::to_string(n_skipped) + " skipped, " + std::to_string(n_failed) + " failed, " + std::to_string(n_timeout) +
                  " timed out; " + format_number("%.1f", secs) + " s; summary in " + summary);
  return n_failed + n_timeout ? kExitSomeFailed : kExitOk;
}

}  // namespace kx::cli
