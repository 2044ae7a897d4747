// kinex batch as a Slurm job array, on a real one-node Slurm (scripts/slurm-local.sh) running the README's
// recipe (scripts/kinex-array.sbatch): every task completes, the merged summary holds every assembly in
// input order, a second submission skips what is done, and a cancelled task is finished by a re-run.
// Skipped, with the reason, where Slurm cannot start here.
#include "kx/synth/synth.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

/// A one-node Slurm of its own for the life of the object: scripts/slurm-local.sh, which stops everything
/// it started when its stdin (the write end held here) closes, also when this process dies.
class LocalSlurm {
 public:
  explicit LocalSlurm(const fs::path& dir) : dir_(dir) {
    if (kxt::run_shell("command -v slurmctld && command -v slurmd && command -v munged && command -v sbatch").code != 0) {
      reason_ = "slurm-wlm or munge is not installed (scripts/setup-debian.sh installs them)";
      return;
    }
    const std::string cmd = kxt::shell_quote(std::string(KINEX_SOURCE_DIR) + "/scripts/slurm-local.sh") + " --dir " + kxt::shell_quote(dir.string()) +
                            " >" + kxt::shell_quote((dir.parent_path() / "slurm-local.log").string()) + " 2>&1";
    pipe_ = ::popen(cmd.c_str(), "we");
    if (!pipe_) {
      reason_ = "cannot run scripts/slurm-local.sh";
      return;
    }
    const auto t0 = Clock::now();
    while (Clock::now() - t0 < std::chrono::seconds(90)) {
      if (fs::exists(dir / "ready")) {
        ready_ = true;
        return;
      }
      if (fs::exists(dir / "failed")) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    reason_ = "Slurm did not start: " + kxt::read_text((dir / "failed").string()) + kxt::read_text((dir.parent_path() / "slurm-local.log").string());
  }
  ~LocalSlurm() {
    if (pipe_) ::pclose(pipe_);  // the script stops the jobs and daemons, then exits
  }
  LocalSlurm(const LocalSlurm&) = delete;
  LocalSlurm& operator=(const LocalSlurm&) = delete;

  bool ready() const { return ready_; }
  const std::string& reason() const { return reason_; }
  /// A command line run against this Slurm.
  kxt::Run run(const std::string& command) const {
    return kxt::run_shell("export SLURM_CONF=" + kxt::shell_quote((dir_ / "slurm.conf").string()) + "; " + command);
  }

 private:
  fs::path dir_;
  FILE* pipe_ = nullptr;
  bool ready_ = false;
  std::string reason_;
};

/// Twenty assemblies a00..a19 under in/: eighteen small mechanisms, a07 with an empty STL, a14 with a
/// truncated one. With four shards, shard 2 holds a01, a05, a09, a13, a17; `slow` makes a17 a scene that
/// takes several seconds.
void write_inputs(const fs::path& in, bool slow) {
  const char* kinds[] = {"revolute", "cylindrical", "channel", "dshaft", "captured"};
  for (int i = 0; i < 20; ++i) {
    char name[8];
    std::snprintf(name, sizeof name, "a%02d", i);
    const fs::path dir = in / name;
    if (i == 7) {
      fs::create_directories(dir);
      kxt::write_text((dir / "empty.stl").string(), "");
      continue;
    }
    kx::synth::Options o;
    o.seed = static_cast<std::uint64_t>(i + 1);
    o.resolution = 0.3;
    std::string kind = kinds[i % 5];
    if (slow && i == 17) {
      kind = "scene";
      o.resolution = 1.2;
    }
    kx::synth::write_scene(kx::synth::make(kind, o), dir.string());
    if (i == 14) {
      for (const auto& e : fs::directory_iterator(dir))
        if (e.path().extension() == ".stl") {
          fs::resize_file(e.path(), 100);  // the header, the count and part of a triangle
          break;
        }
    }
  }
}

/// summary.csv of OUT: assembly -> status, in file order.
std::vector<std::pair<std::string, std::string>> statuses(const fs::path& out) {
  std::vector<std::pair<std::string, std::string>> v;
  std::istringstream in(kxt::read_text((out / "summary.csv").string()));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("assembly,status,", 0), 0u) << line;
  while (std::getline(in, line)) {
    const std::size_t a = line.find(','), b = line.find(',', a + 1);
    v.emplace_back(line.substr(0, a), line.substr(a + 1, b - a - 1));
  }
  return v;
}

std::map<std::string, int> count(const std::vector<std::pair<std::string, std::string>>& rows) {
  std::map<std::string, int> n;
  for (const auto& [name, status] : rows) ++n[status];
  return n;
}

class Slurm : public ::testing::Test {
 protected:
  void SetUp() override {
    in_ = tmp_.path() / "in";
    out_ = tmp_.path() / "out";
    logs_ = tmp_.path() / "logs";
    fs::create_directories(logs_);
  }

  /// sbatch of the README's recipe: four array tasks of one CPU over in/ into out/. Returns the job id.
  std::string submit(const LocalSlurm& slurm, bool wait) const {
    const std::string cmd = std::string("KINEX=") + kxt::shell_quote(KINEX_BINARY) + " sbatch --parsable" + (wait ? " --wait" : "") +
                            " --array=1-4 --cpus-per-task=1 --output=" + kxt::shell_quote((logs_ / "%A_%a.log").string()) + " " +
                            kxt::shell_quote(std::string(KINEX_SOURCE_DIR) + "/scripts/kinex-array.sbatch") + " " + kxt::shell_quote(in_.string()) +
                            " " + kxt::shell_quote(out_.string()) + " --backend cpu";
    const kxt::Run r = slurm.run(cmd);
    EXPECT_EQ(r.code, 0) << cmd << "\n" << r.out << r.err;
    std::string id = r.out.substr(0, r.out.find_first_of(";\n"));
    EXPECT_TRUE(std::regex_match(id, std::regex("[0-9]+"))) << r.out;
    return id;
  }

  /// The array's tasks as the controller lists them: task id -> {job id, state}.
  std::map<int, std::pair<std::string, std::string>> tasks(const LocalSlurm& slurm, const std::string& job) const {
    std::map<int, std::pair<std::string, std::string>> t;
    const kxt::Run r = slurm.run("scontrol -o show job " + job);
    EXPECT_EQ(r.code, 0) << r.err;
    std::istringstream in(r.out);
    const std::regex id(" ?JobId=([0-9]+) "), task(" ArrayTaskId=([0-9]+) "), state(" JobState=([A-Z_]+) ");
    for (std::string line; std::getline(in, line);) {
      std::smatch a, b, c;
      if (std::regex_search(line, a, id) && std::regex_search(line, b, task) && std::regex_search(line, c, state))
        t[std::stoi(b[1])] = {a[1], c[1]};
    }
    return t;
  }

  /// sacct's view (job completion records; there is no accounting database): job id -> "STATE exitcode".
  std::map<std::string, std::string> sacct(const LocalSlurm& slurm) const {
    std::map<std::string, std::string> m;
    // Slurm 22.05's reader of its own completion file warns on stderr about the array fields it wrote.
    const kxt::Run r = slurm.run("sacct -c -n -P --format=JobID,State,ExitCode");
    EXPECT_EQ(r.code, 0) << r.err;
    std::istringstream in(r.out);
    for (std::string line; std::getline(in, line);) {
      const std::size_t a = line.find('|'), b = line.find('|', a + 1);
      if (a == std::string::npos || b == std::string::npos) continue;
      m[line.substr(0, a)] = line.substr(a + 1, b - a - 1) + " " + line.substr(b + 1);
    }
    return m;
  }

  /// Every task of the job ended COMPLETED, with exit code 0, in scontrol and in sacct.
  void expect_all_completed(const LocalSlurm& slurm, const std::string& job) const {
    const auto t = tasks(slurm, job);
    ASSERT_EQ(t.size(), 4u);
    // sacct reads the completion file, written as each task ends: wait for all four records.
    std::map<std::string, std::string> acct;
    for (int i = 0; i < 100; ++i) {
      acct = sacct(slurm);
      bool all = true;
      for (const auto& [k, js] : t) all = all && acct.count(js.first);
      if (all) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    for (const auto& [k, js] : t) {
      EXPECT_EQ(js.second, "COMPLETED") << "task " << k << ": " << kxt::read_text((logs_ / (job + "_" + std::to_string(k) + ".log")).string());
      EXPECT_EQ(acct[js.first], "COMPLETED 0:0") << "task " << k << " (job " << js.first << ")";
    }
  }

  kxt::TempDir tmp_;
  fs::path in_, out_, logs_;
};

}  // namespace

TEST_F(Slurm, ArrayOfFourShardsMergesAndResumes) {
  const auto t0 = Clock::now();
  write_inputs(in_, false);
  LocalSlurm slurm(tmp_.path() / "slurm");
  if (!slurm.ready()) GTEST_SKIP() << slurm.reason();

  const std::string job = submit(slurm, false);
  // The merge as a job of its own, run once every task has ended with 0 (the README's recipe); sbatch
  // --wait exits with the job's exit code, the merge's: 4 for the two malformed assemblies.
  const std::string merge_log = (logs_ / "merge.log").string();
  const kxt::Run mj = slurm.run("sbatch --wait --dependency=afterok:" + job + " --output=" + kxt::shell_quote(merge_log) + " --wrap " +
                                kxt::shell_quote(kxt::shell_quote(KINEX_BINARY) + " batch --merge " + kxt::shell_quote(out_.string())));
  EXPECT_EQ(mj.code, 4) << mj.out << mj.err << kxt::read_text(merge_log);
  expect_all_completed(slurm, job);
  const std::string log = kxt::read_text(merge_log);
  EXPECT_NE(log.find("20 assemblies from 4 shards: 18 ok, 0 skipped, 2 failed, 0 timed out"), std::string::npos) << log;
  auto rows = statuses(out_);
  ASSERT_EQ(rows.size(), 20u);
  for (int i = 0; i < 20; ++i) {
    char name[8];
    std::snprintf(name, sizeof name, "a%02d", i);
    EXPECT_EQ(rows[static_cast<std::size_t>(i)].first, name);  // input order
    EXPECT_EQ(rows[static_cast<std::size_t>(i)].second, i == 7 || i == 14 ? "failed" : "ok") << name;
  }
  EXPECT_EQ(count(rows)["ok"], 18);
  const std::string csv = kxt::read_text((out_ / "summary.csv").string());
  EXPECT_NE(csv.find("empty.stl"), std::string::npos);
  const auto mtime = fs::last_write_time(out_ / "a03" / "model.json");

  // The same submission again: every done assembly is skipped, the malformed ones are tried again.
  const std::string again = submit(slurm, true);
  EXPECT_NE(again, job);
  expect_all_completed(slurm, again);
  const auto m = kxt::run_kinex({"batch", "--merge", out_.string()});
  EXPECT_EQ(m.code, 4) << m.err;
  EXPECT_NE(m.err.find("20 assemblies from 4 shards: 0 ok, 18 skipped, 2 failed, 0 timed out"), std::string::npos) << m.err;
  rows = statuses(out_);
  ASSERT_EQ(rows.size(), 20u);
  EXPECT_EQ(count(rows)["skipped"], 18);
  EXPECT_EQ(fs::last_write_time(out_ / "a03" / "model.json"), mtime);
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("Slurm.ArrayOfFourShardsMergesAndResumes: %.1f s\n", secs);
  EXPECT_LT(secs, 180.0);
}

TEST_F(Slurm, CancelledTaskIsFinishedByARerun) {
  const auto t0 = Clock::now();
  write_inputs(in_, true);
  LocalSlurm slurm(tmp_.path() / "slurm");
  if (!slurm.ready()) GTEST_SKIP() << slurm.reason();

  const std::string job = submit(slurm, false);
  // Cancel task 2 once it has finished its first assembly: it is then on its way to the slow a17.
  bool started = false;
  for (int i = 0; i < 1200 && !started; ++i) {
    started = fs::exists(out_ / "a01" / "model.json");
    if (!started) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(started) << "task 2 did not finish a01 within 60 s";
  const kxt::Run c = slurm.run("scancel " + job + "_2");
  EXPECT_EQ(c.code, 0) << c.err;
  // Wait for the whole array to end.
  for (int i = 0; i < 1200; ++i) {
    if (slurm.run("squeue -h -j " + job).out.empty()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  auto t = tasks(slurm, job);
  ASSERT_EQ(t.size(), 4u);
  EXPECT_EQ(t[2].second, "CANCELLED");
  for (int k : {1, 3, 4}) EXPECT_EQ(t[k].second, "COMPLETED") << "task " << k;
  std::map<std::string, std::string> acct;
  for (int i = 0; i < 100 && acct.count(t[2].first) == 0; ++i) {
    acct = sacct(slurm);
    if (acct.count(t[2].first) == 0) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(acct[t[2].first].rfind("CANCELLED", 0), 0u) << acct[t[2].first];
  EXPECT_FALSE(fs::exists(out_ / "a17" / "model.json"));

  // The merge names the unfinished shard and writes nothing.
  auto m = kxt::run_kinex({"batch", "--merge", out_.string()});
  EXPECT_EQ(m.code, 1) << m.err;
  EXPECT_NE(m.err.find("1 of 4 shards missing or unfinished"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("2/4 (unfinished: "), std::string::npos) << m.err;
  EXPECT_FALSE(fs::exists(out_ / "summary.csv"));

  // The whole array again: the three finished shards skip everything, shard 2 finishes the rest.
  const std::string again = submit(slurm, true);
  expect_all_completed(slurm, again);
  m = kxt::run_kinex({"batch", "--merge", out_.string()});
  EXPECT_EQ(m.code, 4) << m.err;
  const auto rows = statuses(out_);
  ASSERT_EQ(rows.size(), 20u);
  EXPECT_EQ(rows[17].first, "a17");
  EXPECT_EQ(rows[17].second, "ok");
  EXPECT_EQ(rows[1].second, "skipped");  // done before the cancel
  EXPECT_EQ(rows[0].second, "skipped");
  auto n = count(rows);
  EXPECT_EQ(n.at("failed"), 2);
  EXPECT_EQ(n["ok"] + n["skipped"], 18);
  EXPECT_GE(n["ok"], 1);
  EXPECT_TRUE(fs::exists(out_ / "a17" / "model.json"));
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("Slurm.CancelledTaskIsFinishedByARerun: %.1f s\n", secs);
  EXPECT_LT(secs, 180.0);
}
