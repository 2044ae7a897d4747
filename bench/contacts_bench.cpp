// kx_bench_contacts: contact detection on generated scenes, kinex against FCL, whole process each.
//
//   kx_bench_contacts [--sizes 10000,100000,1000000] [--kinex PATH] [--peer PATH] [--repeat N]
//                     [--backend auto|opencl|cpu] [--seed S] [--workdir DIR] [--extract]
//
// With --extract, the whole `kinex extract DIR -o FILE` (limits included) is timed instead of contacts,
// its phases read from its log line, and its model compared with the scene's truth (`kinex compare`).
//
// For each size: generate a 12-part scene with `kinex synth scene` at the resolution that reaches the
// size (kept under the work folder and reused), run `kinex contacts DIR --format json` once untimed to
// warm PoCL's kernel cache and the page cache, then time `kinex contacts` and `kx_fcl_peer` as child
// processes, alternately, best of N wall times; peak RSS is the largest over the timed runs. Prints one
// table, FCL's phase times, and the growth of kinex's time against n log n.
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;

namespace {

struct Options {
  std::vector<std::size_t> sizes{10000, 100000, 1000000};
  std::string kinex = KX_BENCH_KINEX;
  std::string peer = KX_BENCH_PEER;
  int repeat = 3;
  std::string backend = "auto";
  std::uint64_t seed = 1;
  fs::path workdir = fs::temp_directory_path() / "kx_bench_contacts";
  bool extract = false;  // time the whole extraction, not contact detection
};

struct ChildRun {
  int exit_code = -1;
  double wall_s = 0;
  long maxrss_kb = 0;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string tail(const std::string& s, std::size_t n = 2000) { return s.size() <= n ? s : "..." + s.substr(s.size() - n); }

// Runs argv[0] with stdout and stderr sent to files under `scratch`; throws when it does not exit 0
// (or, with `any_exit`, only when it does not exit at all).
ChildRun run_child(const std::vector<std::string>& args, const fs::path& scratch, bool any_exit = false) {
  const fs::path out_path = scratch / "child.out", err_path = scratch / "child.err";
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);

  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    const int fo = open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int fe = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fo < 0 || fe < 0 || dup2(fo, 1) < 0 || dup2(fe, 2) < 0) _exit(126);
    close(fo);
    close(fe);
    execv(argv[0], argv.data());
    _exit(127);
  }
  int status = 0;
  rusage ru{};
  while (wait4(pid, &status, 0, &ru) < 0)
    if (errno != EINTR) throw std::runtime_error(std::string("wait4: ") + std::strerror(errno));
  ChildRun r;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.maxrss_kb = ru.ru_maxrss;
  r.out = slurp(out_path);
  r.err = slurp(err_path);

  std::string cmd;
  for (const auto& a : args) cmd += (cmd.empty() ? "" : " ") + a;
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127) throw std::runtime_error("cannot execute " + args[0]);
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  if (!WIFEXITED(status) || (WEXITSTATUS(status) != 0 && !any_exit)) {
    const std::string how = WIFEXITED(status) ? "exit code " + std::to_string(WEXITSTATUS(status))
                                              : "signal " + std::to_string(WTERMSIG(status));
    throw std::runtime_error(cmd + " failed (" + how + "):\n" + tail(r.err));
  }
  return r;
}

// Sum of the triangle counts in the headers of the binary STL files in `dir`.
std::size_t stl_triangles(const fs::path& dir) {
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file() || e.path().extension() != ".stl") continue;
    std::ifstream in(e.path(), std::ios::binary);
    char head[84];
    if (!in.read(head, sizeof head)) throw std::runtime_error(e.path().string() + ": shorter than an STL header");
    std::uint32_t t = 0;
    std::memcpy(&t, head + 80, 4);
    n += t;
  }
  return n;
}

std::string format_resolution(double r) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", r);
  return b;
}

struct Scene {
  fs::path dir;
  double resolution = 0;
  std::size_t triangles = 0;
};

// The scene for `target` triangles: reused when its folder is complete, otherwise searched for by
// resolution (triangles grow roughly as a power of the resolution, the power fitted as it goes).
Scene prepare_scene(const Options& o, std::size_t target) {
  const std::string tag = "scene-" + std::to_string(target) + "-seed" + std::to_string(o.seed);
  const fs::path dir = o.workdir / tag, marker = dir / "bench-scene.txt";
  Scene s;
  s.dir = dir;
  if (fs::exists(marker)) {
    std::ifstream in(marker);
    std::string key;
    in >> key >> s.resolution;
    s.triangles = stl_triangles(dir);
    if (key == "resolution" && s.triangles > 0) return s;
  }

  const fs::path probe = o.workdir / ("probe-" + tag);
  auto synth = [&](double r) {
    fs::remove_all(probe);
    run_child({o.kinex, "synth", "scene", "-o", probe.string(), "--resolution", format_resolution(r), "--seed",
               std::to_string(o.seed)},
              o.workdir);
    return stl_triangles(probe);
  };
  double r = std::clamp(std::sqrt(static_cast<double>(target) / 31000.0), 1e-3, 100.0);
  double prev_r = 0, best_r = 0, best_err = std::numeric_limits<double>::infinity();
  std::size_t prev_n = 0, n = 0;
  for (int it = 0; it < 8; ++it) {
    r = std::stod(format_resolution(std::clamp(r, 1e-3, 100.0)));
    n = synth(r);
    const double err = std::abs(std::log(static_cast<double>(n) / static_cast<double>(target)));
    if (err < best_err) {
      best_err = err;
      best_r = r;
    }
    if (err < std::log(1.05)) break;
    double power = 2;
    if (prev_n > 0 && n != prev_n && r != prev_r)
      power = std::clamp(std::log(static_cast<double>(n) / static_cast<double>(prev_n)) / std::log(r / prev_r), 0.5, 4.0);
    prev_r = r;
    prev_n = n;
    r *= std::pow(static_cast<double>(target) / static_cast<double>(n), 1.0 / power);
  }
  if (best_r != r) n = synth(best_r);
  fs::remove_all(dir);
  fs::rename(probe, dir);
  std::ofstream(marker) << "resolution " << format_resolution(best_r) << "\ntriangles " << n << "\nseed " << o.seed << "\n";
  s.resolution = best_r;
  s.triangles = n;
  return s;
}

struct Row {
  Scene scene;
  double k_s = std::numeric_limits<double>::infinity(), f_s = std::numeric_limits<double>::infinity();
  long k_kb = 0, f_kb = 0;
  std::size_t k_pairs = 0, k_candidates = 0;
  double k_inner_s = 0;
  std::string k_backend, k_phases = "-";
  std::size_t f_pairs = 0, f_tri_pairs = 0;
  double f_read = 0, f_build = 0, f_collide = 0;
  std::string f_peer;
  // --extract: the log line's counts and phases, and the model against the truth.
  std::size_t x_joints = 0, x_links = 0, truth_joints = 0;
  std::vector<std::pair<std::string, double>> x_phases;
  bool x_right = false;
};

// kinex extract prints "J joints, L links; tolerance T U; backend NAME; X s (read R, trees ..., write W)".
void parse_extract_stderr(const std::string& err, Row& row) {
  static const std::regex line(R"((\d+) joints, (\d+) links; tolerance [^;]+; backend ([^;]+); ([0-9.eE+-]+) s \(([^)\n]*)\))");
  std::smatch m;
  if (!std::regex_search(err, m, line)) throw std::runtime_error("kinex extract printed no summary line: " + err);
  row.x_joints = std::stoull(m[1]);
  row.x_links = std::stoull(m[2]);
  row.k_backend = m[3];
  row.k_inner_s = std::stod(m[4]);
  row.k_phases = m[5];
  row.x_phases.clear();
  std::stringstream ss(row.k_phases);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto sp = item.find_last_of(' ');
    std::string name = item.substr(0, sp);
    name.erase(0, name.find_first_not_of(' '));
    row.x_phases.emplace_back(name, std::stod(item.substr(sp + 1)));
  }
}

// kinex contacts prints "backend NAME, N candidate triangle pairs, X s" on stderr, possibly followed by
// its phases in parentheses.
void parse_kinex_stderr(const std::string& err, Row& row) {
  static const std::regex line(R"(backend (.+), (\d+) candidate triangle pairs, ([0-9.eE+-]+) s(?: \(([^)\n]*)\))?)");
  std::smatch m;
  if (!std::regex_search(err, m, line)) return;
  row.k_backend = m[1];
  row.k_candidates = std::stoull(m[2]);
  row.k_inner_s = std::stod(m[3]);
  row.k_phases = m[4].matched ? std::string(m[4]) : "-";
}

std::vector<std::size_t> parse_sizes(const std::string& s) {
  std::vector<std::size_t> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    double x = std::strtod(item.c_str(), &end);
    if (*end == 'k' || *end == 'K') {
      x *= 1e3;
      ++end;
    } else if (*end == 'm' || *end == 'M') {
      x *= 1e6;
      ++end;
    }
    if (*end || !(x >= 100)) throw std::invalid_argument("--sizes: bad size '" + item + "'");
    v.push_back(static_cast<std::size_t>(std::llround(x)));
  }
  if (v.empty()) throw std::invalid_argument("--sizes: empty list");
  std::sort(v.begin(), v.end());
  return v;
}

void usage(std::FILE* f) {
  std::fprintf(f,
               "usage: kx_bench_contacts [--sizes 10000,100000,1000000] [--kinex PATH] [--peer PATH] [--repeat N]\n"
               "                         [--backend auto|opencl|cpu] [--seed S] [--workdir DIR] [--extract]\n");
}

double nlogn(double n) { return n * std::log(n); }

}  // namespace

int main(int argc, char** argv) {
  Options o;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
        return argv[++i];
      };
      if (a == "--sizes") o.sizes = parse_sizes(value());
      else if (a == "--kinex") o.kinex = value();
      else if (a == "--peer") o.peer = value();
      else if (a == "--repeat") o.repeat = std::max(1, std::stoi(value()));
      else if (a == "--backend") o.backend = value();
      else if (a == "--seed") o.seed = std::stoull(value());
      else if (a == "--workdir") o.workdir = value();
      else if (a == "--extract") o.extract = true;
      else if (a == "-h" || a == "--help") {
        usage(stdout);
        return 0;
      } else throw std::invalid_argument("unknown argument " + a);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kx_bench_contacts: %s\n", e.what());
    usage(stderr);
    return 2;
  }

  try {
    o.kinex = fs::absolute(o.kinex).string();
    o.peer = fs::absolute(o.peer).string();
    fs::create_directories(o.workdir);
    if (!std::getenv("POCL_CACHE_DIR")) setenv("POCL_CACHE_DIR", KX_BENCH_POCL_CACHE, 1);
    fs::create_directories(std::getenv("POCL_CACHE_DIR"));

    std::vector<Row> rows;
    for (std::size_t target : o.sizes) {
      Row row;
      row.scene = prepare_scene(o, target);
      const std::string dir = row.scene.dir.string();
      std::fprintf(stderr, "%zu triangles (resolution %s): %s\n", row.scene.triangles,
                   format_resolution(row.scene.resolution).c_str(), dir.c_str());
      const std::string model = (o.workdir / ("model-" + std::to_string(row.scene.triangles) + ".json")).string();
      const std::vector<std::string> kinex_cmd =
          o.extract ? std::vector<std::string>{o.kinex, "extract", dir, "-o", model, "--backend", o.backend}
                    : std::vector<std::string>{o.kinex, "contacts", dir, "--format", "json", "--backend", o.backend};
      const std::vector<std::string> peer_cmd{o.peer, dir};
      run_child(kinex_cmd, o.workdir);
      for (int rep = 0; rep < o.repeat; ++rep) {
        const ChildRun k = run_child(kinex_cmd, o.workdir);
        row.k_kb = std::max(row.k_kb, k.maxrss_kb);
        if (k.wall_s < row.k_s) {
          row.k_s = k.wall_s;
          if (o.extract) {
            parse_extract_stderr(k.err, row);
            const ChildRun c = run_child({o.kinex, "compare", (row.scene.dir / "truth.json").string(), model}, o.workdir, true);
            row.x_right = c.exit_code == 0;
            std::ifstream tf(row.scene.dir / "truth.json");
            row.truth_joints = nlohmann::json::parse(tf).at("joints").size();
          } else {
            row.k_pairs = nlohmann::json::parse(k.out).at("contacts").size();
            parse_kinex_stderr(k.err, row);
          }
        }
        const ChildRun f = run_child(peer_cmd, o.workdir);
        row.f_kb = std::max(row.f_kb, f.maxrss_kb);
        if (f.wall_s < row.f_s) {
          row.f_s = f.wall_s;
          const auto j = nlohmann::json::parse(f.out);
          row.f_pairs = j.at("touching_pairs").get<std::size_t>();
          row.f_tri_pairs = j.at("intersecting_triangle_pairs").get<std::size_t>();
          row.f_read = j.at("read_s").get<double>();
          row.f_build = j.at("build_s").get<double>();
          row.f_collide = j.at("collide_s").get<double>();
          row.f_peer = j.at("peer").get<std::string>();
        }
        std::fprintf(stderr, "  run %d: kinex %.3f s %.1f MiB, fcl %.3f s %.1f MiB\n", rep + 1, k.wall_s,
                     static_cast<double>(k.maxrss_kb) / 1024.0, f.wall_s, static_cast<double>(f.maxrss_kb) / 1024.0);
      }
      rows.push_back(row);
    }

    rusage self{};
    getrusage(RUSAGE_SELF, &self);
    if (o.extract) {
      std::printf("whole extraction (kinex extract, limits included; reading included), best of %d; peak RSS the largest over runs\n", o.repeat);
    } else {
      std::printf("contact detection, whole process (reading included), best of %d; peak RSS the largest over runs\n", o.repeat);
    }
    std::printf("cores: %u; kinex backend: %s; peer: %s (collision only); POCL_CACHE_DIR=%s\n\n", std::thread::hardware_concurrency(),
                rows.front().k_backend.c_str(), rows.front().f_peer.c_str(), std::getenv("POCL_CACHE_DIR"));
    if (o.extract) {
      std::printf("| triangles | kinex s | kinex MiB | kinex B/tri | joints (truth) | model matches truth | FCL s | FCL MiB | FCL/kinex |\n");
      std::printf("|---:|---:|---:|---:|---:|---|---:|---:|---:|\n");
      for (const auto& r : rows) {
        const double n = static_cast<double>(r.scene.triangles);
        std::printf("| %zu | %.3f | %.1f | %.0f | %zu (%zu) | %s | %.3f | %.1f | %.2fx |\n", r.scene.triangles, r.k_s,
                    static_cast<double>(r.k_kb) / 1024.0, static_cast<double>(r.k_kb) * 1024.0 / n, r.x_joints, r.truth_joints,
                    r.x_right ? "yes" : "no", r.f_s, static_cast<double>(r.f_kb) / 1024.0, r.f_s / r.k_s);
      }
      std::printf("\nkinex's phases (its log line, seconds, best run) and FCL's:\n\n| triangles |");
      for (const auto& [name, secs] : rows.front().x_phases) std::printf(" %s |", name.c_str());
      std::printf(" FCL read | FCL build | FCL collide |\n|---:|");
      for (std::size_t i = 0; i < rows.front().x_phases.size() + 3; ++i) std::printf("---:|");
      std::printf("\n");
      for (const auto& r : rows) {
        std::printf("| %zu |", r.scene.triangles);
        for (const auto& [name, secs] : r.x_phases) std::printf(" %.3f |", secs);
        std::printf(" %.3f | %.3f | %.3f |\n", r.f_read, r.f_build, r.f_collide);
      }
    } else {
      std::printf("| triangles | kinex s | kinex MiB | kinex B/tri | kinex pairs | FCL s | FCL MiB | FCL B/tri | FCL pairs | FCL tri pairs | FCL/kinex |\n");
      std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
      for (const auto& r : rows) {
        const double n = static_cast<double>(r.scene.triangles);
        std::printf("| %zu | %.3f | %.1f | %.0f | %zu | %.3f | %.1f | %.0f | %zu | %zu | %.2fx |\n", r.scene.triangles, r.k_s,
                    static_cast<double>(r.k_kb) / 1024.0, static_cast<double>(r.k_kb) * 1024.0 / n, r.k_pairs, r.f_s,
                    static_cast<double>(r.f_kb) / 1024.0, static_cast<double>(r.f_kb) * 1024.0 / n, r.f_pairs, r.f_tri_pairs,
                    r.f_s / r.k_s);
      }
      std::printf("\nkinex inside the process (its stderr) and FCL's phases, best run:\n\n");
      std::printf("| triangles | kinex candidate tri pairs | kinex s (own clock) | kinex phases s | FCL read s | FCL build s | FCL collide s |\n");
      std::printf("|---:|---:|---:|---|---:|---:|---:|\n");
      for (const auto& r : rows)
        std::printf("| %zu | %zu | %.3f | %s | %.3f | %.3f | %.3f |\n", r.scene.triangles, r.k_candidates, r.k_inner_s,
                    r.k_phases.c_str(), r.f_read, r.f_build, r.f_collide);
    }

    bool growth_ok = true;
    if (rows.size() > 1) {
      std::printf("\ngrowth of kinex's time against n log n:\n\n");
      std::printf("| n1 -> n2 | t2/t1 | (n2 log n2)/(n1 log n1) | exponent of t in n | within n log n |\n");
      std::printf("|---|---:|---:|---:|---|\n");
      for (std::size_t i = 1; i < rows.size(); ++i) {
        const double n1 = static_cast<double>(rows[i - 1].scene.triangles), n2 = static_cast<double>(rows[i].scene.triangles);
        const double tr = rows[i].k_s / rows[i - 1].k_s, nr = nlogn(n2) / nlogn(n1);
        const bool ok = tr <= nr;
        if (i + 1 == rows.size()) growth_ok = ok;
        std::printf("| %zu -> %zu | %.2f | %.2f | %.2f | %s |\n", rows[i - 1].scene.triangles, rows[i].scene.triangles, tr, nr,
                    std::log(tr) / std::log(n2 / n1), ok ? "yes" : "no");
      }
    }

    const Row& big = rows.back();
    const double ratio = big.f_s / big.k_s;
    const double bpt = static_cast<double>(big.k_kb) * 1024.0 / static_cast<double>(big.scene.triangles);
    const double want_ratio = o.extract ? 2 : 5, want_bpt = o.extract ? 200 : 150;
    std::printf("\ntargets at %zu triangles: speed >= %.0fx FCL: %.2fx %s; peak <= %.0f B/triangle: %.0f %s", big.scene.triangles,
                want_ratio, ratio, ratio >= want_ratio ? "met" : "NOT met", want_bpt, bpt, bpt <= want_bpt ? "met" : "NOT met");
    if (o.extract) {
      bool right = true;
      for (const auto& r : rows) right = right && r.x_right;
      std::printf("; every model matches its truth: %s", right ? "yes" : "NO");
    }
    if (rows.size() > 1) std::printf("; growth <= n log n: %s", growth_ok ? "met" : "NOT met");
    std::printf("\n(the benchmark process itself peaked at %.1f MiB, a floor under the children's peaks)\n",
                static_cast<double>(self.ru_maxrss) / 1024.0);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kx_bench_contacts: %s\n", e.what());
    return 1;
  }
}
