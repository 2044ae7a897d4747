// Faults around a run, each as a user or a cluster meets it: a batch worker killed while it writes, the
// batch itself killed and resumed, a full disk, a memory limit too small for the input, an output folder
// that cannot be written. None may crash, lose a finished result, redo one, or leave a half-written file.
#include "kx/model/model.h"
#include "kx/synth/synth.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

extern char** environ;

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

void write_mechanism(const std::string& kind, const fs::path& dir, std::uint64_t seed = 3, double resolution = 1) {
  kx::synth::Options o;
  o.seed = seed;
  o.resolution = resolution;
  kx::synth::write_scene(kx::synth::make(kind, o), dir.string());
}

/// kinex started in the background, its output to files in a folder of its own.
class Background {
 public:
  explicit Background(const std::vector<std::string>& args) {
    std::vector<std::string> a{KINEX_BINARY};
    a.insert(a.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& s : a) argv.push_back(s.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, logs_.file("out").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, logs_.file("err").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (posix_spawn(&pid_, a[0].c_str(), &fa, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&fa);
  }
  ~Background() {
    if (pid_ > 0 && !reaped_) {
      ::kill(pid_, SIGKILL);
      wait();
    }
  }
  Background(const Background&) = delete;
  Background& operator=(const Background&) = delete;

  pid_t pid() const { return pid_; }
  /// Its direct children (batch workers).
  std::vector<pid_t> children() const {
    std::vector<pid_t> v;
    std::ifstream in("/proc/" + std::to_string(pid_) + "/task/" + std::to_string(pid_) + "/children");
    for (long p; in >> p;) v.push_back(static_cast<pid_t>(p));
    return v;
  }
  /// Waits for it; its exit code, or 128 + the signal that ended it.
  int wait() {
    int st = 0;
    while (::waitpid(pid_, &st, 0) < 0 && errno == EINTR) {
    }
    reaped_ = true;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  }
  bool running() const {
    if (reaped_) return false;
    siginfo_t info{};
    return ::waitid(P_PID, static_cast<id_t>(pid_), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == 0;
  }
  std::string err() const { return kxt::read_text(logs_.file("err")); }

 private:
  kxt::TempDir logs_;
  pid_t pid_ = -1;
  bool reaped_ = false;
};

/// Files and folders under dir, relative to it.
std::set<std::string> tree(const fs::path& dir) {
  std::set<std::string> s;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    s.insert(fs::relative(it->path(), dir).string());
  return s;
}

bool any_temporary(const fs::path& dir) {
  for (const std::string& f : tree(dir))
    if (f.find(".kinex-tmp-") != std::string::npos) return true;
  return false;
}

/// summary.csv rows by assembly: status and error (the error is the last column and may be quoted).
std::map<std::string, std::pair<std::string, std::string>> statuses(const fs::path& out) {
  std::map<std::string, std::pair<std::string, std::string>> m;
  std::istringstream in(kxt::read_text((out / "summary.csv").string()));
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    const std::size_t a = line.find(','), b = line.find(',', a + 1);
    if (a == std::string::npos || b == std::string::npos) continue;
    std::size_t e = b;
    for (int k = 0; k < 10 && e != std::string::npos; ++k) e = line.find(',', e + 1);
    m[line.substr(0, a)] = {line.substr(a + 1, b - a - 1), e == std::string::npos ? std::string() : line.substr(e + 1)};
  }
  return m;
}

/// A command run in a user and mount namespace of its own (where this system allows one), so that the test
/// can mount a small tmpfs without touching the machine's mounts; empty when that is not possible here.
bool namespaces_available() {
  static const bool ok = kxt::run_shell("unshare -rm sh -c 'mount -t tmpfs -o size=64k tmpfs /mnt'").code == 0;
  return ok;
}

}  // namespace

// A worker SIGKILLed while it writes its outputs (the URDF's meshes, then the URDF, then the JSON): the row is
// `failed` with the signal, no temporary and no file of that unfinished output is left, and the next run of
// the same command does the assembly again and finishes it.
TEST(Faults, WorkerKilledMidWriteLeavesNoPartialFileAndIsRetried) {
  kxt::TempDir tmp;
  // About 120 k triangles over twelve parts: the meshes take long enough to write for the test to catch a
  // temporary file, and the extraction is short.
  write_mechanism("scene", tmp.path() / "in" / "scene", 3, 1.5);
  const fs::path out = tmp.path() / "out";
  const std::vector<std::string> cmd = {"batch", (tmp.path() / "in" / "scene").string(), "--out", out.string(), "--format", "json,urdf",
                                        "--backend", "cpu", "--jobs", "1"};
  bool caught = false;
  for (int attempt = 0; attempt < 6 && !caught; ++attempt) {
    fs::remove_all(out);
    Background batch(cmd);
    ASSERT_GT(batch.pid(), 0);
    const fs::path dir = out / "scene";
    const auto t0 = Clock::now();
    while (batch.running() && Clock::now() - t0 < std::chrono::seconds(120)) {
      // The batch makes the folder; the worker writes into it only once its model is extracted.
      if (!tree(dir).empty()) {
        for (pid_t w : batch.children()) ::kill(-w, SIGKILL), ::kill(w, SIGKILL);
        caught = true;
        break;
      }
    }
    const int code = batch.wait();
    if (!caught) continue;  // the worker finished between two looks: try again
    EXPECT_EQ(code, 4) << batch.err();
    const auto rows = statuses(out);
    ASSERT_EQ(rows.count("scene"), 1u) << batch.err();
    EXPECT_EQ(rows.at("scene").first, "failed");
    EXPECT_NE(rows.at("scene").second.find("crashed (signal 9"), std::string::npos) << rows.at("scene").second;
    EXPECT_FALSE(any_temporary(out));
    EXPECT_FALSE(fs::exists(dir / "model.json"));
    EXPECT_FALSE(fs::exists(dir / "model.urdf"));
    EXPECT_FALSE(fs::exists(dir / "model_meshes")) << "meshes without their URDF";
  }
  ASSERT_TRUE(caught) << "the worker was never caught writing";
  // Resume: the failed row is run again and completes.
  const kxt::Run r = kxt::run_kinex(cmd);
  EXPECT_EQ(r.code, 0) << r.err;
  const auto rows = statuses(out);
  EXPECT_EQ(rows.at("scene").first, "ok");
  EXPECT_TRUE(fs::exists(out / "scene" / "model.json"));
  EXPECT_TRUE(fs::exists(out / "scene" / "model.urdf"));
  EXPECT_FALSE(any_temporary(out));
}

// The batch itself SIGKILLed (a lost node, an OOM killer): its workers go with it, nothing it finished is
// lost, and the same command then skips every finished assembly and runs only the rest.
TEST(Faults, KilledBatchResumesWithNothingLostAndNothingRedone) {
  kxt::TempDir tmp;
  const char* kinds[] = {"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance"};
  for (int i = 0; i < 6; ++i) write_mechanism(kinds[i], tmp.path() / "in" / kinds[i], 10 + static_cast<std::uint64_t>(i), 2.5);
  const fs::path out = tmp.path() / "out";
  const std::vector<std::string> cmd = {"batch", "--each", (tmp.path() / "in").string(), "--out", out.string(), "--backend", "cpu",
                                        "--jobs", "2"};
  std::map<std::string, std::pair<std::string, std::string>> before;
  {
    Background batch(cmd);
    ASSERT_GT(batch.pid(), 0);
    const auto t0 = Clock::now();
    // Kill it once two assemblies are recorded, while others are still running.
    while (batch.running() && Clock::now() - t0 < std::chrono::seconds(300)) {
      before = statuses(out);
      if (before.size() >= 2) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ASSERT_TRUE(batch.running()) << "the batch finished before it could be killed:\n" << batch.err();
    const std::vector<pid_t> workers = batch.children();
    ::kill(batch.pid(), SIGKILL);
    EXPECT_EQ(batch.wait(), 128 + SIGKILL);
    before = statuses(out);
    // Its workers die with it (they are told to on their parent's death).
    for (pid_t w : workers) {
      const auto t1 = Clock::now();
      while (::kill(w, 0) == 0 && Clock::now() - t1 < std::chrono::seconds(10)) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      EXPECT_NE(::kill(w, 0), 0) << "worker " << w << " outlived its batch";
    }
  }
  ASSERT_GE(before.size(), 2u);
  ASSERT_LT(before.size(), 6u);
  for (const auto& [name, row] : before) EXPECT_EQ(row.first, "ok") << name << ": " << row.second;
  // What a finished row wrote is there and whole.
  for (const auto& [name, row] : before) {
    const std::string text = kxt::read_text((out / name / "model.json").string());
    EXPECT_NO_THROW(kx::model_from_json(text, name)) << name;
  }

  const kxt::Run r = kxt::run_kinex(cmd);
  EXPECT_EQ(r.code, 0) << r.err;
  const auto after = statuses(out);
  ASSERT_EQ(after.size(), 6u) << r.err;
  std::size_t ran = 0;
  for (const auto& [name, row] : after) {
    EXPECT_TRUE(row.first == "ok" || row.first == "skipped") << name << ": " << row.first << " " << row.second;
    if (before.count(name)) {
      EXPECT_EQ(row.first, "skipped") << name << " was redone";
    }
    ran += row.first == "ok";
    EXPECT_TRUE(fs::exists(out / name / "model.json")) << name;
  }
  EXPECT_LE(ran, 6 - before.size());
  EXPECT_FALSE(any_temporary(out)) << "temporaries of the killed workers are left";
}

// A batch killed while it renames its summaries leaves a temporary of one of them in OUT: the next batch in
// that folder removes it when its writer is gone, and leaves a live writer's alone.
TEST(Faults, StaleSummaryTemporariesAreRemovedLiveOnesKept) {
  kxt::TempDir tmp;
  write_mechanism("revolute", tmp.path() / "in" / "hinge", 3, 2.5);
  const fs::path out = tmp.path() / "out";
  fs::create_directories(out);
  // A process id that is surely gone: a child that has exited and been reaped.
  const pid_t gone = ::fork();
  if (gone == 0) ::_exit(0);
  ASSERT_GT(gone, 0);
  ::waitpid(gone, nullptr, 0);
  const fs::path stale = out / (".kinex-tmp-" + std::to_string(gone) + "-12345-summary.json");
  const fs::path live = out / (".kinex-tmp-" + std::to_string(::getpid()) + "-678-summary.csv");
  kxt::write_text(stale.string(), "{\"rows\": [");
  kxt::write_text(live.string(), "assembly,status");
  const kxt::Run r = kxt::run_kinex({"batch", "--each", (tmp.path() / "in").string(), "--out", out.string(), "--backend", "cpu"});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(fs::exists(stale)) << "a dead writer's temporary is left";
  EXPECT_TRUE(fs::exists(live)) << "a live writer's temporary was removed";
  EXPECT_EQ(statuses(out).at("hinge").first, "ok");
}

// A full disk: exit 3 with "no space left on device" naming the file, and no half-written file, for extract
// and for batch (whose rows say the same). The disk is a small tmpfs, filled, in a mount namespace of the
// test's own.
TEST(Faults, FullDiskExitsThreeWithNoSpaceAndLeavesNoFile) {
  if (!namespaces_available()) GTEST_SKIP() << "no user and mount namespaces here (unshare -rm)";
  kxt::TempDir tmp;
  write_mechanism("revolute", tmp.path() / "hinge");
  const std::string hinge = (tmp.path() / "hinge").string();
  const std::string disk = tmp.file("disk");
  fs::create_directories(disk);
  const std::string k = kxt::shell_quote(KINEX_BINARY), d = kxt::shell_quote(disk);
  // In the namespace: mount, fill, run kinex (its exit code and the files left are printed on stdout).
  auto in_full_disk = [&](const std::string& kinex_args) {
    return kxt::run_shell("unshare -rm sh -c " +
                          kxt::shell_quote("mount -t tmpfs -o size=64k tmpfs " + d + " && mkdir " + d + "/out && (dd if=/dev/zero of=" + d +
                                           "/filler bs=4k 2>/dev/null; true) && " + k + " " + kinex_args + "; echo exit=$?; cd " + d +
                                           " && find . | sort"));
  };
  const kxt::Run x = in_full_disk("extract " + kxt::shell_quote(hinge) + " --backend cpu -o " + d + "/out/model.json");
  EXPECT_NE(x.out.find("exit=3"), std::string::npos) << x.out << x.err;
  EXPECT_NE(x.err.find(disk + "/out/model.json: write failed: no space left on device"), std::string::npos) << x.err;
  EXPECT_NE(x.out.find("exit=3\n.\n./filler\n./out\n"), std::string::npos) << "files were left:\n" << x.out;
  EXPECT_EQ(x.out.find("kinex-tmp"), std::string::npos) << x.out;

  const kxt::Run b = in_full_disk("batch " + kxt::shell_quote(hinge) + " --backend cpu --out " + d + "/out");
  EXPECT_NE(b.out.find("exit=3"), std::string::npos) << b.out << b.err;
  EXPECT_NE(b.err.find("no space left on device"), std::string::npos) << b.err;
  EXPECT_EQ(b.out.find("kinex-tmp"), std::string::npos) << b.out;
  EXPECT_EQ(b.out.find("model.json"), std::string::npos) << b.out;
  EXPECT_EQ(b.err.find("internal error"), std::string::npos) << b.err;
}

// A memory limit too small for the input (ulimit -v, as a cluster's per-task limit sets it): exit 3 with
// "out of memory", never a crash, for each backend, and nothing written.
TEST(Faults, MemoryLimitExitsThreeWithAClearMessage) {
  kxt::TempDir tmp;
  // About 465 k triangles, which take about 250 MB of address space to extract on the CPU backend.
  write_mechanism("scene", tmp.path() / "big", 3, 4);
  for (const char* backend : {"cpu", "auto", "opencl"}) {
    const kxt::Run r = kxt::run_shell("ulimit -v 150000 && exec " + kxt::shell_quote(KINEX_BINARY) + " extract " +
                                      kxt::shell_quote(tmp.file("big")) + " --backend " + backend + " -o " + kxt::shell_quote(tmp.file("m.json")));
    EXPECT_EQ(r.code, 3) << backend << ":\n" << r.err;
    if (std::string(backend) == "opencl") {
      // Not started under the limit: PoCL's LLVM aborts the process when it runs out of memory.
      EXPECT_NE(r.err.find("kinex: cannot run: --backend opencl: an address-space limit is set (ulimit -v/-d 150000 KiB)"), std::string::npos)
          << r.err;
    } else {
      EXPECT_NE(r.err.find("kinex: cannot run: out of memory"), std::string::npos) << backend << ":\n" << r.err;
    }
    EXPECT_FALSE(fs::exists(tmp.file("m.json")));
  }
}

// An output folder that cannot be written: exit 1 with the path (a read-only file system; a path through a
// file), from extract and from batch.
TEST(Faults, UnwritableOutputFolderNamesThePath) {
  kxt::TempDir tmp;
  write_mechanism("revolute", tmp.path() / "hinge");
  const std::string hinge = (tmp.path() / "hinge").string();
  kxt::write_text(tmp.file("file"), "x");
  const kxt::Run x = kxt::run_kinex({"extract", hinge, "--backend", "cpu", "-o", tmp.file("file") + "/model.json"});
  EXPECT_EQ(x.code, 1) << x.err;
  EXPECT_NE(x.err.find(tmp.file("file") + "/model.json: cannot write"), std::string::npos) << x.err;
  const kxt::Run b = kxt::run_kinex({"batch", hinge, "--backend", "cpu", "--out", tmp.file("file") + "/out"});
  EXPECT_EQ(b.code, 1) << b.err;
  EXPECT_NE(b.err.find(tmp.file("file") + "/out: cannot create the output folder"), std::string::npos) << b.err;

  if (!namespaces_available()) GTEST_SKIP() << "no user and mount namespaces here (unshare -rm) for a read-only folder";
  const std::string ro = tmp.file("ro");
  fs::create_directories(ro);
  const std::string q = kxt::shell_quote(ro);
  const kxt::Run r = kxt::run_shell("unshare -rm sh -c " +
                                    kxt::shell_quote("mount -t tmpfs -o ro,size=64k tmpfs " + q + " && " + kxt::shell_quote(KINEX_BINARY) +
                                                     " extract " + kxt::shell_quote(hinge) + " --backend cpu -o " + q + "/model.json"));
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find(ro + "/model.json: cannot write (Read-only file system)"), std::string::npos) << r.err;
  const kxt::Run rb = kxt::run_shell("unshare -rm sh -c " +
                                     kxt::shell_quote("mount -t tmpfs -o ro,size=64k tmpfs " + q + " && " + kxt::shell_quote(KINEX_BINARY) +
                                                      " batch " + kxt::shell_quote(hinge) + " --backend cpu --out " + q + "/out"));
  EXPECT_EQ(rb.code, 1) << rb.err;
  EXPECT_NE(rb.err.find(ro + "/out: cannot create the output folder (Read-only file system)"), std::string::npos) << rb.err;
}
