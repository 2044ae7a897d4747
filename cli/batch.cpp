// kinex batch: each assembly runs in a child process (this binary's hidden worker subcommand), so a
// failing or crashing assembly never stops the others; a time limit kills the child's process group.
#include "batch.h"

#include "input.h"

#include "kx/core/parallel.h"
#include "kx/fit/extract.h"
#include "kx/gpu/contacts.h"
#include "kx/mesh/io.h"
#include "kx/core/assembly.h"
#include "kx/model/model.h"
#include "kx/export/html.h"
#include "kx/export/mjcf.h"
#include "kx/export/sdf.h"
#include "kx/export/urdf.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdint>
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

// ---- summary files ----------------------------------------------------------------------------------

constexpr const char* kShardPrefix = "summary.shard-";  // summary.shard-K-of-N.csv, .json, .run.json
constexpr const char* kRecordSuffix = ".run.json";
constexpr const char* kRunFormat = "kinex-batch-run/1";

/// The files of a batch's summaries in OUT: summary.csv and summary.json for a whole run (no --shard, or
/// 1/1); for shard K of N > 1, summary.shard-K-of-N.csv and .json and the record of the run the shard
/// belongs to (.run.json), so that the shards of one run can share OUT and be merged.
struct SummaryNames {
  std::string csv, json, record;
  std::vector<std::string> all() const {
    std::vector<std::string> v{csv, json};
    if (!record.empty()) v.push_back(record);
    return v;
  }
};

SummaryNames summary_names(long k, long n) {
  if (n <= 1) return {"summary.csv", "summary.json", ""};
  std::string stem = kShardPrefix;
  stem.append(std::to_string(k)).append("-of-").append(std::to_string(n));
  return {stem + ".csv", stem + ".json", stem + kRecordSuffix};
}

/// True for a (lower-case) name an assembly's output folder must not take: a summary's, of any shard
/// (summary.shard-K-of-N.csv, .json or .run.json, K and N digits).
bool reserved_name(const std::string& lowered) {
  if (lowered == "summary.csv" || lowered == "summary.json") return true;
  if (lowered.rfind(kShardPrefix, 0) != 0) return false;
  std::size_t i = std::char_traits<char>::length(kShardPrefix);
  auto digits = [&] {
    const std::size_t from = i;
    while (i < lowered.size() && lowered[i] >= '0' && lowered[i] <= '9') ++i;
    return i > from;
  };
  if (!digits() || lowered.compare(i, 4, "-of-") != 0) return false;
  i += 4;
  if (!digits()) return false;
  const std::string rest = lowered.substr(i);
  return rest == ".csv" || rest == ".json" || rest == kRecordSuffix;
}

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


constexpr std::initializer_list<const char*> kFormats = {"json", "urdf", "mjcf", "sdf", "html"};

/// The formats in a fixed order (json, urdf, mjcf, sdf, html), each once.
std::vector<std::string> normalised_formats(const std::vector<std::string>& formats) {
  std::vector<std::string> out;
  for (const char* f : kFormats)
    if (std::find(formats.begin(), formats.end(), f) != formats.end()) out.emplace_back(f);
  for (const std::string& f : formats)
    if (std::find(kFormats.begin(), kFormats.end(), f) == kFormats.end())
      throw UsageError("--format " + f + ": expected a comma-separated list of json, urdf, mjcf, sdf, html");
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
  if (!fs::is_directory(p, ec) && input::is_assembly_file(p.string()) && !p.stem().empty())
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

/// DIR/model.<extension>: the format's name, but .xml for MJCF (what MuJoCo's tools expect).
fs::path model_path(const fs::path& dir, const std::string& format) {
  return dir / (std::string(kModelStem) + "." + (format == "mjcf" ? std::string("xml") : format));
}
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
      // Whole (its closing tag present) and every mesh it names present.
      const char* end_tag = f == "urdf" ? "</robot>" : f == "mjcf" ? "</mujoco>" : f == "sdf" ? "</sdf>" : "</html>";
      if (text->find(end_tag) == std::string::npos) return false;
      if (f == "html") continue;  // self-contained
      const std::string key = f == "urdf" ? "filename=\"" : f == "mjcf" ? "file=\"" : "<uri>";
      const char close = f == "sdf" ? '<' : '"';
      for (std::size_t at = text->find(key); at != std::string::npos; at = text->find(key, at)) {
        at += key.size();
        const std::size_t end = text->find(close, at);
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

/// Removes what a batch killed outright left of its own summaries in OUT: temporaries of the summary
/// files `names` (write_file_atomic's ".kinex-tmp-<pid>-<random>-<name>") whose writer no longer runs.
/// Only this run's own names: the shards of a run may share OUT from several nodes, where another node's
/// process id says nothing here.
void remove_stale_summary_temporaries(const fs::path& out, const std::vector<std::string>& names) {
  std::error_code ec;
  for (fs::directory_iterator it(out, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string f = it->path().filename().string();
    if (f.rfind(kTempPrefix, 0) != 0) continue;
    const std::string rest = f.substr(std::char_traits<char>::length(kTempPrefix));
    char* stop = nullptr;
    const long pid = std::strtol(rest.c_str(), &stop, 10);
    if (pid <= 0 || stop == rest.c_str() || *stop != '-') continue;
    const char* digits = stop + 1;
    const char* after = digits;
    while (*after >= '0' && *after <= '9') ++after;
    if (after == digits || *after != '-') continue;
    if (std::find(names.begin(), names.end(), std::string(after + 1)) == names.end()) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // its writer still runs
    std::error_code rm;
    fs::remove(it->path(), rm);
  }
}

/// Removes the mesh folder of a worker that did not finish any model that names it (a worker killed
/// between its meshes and its URDF, MJCF or SDF leaves whole meshes that no model names).
void remove_orphan_meshes(const fs::path& dir) {
  std::error_code ec;
  for (const char* f : {"urdf", "mjcf", "sdf"})
    if (fs::exists(model_path(dir, f), ec)) return;
  if (!fs::is_directory(meshes_dir(dir), ec)) return;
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

/// Counts of the rows of an earlier JSON summary (this run's, in OUT) that finished with a model (for
/// URDF-only outputs, whose counts cannot be read back from the model file).
std::map<std::string, Counts> earlier_counts(const fs::path& summary) {
  std::map<std::string, Counts> m;
  const std::optional<std::string> text = slurp(summary);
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
                             "--backend", x.backend};
  if (!x.units.empty()) {
    v.emplace_back("--units");
    v.push_back(x.units);
  }
  if (x.tolerance > 0) {
    v.emplace_back("--tolerance");
    v.push_back(format_number("%.17g", x.tolerance));
  }
  if (x.density != 1000) {
    v.emplace_back("--density");
    v.push_back(format_number("%.17g", x.density));
  }
  if (!x.base.empty()) {
    v.emplace_back("--base");
    v.push_back(join(x.base, ','));
  }
  if (x.keep_fasteners) v.emplace_back("--keep-fasteners");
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

void write_summaries(const fs::path& out, const SummaryNames& names, const std::vector<Row>& rows) {
  write_file_atomic((out / names.csv).string(), summary_csv(rows));
  write_file_atomic((out / names.json).string(), summary_json(rows));
}

// ---- the record of a sharded run --------------------------------------------------------------------

/// FNV-1a, 64 bits, as 16 hex digits: a name for a run's identity, not a secret.
std::string fnv1a64_hex(const std::string& s) {
  std::uint64_t h = 14695981039346656037ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

/// The options that make a run's outputs what they are (not --jobs, --timeout, --force or --quiet).
nlohmann::ordered_json run_options(const std::vector<std::string>& formats, const ExtractOptionsArgs& x) {
  nlohmann::ordered_json o;
  o["format"] = join(formats, ',');
  o["units"] = x.units;
  o["tolerance"] = x.tolerance > 0 ? nlohmann::ordered_json(x.tolerance) : nlohmann::ordered_json(nullptr);
  o["backend"] = x.backend;
  std::vector<std::string> base = x.base;
  std::sort(base.begin(), base.end());
  o["base"] = base;
  o["keep_fasteners"] = x.keep_fasteners;
  o["density"] = x.density;
  return o;
}

/// What a shard writes beside its summaries: which run it belongs to (a hash of the sorted inputs, as
/// absolute paths, the number of shards and the options), which shard it is and its assemblies in order.
std::string run_record(const std::vector<std::string>& sorted_inputs, long k, long n, const nlohmann::ordered_json& options,
                       const std::vector<Row>& rows) {
  std::string list;
  for (const std::string& in : sorted_inputs) list.append(comparable(in).string()).push_back('\n');
  nlohmann::ordered_json id;
  id["inputs"] = sorted_inputs.size();
  id["inputs_hash"] = fnv1a64_hex(list);
  id["shards"] = n;
  id["options"] = options;
  nlohmann::ordered_json j;
  j["format"] = kRunFormat;
  j["run"] = fnv1a64_hex(id.dump());
  j["shard"] = k;
  j["shards"] = n;
  j["inputs"] = id["inputs"];
  j["inputs_hash"] = id["inputs_hash"];
  j["options"] = options;
  j["assemblies"] = nlohmann::ordered_json::array();
  for (const Row& r : rows) j["assemblies"].push_back(r.name);
  return j.dump(2) + "\n";
}

void add_extract_options(CLI::App* sub, ExtractOptionsArgs& x) {
  sub->add_option("--units", x.units, "unit of the input's coordinates")->check(CLI::IsMember({"mm", "m", "in"}));
  sub->add_option("--tolerance", x.tolerance, "contact tolerance in model units (default 2e-4 x bounding-box diagonal)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--base", x.base, "parts that stay put (comma-separated)")->delimiter(',');
  sub->add_option("--backend", x.backend, "triangle tests on auto|opencl|cpu")->check(CLI::IsMember({"auto", "opencl", "cpu"}));
  sub->add_flag("--keep-fasteners", x.keep_fasteners, "read nuts, bolts, screws and washers as the geometry says, not rigid with what they clamp");
  sub->add_option("--density", x.density, "kg/m^3 of every part, for the simulator formats' inertials (default 1000)")
      ->check(CLI::PositiveNumber);
}

}  // namespace

CLI::App* add_batch_subcommand(CLI::App& app, BatchArgs& a) {
  auto* sub = app.add_subcommand("batch", "Extract many assemblies, one worker process each, resumably; write summary.csv/.json");
  sub->add_option("INPUT", a.inputs, "assemblies: folders of part files or multi-object OBJ files");
  sub->add_option("-o,--out", a.out, "output folder: OUT/<name>/model.<format>, summary.csv, summary.json (shards: summary.shard-K-of-N.*)");
  sub->add_option("--each", a.each, "take every entry of this folder as one assembly");
  sub->add_option("--jobs", a.jobs, "assemblies at a time (default: the number of cores)")->check(CLI::Range(1, 4096));
  sub->add_option("--format", a.formats, "comma-separated: json, urdf, mjcf (model.xml), sdf, html (default json)")
      ->delimiter(',')
      ->check(CLI::IsMember({"json", "urdf", "mjcf", "sdf", "html"}));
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
  auto* merge = sub->add_flag("--merge", a.merge,
                              "merge the summaries of one run's shards: INPUTs are the folders holding them, --out "
                              "(default: the one folder) gets summary.csv and summary.json");
  for (CLI::Option* o : sub->get_options())
    if (o != merge && o->get_name() != "INPUT" && o->get_name() != "--out" && o->get_name() != "--quiet" && o->get_name() != "--help")
      merge->excludes(o);
  return sub;
}

CLI::App* add_worker_subcommand(CLI::App& app, WorkerArgs& w) {
  auto* sub = app.add_subcommand(kWorkerCommand, "");
  sub->group("");  // internal: how batch runs one assembly
  sub->add_option("INPUT", w.input)->required();
  sub->add_option("--dir", w.dir)->required();
  sub->add_option("--format", w.formats)->delimiter(',')->check(CLI::IsMember({"json", "urdf", "mjcf", "sdf", "html"}));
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
  opt.keep_fasteners = w.extract.keep_fasteners;
  auto wants = [&](const char* f) { return std::find(formats.begin(), formats.end(), f) != formats.end(); };
  const bool meshes = wants("urdf") || wants("mjcf") || wants("sdf") || wants("html");
  const Extracted ext = extract_input(w.input, {w.extract.units, w.extract.tolerance, backend, meshes}, opt);
  const auto t_write = Clock::now();
  const fit::ExtractResult& r = ext.result;
  const Assembly& a = ext.mesh();
  const fs::path dir(w.dir);
  // The simulator formats first: they are the ones that can refuse a model; a JSON beside a missing one is
  // redone on resume. One robot tree for all of them.
  if (meshes) {
    ExportOptions eo;
    eo.density = w.extract.density;
    const RobotTree tree = build_robot_tree(r.model, a, eo);
    for (const auto& s : tree.warnings) std::cerr << "warning: " << s << "\n";
    for (const std::string& f : formats) {
      ExportResult u;
      if (f == "urdf") u = write_urdf(tree, model_path(dir, f).string());
      else if (f == "mjcf") u = write_mjcf(tree, model_path(dir, f).string());
      else if (f == "sdf") u = write_sdf(tree, model_path(dir, f).string());
      else if (f == "html") u = write_html(tree, r.model, model_path(dir, f).string());
      for (const auto& s : u.warnings) std::cerr << "warning: " << s << "\n";
    }
  }
  if (std::find(formats.begin(), formats.end(), "json") != formats.end())
    write_file_atomic(model_path(dir, "json").string(), to_json(r.model));
  std::cout << counts_json(counts_of(r.model)).dump() << std::endl;
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  std::fprintf(stderr, "%zu joints, %zu links; tolerance %.6g %s; backend %s; %.3f s (%s)\n", r.model.joints.size(),
               r.model.links.size(), r.model.tolerance, r.model.units.c_str(), r.backend.c_str(), secs,
               phase_times(ext, std::chrono::duration<double>(Clock::now() - t_write).count()).c_str());
  return kExitOk;
}

int run_batch(const BatchArgs& a) {
  const auto t0 = Clock::now();
  if (a.merge) return run_merge(a.inputs, a.out, a.quiet);
  if (a.inputs.empty() && a.each.empty()) throw UsageError("batch: give INPUT... or --each DIR");
  if (a.out.empty()) throw UsageError("batch: --out DIR is required");
  if (a.timeout < 0 || !std::isfinite(a.timeout)) throw UsageError("--timeout must be 0 or a positive number of seconds");
  if (!(a.extract.density > 0) || !std::isfinite(a.extract.density)) throw UsageError("--density must be a finite number of kg/m^3 above 0");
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
  std::set<std::string> taken;  // compared case-insensitively
  std::vector<Row> rows;
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const std::string base = base_name(inputs[i]);
    std::string name = base;
    for (int k = 2; taken.count(lower(name)) || reserved_name(lower(name)); ++k) name = base + "_" + std::to_string(k);
    taken.insert(lower(name));
    if (static_cast<long>(i % static_cast<std::size_t>(shard_n)) == shard_k - 1) rows.push_back(Row{inputs[i], name, {}, {}, {}, 0, false});
  }

  const fs::path out(a.out);
  std::error_code ec;
  fs::create_directories(out, ec);
  std::error_code is_dir;
  if (!fs::is_directory(out, is_dir)) throw InputError(a.out + ": cannot create the output folder" + (ec ? " (" + ec.message() + ")" : ""));
  const SummaryNames names = summary_names(shard_k, shard_n);
  const std::map<std::string, Counts> earlier = earlier_counts(out / names.json);
  remove_stale_summary_temporaries(out, names.all());
  // A shard says first which run it belongs to and what it holds: its summary never stands without that.
  if (!names.record.empty())
    write_file_atomic((out / names.record).string(), run_record(inputs, shard_k, shard_n, run_options(formats, a.extract), rows));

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
        write_summaries(out, names, rows);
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
  write_summaries(out, names, rows);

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
  const std::string summary = (out / names.csv).string();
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

// ---- merging the shards of one run ------------------------------------------------------------------

namespace {

/// A shard's record, found in one of the folders given to --merge.
struct ShardRecord {
  long k = 0, n = 0;
  fs::path dir, file;
  nlohmann::json j;
};

/// K and N of a record's file name summary.shard-K-of-N.run.json; {0, 0} for any other name.
std::pair<long, long> shard_of_record_name(const std::string& f) {
  const std::size_t pre = std::char_traits<char>::length(kShardPrefix), suf = std::char_traits<char>::length(kRecordSuffix);
  if (f.size() <= pre + suf || f.rfind(kShardPrefix, 0) != 0 || f.compare(f.size() - suf, suf, kRecordSuffix) != 0) return {0, 0};
  const std::string mid = f.substr(pre, f.size() - pre - suf);  // K-of-N
  const std::size_t of = mid.find("-of-");
  if (of == std::string::npos) return {0, 0};
  std::string shard = mid.substr(0, of);
  shard.append("/").append(mid.substr(of + 4));
  if (!shard_error(shard).empty()) return {0, 0};
  return parse_shard(shard);
}

ShardRecord read_record(const fs::path& dir, const fs::path& file, long k, long n) {
  const std::optional<std::string> text = slurp(file);
  if (!text) throw InputError(file.string() + ": cannot read the shard's record");
  ShardRecord r{k, n, dir, file, nlohmann::json::parse(*text, nullptr, false)};
  const nlohmann::json& j = r.j;
  const bool ok = j.is_object() && j.value("format", "") == kRunFormat && j.contains("run") && j["run"].is_string() &&
                  j.contains("shard") && j["shard"] == k && j.contains("shards") && j["shards"] == n && j.contains("inputs") &&
                  j["inputs"].is_number_unsigned() && j.contains("options") && j["options"].is_object() && j.contains("assemblies") &&
                  j["assemblies"].is_array() && std::all_of(j["assemblies"].begin(), j["assemblies"].end(), [](const nlohmann::json& a) { return a.is_string(); });
  if (!ok)
    throw InputError(file.string() + ": not a record of shard " + std::to_string(k) + "/" + std::to_string(n) + " (" + kRunFormat +
                     " with run, shard, shards, inputs, options and assemblies)");
  return r;
}

std::string option_text(const nlohmann::json& v) {
  if (v.is_null()) return "the default";
  if (v.is_string()) return v.get<std::string>();
  if (v.is_array()) {
    std::vector<std::string> items;
    for (const auto& x : v) items.push_back(x.is_string() ? x.get<std::string>() : x.dump());
    return items.empty() ? std::string("none") : join(items, ',');
  }
  return v.dump();
}

/// How the runs of two records differ, in the words of the command line.
std::string run_difference(const nlohmann::json& a, const nlohmann::json& b) {
  std::vector<std::string> d;
  if (a["shards"] != b["shards"]) d.push_back(a["shards"].dump() + " and " + b["shards"].dump() + " shards");
  if (a["inputs"] != b["inputs"]) d.push_back(a["inputs"].dump() + " and " + b["inputs"].dump() + " inputs");
  else if (a.value("inputs_hash", "") != b.value("inputs_hash", "")) d.push_back("other inputs (as many, other paths)");
  std::set<std::string> keys;
  for (const auto& [key, v] : a["options"].items()) keys.insert(key);
  for (const auto& [key, v] : b["options"].items()) keys.insert(key);
  for (const std::string& key : keys) {
    const nlohmann::json none;
    const nlohmann::json& x = a["options"].contains(key) ? a["options"][key] : none;
    const nlohmann::json& y = b["options"].contains(key) ? b["options"][key] : none;
    if (x == y) continue;
    std::string flag = key;  // the option's name on the command line
    std::replace(flag.begin(), flag.end(), '_', '-');
    std::string item = "--";
    item.append(flag).append(" ").append(option_text(x)).append(" and ").append(option_text(y));
    d.push_back(item);
  }
  if (d.empty()) d.emplace_back("another run");
  std::string s;
  for (std::size_t i = 0; i < d.size(); ++i) s.append(i ? "; " : "").append(d[i]);
  return s;
}

/// The assembly and status of a row of a shard's JSON summary; nothing when it has no such fields.
std::optional<std::pair<std::string, std::string>> name_and_status(const nlohmann::ordered_json& j) {
  if (!j.is_object() || !j.contains("assembly") || !j["assembly"].is_string() || !j.contains("status") || !j["status"].is_string())
    return std::nullopt;
  const std::string status = j["status"].get<std::string>();
  if (status != "ok" && status != "failed" && status != "timeout" && status != "skipped") return std::nullopt;
  return std::make_pair(j["assembly"].get<std::string>(), status);
}

/// The records of a summary CSV after its header, by assembly (the first field, never quoted: names are
/// safe file names), each as written; a quoted field may hold a line break.
std::map<std::string, std::string> csv_records(const std::string& text) {
  std::map<std::string, std::string> m;
  std::vector<std::string> records(1);
  bool quoted = false;
  for (char c : text) {
    if (c == '"') quoted = !quoted;
    if (c == '\n' && !quoted) records.emplace_back();
    else records.back().push_back(c);
  }
  for (std::size_t i = 1; i < records.size(); ++i)
    if (!records[i].empty()) m[records[i].substr(0, records[i].find(','))] = records[i];
  return m;
}

}  // namespace

int run_merge(const std::vector<std::string>& dirs_given, const std::string& out_given, bool quiet) {
  if (dirs_given.empty()) throw UsageError("batch --merge: give the folders that hold the shards' summaries (their --out)");
  std::vector<std::string> dirs;
  std::set<fs::path> seen;
  for (const std::string& d : dirs_given)
    if (seen.insert(comparable(d)).second) dirs.push_back(d);
  if (out_given.empty() && dirs.size() > 1) throw UsageError("batch --merge: several folders given: say --out DIR for the merged summary");
  const fs::path out(out_given.empty() ? dirs.front() : out_given);

  std::vector<ShardRecord> records;
  for (const std::string& d : dirs) {
    std::error_code ec;
    const fs::file_status st = fs::status(d, ec);
    if (!fs::exists(st)) throw InputError(d + ": no such folder (--merge)");
    if (!fs::is_directory(st)) throw InputError(d + ": not a folder (--merge)");
    std::vector<std::pair<std::pair<long, long>, fs::path>> found;
    for (fs::directory_iterator it(d, ec), end; !ec && it != end; it.increment(ec)) {
      const auto kn = shard_of_record_name(it->path().filename().string());
      if (kn.first) found.emplace_back(kn, fs::path(d) / it->path().filename());
    }
    if (ec) throw InputError(d + ": cannot list folder (" + ec.message() + ")");
    std::sort(found.begin(), found.end());
    for (const auto& [kn, file] : found) records.push_back(read_record(d, file, kn.first, kn.second));
  }
  if (records.empty())
    throw InputError(join(dirs, ' ') + ": no shard summaries to merge (summary.shard-K-of-N.run.json, written by kinex batch --shard K/N with N > 1)");

  // One run: the same inputs, shards and options in every record; each shard once.
  const ShardRecord& first = records.front();
  for (const ShardRecord& r : records)
    if (r.j["run"] != first.j["run"] || r.n != first.n)
      throw UsageError("batch --merge: " + first.file.string() + " and " + r.file.string() + " are shards of different runs (" +
                       run_difference(first.j, r.j) + "); merge the shards of one run (remove the other run's summary.shard-* files)");
  const long n = first.n;
  const std::size_t m = first.j["inputs"].get<std::size_t>();
  std::vector<const ShardRecord*> by_k(static_cast<std::size_t>(n), nullptr);
  for (const ShardRecord& r : records) {
    const ShardRecord*& slot = by_k[static_cast<std::size_t>(r.k - 1)];
    if (slot)
      throw UsageError("batch --merge: shard " + std::to_string(r.k) + "/" + std::to_string(n) + " is in two folders: " + slot->file.string() +
                       " and " + r.file.string());
    slot = &r;
  }

  // Each shard's rows, complete, in its record's order; what is missing or unfinished is named.
  std::vector<std::vector<std::string>> shard_csv(static_cast<std::size_t>(n));
  std::vector<std::vector<nlohmann::ordered_json>> shard_json(static_cast<std::size_t>(n));
  std::vector<std::string> missing;
  for (long k = 1; k <= n; ++k) {
    const SummaryNames names = summary_names(k, n);
    const std::string shard = std::to_string(k) + "/" + std::to_string(n);
    const ShardRecord* rec = by_k[static_cast<std::size_t>(k - 1)];
    if (!rec) {
      missing.push_back(shard + " (no " + names.record + ")");
      continue;
    }
    std::vector<std::string> expected;
    for (const auto& a : rec->j["assemblies"]) expected.push_back(a.get<std::string>());
    const std::size_t should = m >= static_cast<std::size_t>(k) ? (m - static_cast<std::size_t>(k)) / static_cast<std::size_t>(n) + 1 : 0;
    if (expected.size() != should)
      throw InputError(rec->file.string() + ": lists " + std::to_string(expected.size()) + " assemblies; shard " + shard + " of " +
                       std::to_string(m) + " inputs holds " + std::to_string(should));
    // Both summaries, each row as the shard wrote it; a row counts when it is in both (a shard killed
    // between its two renames has one more in its CSV).
    const fs::path summary = rec->dir / names.json, csv = rec->dir / names.csv;
    const std::optional<std::string> text = slurp(summary), csv_text = slurp(csv);
    std::error_code ec;
    if (!text && !fs::exists(summary, ec)) {
      missing.push_back(shard + " (no " + names.json + ")");
      continue;
    }
    if (!csv_text && !fs::exists(csv, ec)) {
      missing.push_back(shard + " (no " + names.csv + ")");
      continue;
    }
    if (!text) throw InputError(summary.string() + ": cannot read the shard's summary");
    if (!csv_text) throw InputError(csv.string() + ": cannot read the shard's summary");
    const nlohmann::ordered_json j = nlohmann::ordered_json::parse(*text, nullptr, false);
    if (!j.is_array()) throw InputError(summary.string() + ": not a kinex batch summary (a JSON array of rows)");
    if (csv_text->rfind(join(kColumns, ',') + "\n", 0) != 0) throw InputError(csv.string() + ": not a kinex batch summary (its header)");
    const std::map<std::string, std::string> csv_rows = csv_records(*csv_text);
    std::map<std::string, nlohmann::ordered_json> got;
    for (const auto& row : j) {
      const auto ns = name_and_status(row);
      if (!ns) throw InputError(summary.string() + ": a row without an assembly name and a status of ok, failed, timeout or skipped");
      if (std::find(expected.begin(), expected.end(), ns->first) == expected.end())
        throw InputError(summary.string() + ": row '" + ns->first + "' is not an assembly of shard " + shard + " in " + rec->file.string());
      if (csv_rows.count(ns->first)) got[ns->first] = row;
    }
    if (got.size() < expected.size()) {
      missing.push_back(shard + " (unfinished: " + std::to_string(got.size()) + " of " + std::to_string(expected.size()) + " assemblies in " +
                        names.json + ")");
      continue;
    }
    for (const std::string& name : expected) {
      shard_csv[static_cast<std::size_t>(k - 1)].push_back(csv_rows.at(name));
      shard_json[static_cast<std::size_t>(k - 1)].push_back(got[name]);
    }
  }
  if (!missing.empty()) {
    std::string list;
    for (std::size_t i = 0; i < missing.size(); ++i) list.append(i ? ", " : "").append(missing[i]);
    throw InputError("batch --merge: " + std::to_string(missing.size()) + " of " + std::to_string(n) + " shards missing or unfinished in " +
                     join(dirs, ' ') + ": " + list + "; run them again (the same kinex batch command with --shard K/" +
                     std::to_string(n) + " skips what is done), then merge");
  }

  // Input order: shard K holds the inputs K-1, K-1+N, K-1+2N ... of the sorted list.
  std::string csv_out = join(kColumns, ',') + "\n";
  nlohmann::ordered_json json_out = nlohmann::ordered_json::array();
  std::map<std::string, std::size_t> count;
  for (std::size_t i = 0; i < m; ++i) {
    const std::size_t k = i % static_cast<std::size_t>(n), at = i / static_cast<std::size_t>(n);
    csv_out.append(shard_csv[k][at]).push_back('\n');
    ++count[shard_json[k][at]["status"].get<std::string>()];
    json_out.push_back(shard_json[k][at]);
  }

  std::error_code ec;
  fs::create_directories(out, ec);
  std::error_code is_dir;
  if (!fs::is_directory(out, is_dir)) throw InputError(out.string() + ": cannot create the output folder" + (ec ? " (" + ec.message() + ")" : ""));
  const SummaryNames whole = summary_names(1, 1);
  remove_stale_summary_temporaries(out, whole.all());
  write_file_atomic((out / whole.csv).string(), csv_out);
  write_file_atomic((out / whole.json).string(), json_out.dump(2) + "\n");

  if (!quiet)
    std::fprintf(stderr, "batch --merge: %zu %s from %ld shards: %zu ok, %zu skipped, %zu failed, %zu timed out; summary in %s\n", m,
                 m == 1 ? "assembly" : "assemblies", n, count["ok"], count["skipped"], count["failed"], count["timeout"],
                 (out / whole.csv).string().c_str());
  return count["failed"] + count["timeout"] ? kExitSomeFailed : kExitOk;
}

}  // namespace kx::cli
