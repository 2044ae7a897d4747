// kx_bench_step: reading and tessellating a STEP assembly against the extraction that follows, with the
// tessellation serial and on every core.
//
//   kx_bench_step [--mechanisms N] [--seed S] [--repeat R] [--backend auto|opencl|cpu] [--keep FILE] [--read-only]
//                 [--tolerance T] [FILE.step]
//
// Without FILE it writes an assembly of N mechanisms (default 50: 100 parts), the STEP tests' analytic
// builds of the generator's revolute, cylindrical and flat-ring kinds (tests/util/step_write.h) at sizes
// varying from one to the next, each in a random pose in its own cell of a grid, nested in one
// sub-assembly, through OpenCASCADE's writer (--keep FILE keeps it). Then: read_assembly (transfer,
// BRepMesh at a quarter of the default tolerance, the parts' checks) on 1 thread and on every core, the
// best of R runs each; and one extraction of what was read (fit::extract, as `kinex extract` runs it). One
// markdown row: parts, triangles, read serial, read parallel (wall, best of R), speed-up, the CPU time of
// those reads (the reader's child included, least of R), extraction, read/extraction (--read-only: no
// extraction), and the machine's load average when done. --tolerance T reads (tessellating at T / 4) and extracts at T instead of
// the default (2e-4 times the bounding-box diagonal).
#include "step_write.h"

#include "kx/core/parallel.h"
#include "kx/fit/extract.h"
#include "kx/gpu/geometry.h"
#include "kx/gpu/contacts.h"
#include "kx/mesh/io.h"

#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <sys/resource.h>
#include <unistd.h>

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// CPU seconds of this process and of its waited-for children (the STEP reader's), user and system.
double cpu_seconds() {
  double t = 0;
  for (const int who : {RUSAGE_SELF, RUSAGE_CHILDREN}) {
    rusage u{};
    ::getrusage(who, &u);
    t += static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
  }
  return t;
}

void write_scene(const std::string& path, int mechanisms, unsigned seed) {
  using namespace kxt::step;
  std::mt19937 rng(seed);
  std::vector<Product> products;
  std::vector<Inst> insts;
  const int columns = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(mechanisms))));
  for (int m = 0; m < mechanisms; ++m) {
    const double s = 0.1 * (m % 7);  // sizes vary: every product its own solid, tessellated once each
    const std::vector<Product> ps = m % 3 == 0   ? revolute_mechanism(4 + 4 * s, 30 + 10 * s, 32 + 8 * s, 12 + 6 * s)
                                    : m % 3 == 1 ? cylindrical_mechanism(4 + 4 * s, 30 + 20 * s)
                                                 : ring_mechanism(8 + 10 * s);
    gp_Trsf pose = random_pose(rng, 10);
    pose.SetTranslationPart(pose.TranslationPart() + gp_XYZ(150.0 * (m % columns), 150.0 * (m / columns), 0));
    for (const Product& p : ps) {
      insts.push_back({static_cast<int>(products.size()), p.name + ":" + std::to_string(m + 1), pose});
      products.push_back({p.name + "_" + std::to_string(m + 1), p.shape});
    }
  }
  const gp_Trsf sub = translation(0, 0, 100);  // not the identity: OpenCASCADE's writer drops the name of an instance placed by it
  write_step(path, products, insts, "MM", "scene", &sub);
}

}  // namespace

int main(int argc, char** argv) {
  int mechanisms = 50, repeat = 3;
  double tolerance = 0;
  unsigned seed = 1;
  std::string file, keep, backend = "auto";
  bool read_only = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--mechanisms" && i + 1 < argc) {
      mechanisms = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--seed" && i + 1 < argc) {
      seed = static_cast<unsigned>(std::atoi(argv[++i]));
    } else if (a == "--repeat" && i + 1 < argc) {
      repeat = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--backend" && i + 1 < argc) {
      backend = argv[++i];
    } else if (a == "--keep" && i + 1 < argc) {
      keep = argv[++i];
    } else if (a == "--tolerance" && i + 1 < argc) {
      tolerance = std::atof(argv[++i]);
    } else if (a == "--read-only") {
      read_only = true;
    } else if (!a.empty() && a[0] != '-') {
      file = a;
    } else {
      std::fprintf(stderr, "usage: kx_bench_step [--mechanisms N] [--seed S] [--repeat R] [--backend auto|opencl|cpu] [--keep FILE] [--read-only] [--tolerance T] [FILE.step]\n");
      return a == "--help" || a == "-h" ? 0 : 2;
    }
  }
  try {
    std::string path = file;
    if (path.empty()) {
      path = keep.empty() ? (std::filesystem::temp_directory_path() / ("kx_bench_step_" + std::to_string(::getpid()) + ".step")).string() : keep;
      const auto t0 = std::chrono::steady_clock::now();
      write_scene(path, mechanisms, seed);
      std::fprintf(stderr, "wrote %s (%d mechanisms) in %.2f s\n", path.c_str(), mechanisms, seconds_since(t0));
    }
    // Serial and parallel alternately, the best of R each: a busy machine's load falls on both alike.
    kx::Assembly serial, parallel;
    double t1 = 1e300, tn = 1e300, c1 = 1e300, cn = 1e300;
    for (int r = 0; r < repeat; ++r)
      for (const std::size_t threads : {std::size_t{1}, std::size_t{0}}) {
        kx::ReadOptions o;
        o.threads = threads;
        o.tolerance = tolerance;
        const double cpu0 = cpu_seconds();
        const auto t0 = std::chrono::steady_clock::now();
        kx::Assembly a = kx::read_assembly(path, o);
        const double t = seconds_since(t0), c = cpu_seconds() - cpu0;
        (threads == 1 ? t1 : tn) = std::min(threads == 1 ? t1 : tn, t);
        (threads == 1 ? c1 : cn) = std::min(threads == 1 ? c1 : cn, c);
        (threads == 1 ? serial : parallel) = std::move(a);
      }
    double load[1] = {0};
    ::getloadavg(load, 1);
    std::size_t triangles = 0;
    bool same = serial.parts.size() == parallel.parts.size();
    for (std::size_t i = 0; same && i < serial.parts.size(); ++i) {
      triangles += static_cast<std::size_t>(serial.parts[i].F.rows());
      same = serial.parts[i].F == parallel.parts[i].F && serial.parts[i].V == parallel.parts[i].V;
    }
    if (file.empty() && keep.empty()) std::filesystem::remove(path);
    const std::size_t cores = kx::hardware_threads();
    std::printf("| parts | triangles | read, 1 thread (s) | read, %zu threads (s) | speed-up | read CPU, 1 / %zu threads (s) |", cores, cores);
    if (!read_only) std::printf(" extraction (s) | joints | read / extraction |");
    std::printf(" load |\n|---|---|---|---|---|---|%s---|\n", read_only ? "" : "---|---|---|");
    std::printf("| %zu | %zu | %.2f | %.2f | %.2f | %.2f / %.2f |", serial.parts.size(), triangles, t1, tn, t1 / tn, c1, cn);
    if (!read_only) {
      kx::fit::ExtractOptions opt;
      opt.tolerance = tolerance;
      const auto t0 = std::chrono::steady_clock::now();
      const kx::fit::ExtractResult r = kx::gpu::extract(parallel, opt, kx::gpu::parse_backend(backend));
      const double te = seconds_since(t0);
      std::printf(" %.2f | %zu | %.3f |", te, r.model.joints.size(), tn / te);
      std::fprintf(stderr, "extraction backend: %s\n", r.backend.c_str());
    }
    std::printf(" %.1f |\n", load[0]);
    if (!same) {
      std::fprintf(stderr, "the parallel tessellation differs from the serial one\n");
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kx_bench_step: %s\n", e.what());
    return 1;
  }
}
