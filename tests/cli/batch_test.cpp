// kinex batch (CLI.md, "kinex batch"): one worker per assembly, summaries, resume, shards, names, time limits.
#include "kx/model/model.h"
#include "kx/synth/synth.h"
#include "testutil.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

namespace fs = std::filesystem;
using kxt::run_kinex;

namespace {

const std::vector<std::string> kColumns = {"assembly", "status",  "parts",       "links", "joints",      "revolute", "prismatic",
                                           "cylindrical", "other", "needs_check", "worst_rms", "seconds", "error"};

std::string slurp(const fs::path& path) { return kxt::read_text(path.string()); }

/// One CSV record per line (the summaries never break a field across lines); quoted fields allowed.
std::vector<std::vector<std::string>> read_csv(const fs::path& path) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(slurp(path));
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> f(1);
    bool quoted = false;
    for (std::size_t i = 0; i < line.size(); ++i) {
      const char c = line[i];
      if (quoted) {
        if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') f.back() += '"', ++i;
        else if (c == '"') quoted = false;
        else f.back() += c;
      } else if (c == '"') {
        quoted = true;
      } else if (c == ',') {
        f.emplace_back();
      } else {
        f.back() += c;
      }
    }
    rows.push_back(f);
  }
  return rows;
}

/// Rows of summary.csv (or of another summary in OUT, such as a shard's) by assembly, each a map
/// column -> value; checks the header on the way.
std::map<std::string, std::map<std::string, std::string>> summary(const fs::path& out, const std::string& file = "summary.csv") {
  const auto csv = read_csv(out / file);
  std::map<std::string, std::map<std::string, std::string>> rows;
  EXPECT_FALSE(csv.empty());
  if (csv.empty()) return rows;
  EXPECT_EQ(csv[0], kColumns);
  for (std::size_t i = 1; i < csv.size(); ++i) {
    EXPECT_EQ(csv[i].size(), kColumns.size()) << "row " << i;
    std::map<std::string, std::string> r;
    for (std::size_t k = 0; k < kColumns.size() && k < csv[i].size(); ++k) r[kColumns[k]] = csv[i][k];
    rows[r["assembly"]] = r;
  }
  return rows;
}

std::set<std::string> statuses(const std::map<std::string, std::map<std::string, std::string>>& rows) {
  std::set<std::string> s;
  for (const auto& [name, r] : rows) s.insert(r.at("status"));
  return s;
}

void write_mechanism(const std::string& kind, const fs::path& dir, std::uint64_t seed = 3) {
  kx::synth::Options o;
  o.seed = seed;
  kx::synth::write_scene(kx::synth::make(kind, o), dir.string());
}

std::map<std::string, int> types_of(const kx::Model& m) {
  std::map<std::string, int> n;
  for (const auto& j : m.joints) ++n[kx::to_string(j.type)];
  return n;
}

std::vector<std::string> args(std::vector<std::string> a) {
  for (const char* x : {"--backend", "cpu", "--jobs", "2"}) a.emplace_back(x);
  return a;
}

std::set<std::string> entries(const fs::path& dir) {
  std::set<std::string> s;
  for (const auto& e : fs::directory_iterator(dir)) s.insert(e.path().filename().string());
  return s;
}

/// Three mechanisms and one folder holding an empty STL, under in/.
class BatchTest : public ::testing::Test {
 protected:
  void SetUp() override {
    in_ = tmp_.path() / "in";
    write_mechanism("revolute", in_ / "hinge");
    write_mechanism("cylindrical", in_ / "rod");
    write_mechanism("channel", in_ / "slide");
    fs::create_directories(in_ / "bad");
    kxt::write_text((in_ / "bad" / "empty.stl").string(), "");
  }
  fs::path out(const std::string& name) const { return tmp_.path() / name; }

  kxt::TempDir tmp_;
  fs::path in_;
};

}  // namespace

TEST_F(BatchTest, RowsModelsResumeAndForce) {
  const fs::path out = this->out("out");
  auto r = run_kinex(args({"batch", "--each", in_.string(), "--out", out.string()}));
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_TRUE(r.out.empty());

  auto rows = summary(out);
  ASSERT_EQ(rows.size(), 4u);
  for (const std::string name : {"hinge", "rod", "slide"}) {
    SCOPED_TRACE(name);
    const auto& row = rows[name];
    EXPECT_EQ(row.at("status"), "ok");
    EXPECT_EQ(row.at("error"), "");
    const kx::Model truth = kx::model_from_json(slurp(in_ / name / "truth.json"), name);
    const kx::Model model = kx::model_from_json(slurp(out / name / "model.json"), name);  // valid
    auto t = types_of(truth);
    EXPECT_EQ(types_of(model), t);
    EXPECT_EQ(row.at("parts"), std::to_string(truth.parts.size()));
    EXPECT_EQ(row.at("links"), std::to_string(truth.links.size()));
    EXPECT_EQ(row.at("joints"), std::to_string(truth.joints.size()));
    EXPECT_EQ(row.at("revolute"), std::to_string(t["revolute"]));
    EXPECT_EQ(row.at("prismatic"), std::to_string(t["prismatic"]));
    EXPECT_EQ(row.at("cylindrical"), std::to_string(t["cylindrical"]));
    EXPECT_EQ(row.at("other"), "0");
    EXPECT_FALSE(row.at("worst_rms").empty());
    EXPECT_GT(std::stod(row.at("seconds")), 0.0);
  }
  EXPECT_EQ(rows["hinge"].at("revolute"), "1");
  EXPECT_EQ(rows["rod"].at("cylindrical"), "1");
  EXPECT_EQ(rows["slide"].at("prismatic"), "1");
  EXPECT_EQ(rows["bad"].at("status"), "failed");
  EXPECT_NE(rows["bad"].at("error").find("empty.stl"), std::string::npos) << rows["bad"].at("error");
  EXPECT_EQ(rows["bad"].at("parts"), "");
  EXPECT_FALSE(fs::exists(out / "bad"));  // a failure leaves nothing behind

  // summary.json: the same rows, in sorted input order, with exactly the columns.
  const auto j = nlohmann::ordered_json::parse(slurp(out / "summary.json"));
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 4u);
  std::vector<std::string> order;
  for (const auto& row : j) {
    std::vector<std::string> keys;
    for (const auto& [k, v] : row.items()) keys.push_back(k);
    EXPECT_EQ(keys, kColumns);
    order.push_back(row["assembly"]);
  }
  EXPECT_EQ(order, (std::vector<std::string>{"bad", "hinge", "rod", "slide"}));
  EXPECT_EQ(j[1]["revolute"], 1);
  EXPECT_TRUE(j[0]["parts"].is_null());
  EXPECT_NE(j[0]["error"].get<std::string>().find("empty.stl"), std::string::npos);

  // Plain log lines (stderr is not a terminal): one per assembly with its status, no bar.
  EXPECT_EQ(r.err.find('\r'), std::string::npos);
  EXPECT_EQ(r.err.find('\033'), std::string::npos);
  for (const std::string line : {"ok      hinge ", "ok      rod ", "ok      slide ", "failed  bad "})
    EXPECT_NE(r.err.find(line), std::string::npos) << line << " in\n" << r.err;

  // Rerun: complete outputs are skipped, the failed one is retried (and fails again).
  const auto mtime = fs::last_write_time(out / "hinge" / "model.json");
  r = run_kinex(args({"batch", "--each", in_.string(), "--out", out.string()}));
  EXPECT_EQ(r.code, 4) << r.err;
  rows = summary(out);
  ASSERT_EQ(rows.size(), 4u);
  for (const std::string name : {"hinge", "rod", "slide"}) {
    EXPECT_EQ(rows[name].at("status"), "skipped") << name;
    EXPECT_NE(rows[name].at("joints"), "") << name;
  }
  EXPECT_EQ(rows["hinge"].at("revolute"), "1");
  EXPECT_EQ(rows["bad"].at("status"), "failed");
  EXPECT_EQ(fs::last_write_time(out / "hinge" / "model.json"), mtime);

  // Once the bad input is fixed (here: gone), everything is done: exit 0.
  fs::remove_all(in_ / "bad");
  r = run_kinex(args({"batch", "--each", in_.string(), "--out", out.string()}));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(statuses(summary(out)), std::set<std::string>{"skipped"});

  // A damaged output is not complete: that one assembly is redone.
  kxt::write_text((out / "rod" / "model.json").string(), "{\"format\": ");
  r = run_kinex(args({"batch", "--each", in_.string(), "--out", out.string()}));
  EXPECT_EQ(r.code, 0) << r.err;
  rows = summary(out);
  EXPECT_EQ(rows["rod"].at("status"), "ok");
  EXPECT_EQ(rows["hinge"].at("status"), "skipped");
  kx::model_from_json(slurp(out / "rod" / "model.json"), "rod");

  // --force redoes everything.
  r = run_kinex(args({"batch", "--each", in_.string(), "--out", out.string(), "--force"}));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(statuses(summary(out)), std::set<std::string>{"ok"});

  // No temporary files anywhere.
  for (const auto& e : fs::recursive_directory_iterator(out))
    EXPECT_EQ(e.path().filename().string().find(".kinex-tmp"), std::string::npos) << e.path();
}

TEST_F(BatchTest, ShardsPartitionTheSortedInputs) {
  const auto a = run_kinex(args({"batch", "--each", in_.string(), "--out", out("s1").string(), "--shard", "1/2"}));
  const auto b = run_kinex(args({"batch", "--each", in_.string(), "--out", out("s2").string(), "--shard", "2/2"}));
  EXPECT_EQ(a.code, 4) << a.err;  // sorted: bad, hinge, rod, slide; shard 1 holds bad and rod
  EXPECT_EQ(b.code, 0) << b.err;
  // A shard's summaries carry its name (shards may share OUT; kinex batch --merge joins them).
  std::set<std::string> one, two;
  for (const auto& [name, r] : summary(out("s1"), "summary.shard-1-of-2.csv")) one.insert(name);
  for (const auto& [name, r] : summary(out("s2"), "summary.shard-2-of-2.csv")) two.insert(name);
  EXPECT_EQ(one, (std::set<std::string>{"bad", "rod"}));
  EXPECT_EQ(two, (std::set<std::string>{"hinge", "slide"}));
  EXPECT_EQ(entries(out("s1")), (std::set<std::string>{"rod", "summary.shard-1-of-2.csv", "summary.shard-1-of-2.json",
                                                       "summary.shard-1-of-2.run.json"}));
  EXPECT_TRUE(fs::exists(out("s1") / "rod" / "model.json"));
  // More shards than inputs: an empty shard is done.
  const auto c = run_kinex(args({"batch", "--each", in_.string(), "--out", out("s9").string(), "--shard", "9/9"}));
  EXPECT_EQ(c.code, 0) << c.err;
  EXPECT_EQ(summary(out("s9"), "summary.shard-9-of-9.csv").size(), 0u);
  // 1/1 is the whole run: summary.csv, as without --shard.
  const auto d = run_kinex(args({"batch", "--each", in_.string(), "--out", out("s1of1").string(), "--shard", "1/1"}));
  EXPECT_EQ(d.code, 4) << d.err;
  EXPECT_EQ(summary(out("s1of1")).size(), 4u);
  EXPECT_FALSE(fs::exists(out("s1of1") / "summary.shard-1-of-1.run.json"));
}

TEST_F(BatchTest, QuietPrintsNothing) {
  fs::remove_all(in_ / "bad");
  const auto r = run_kinex(args({"batch", "--each", in_.string(), "--out", out("q").string(), "--quiet"}));
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(summary(out("q")).size(), 3u);
}

TEST(Batch, DuplicateAndHostileNamesStayInsideOut) {
  kxt::TempDir tmp;
  const fs::path in = tmp.path() / "in";
  write_mechanism("revolute", in / "a" / "mech", 1);
  write_mechanism("channel", in / "b" / "mech", 2);
  write_mechanism("revolute", in / "c" / "my .. parts ..", 4);
  const fs::path out = tmp.path() / "box" / "out";
  const auto r = run_kinex(args({"batch", (in / "b" / "mech").string(), (in / "a" / "mech/").string(),
                                 (in / "c" / "my .. parts ..").string(), (in / "nowhere").string(), "--out", out.string()}));
  EXPECT_EQ(r.code, 4) << r.err;  // the missing input is a failed row; the others are written
  const auto rows = summary(out);
  ASSERT_EQ(rows.size(), 4u);
  // Sorted path order names a/mech "mech" and b/mech "mech_2".
  EXPECT_EQ(rows.at("mech").at("revolute"), "1");
  EXPECT_EQ(rows.at("mech_2").at("prismatic"), "1");
  EXPECT_EQ(rows.at("nowhere").at("status"), "failed");
  EXPECT_NE(rows.at("nowhere").at("error").find("nowhere"), std::string::npos);
  std::string hostile;
  for (const auto& [name, row] : rows)
    if (name.rfind("my", 0) == 0) hostile = name;
  ASSERT_FALSE(hostile.empty());
  EXPECT_EQ(rows.at(hostile).at("status"), "ok");
  EXPECT_EQ(hostile.find(' '), std::string::npos);
  EXPECT_EQ(hostile.find('/'), std::string::npos);
  EXPECT_NE(hostile, "..");
  EXPECT_TRUE(fs::exists(out / hostile / "model.json"));
  // Nothing beside OUT, and OUT holds only the assemblies' folders and the summaries.
  EXPECT_EQ(entries(tmp.path() / "box"), std::set<std::string>{"out"});
  EXPECT_EQ(entries(out), (std::set<std::string>{"mech", "mech_2", hostile, "summary.csv", "summary.json"}));
  for (const auto& e : fs::recursive_directory_iterator(out)) {
    const auto rel = fs::relative(fs::weakly_canonical(e.path()), fs::weakly_canonical(out));
    EXPECT_NE(*rel.begin(), "..") << e.path();
  }
}

TEST(Batch, JsonAndUrdfFormats) {
  kxt::TempDir tmp;
  write_mechanism("revolute", tmp.path() / "in" / "hinge");
  const fs::path out = tmp.path() / "out";
  auto r = run_kinex(args({"batch", (tmp.path() / "in" / "hinge").string(), "--out", out.string(), "--format", "json,urdf"}));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::is_regular_file(out / "hinge" / "model.json"));
  EXPECT_TRUE(fs::is_regular_file(out / "hinge" / "model.urdf"));
  EXPECT_FALSE(fs::is_empty(out / "hinge" / "model_meshes"));
  kx::model_from_json(slurp(out / "hinge" / "model.json"), "model.json");
  EXPECT_NE(slurp(out / "hinge" / "model.urdf").find("</robot>"), std::string::npos);
  if (std::system("command -v check_urdf >/dev/null 2>&1") == 0) {
    const std::string cmd = "check_urdf '" + (out / "hinge" / "model.urdf").string() + "' >/dev/null 2>&1";
    EXPECT_EQ(std::system(cmd.c_str()), 0);
  }
  // URDF only: complete too, and a rerun skips it with the counts of the earlier run.
  const fs::path out2 = tmp.path() / "out2";
  r = run_kinex(args({"batch", (tmp.path() / "in" / "hinge").string(), "--out", out2.string(), "--format", "urdf"}));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(fs::exists(out2 / "hinge" / "model.json"));
  r = run_kinex(args({"batch", (tmp.path() / "in" / "hinge").string(), "--out", out2.string(), "--format", "urdf"}));
  EXPECT_EQ(r.code, 0) << r.err;
  const auto rows = summary(out2);
  EXPECT_EQ(rows.at("hinge").at("status"), "skipped");
  EXPECT_EQ(rows.at("hinge").at("revolute"), "1");
  // A URDF whose mesh is gone is not complete.
  for (const auto& e : fs::directory_iterator(out2 / "hinge" / "model_meshes")) fs::remove(e.path());
  r = run_kinex(args({"batch", (tmp.path() / "in" / "hinge").string(), "--out", out2.string(), "--format", "urdf"}));
  EXPECT_EQ(summary(out2).at("hinge").at("status"), "ok");
}

TEST(Batch, EverySimulatorFormatOnceFromOneTree) {
  kxt::TempDir tmp;
  write_mechanism("cylindrical", tmp.path() / "in" / "slide");
  const fs::path out = tmp.path() / "out";
  const std::vector<std::string> cmd = {"batch", (tmp.path() / "in" / "slide").string(), "--out", out.string(), "--format",
                                        "html,sdf,mjcf,urdf,json", "--density", "2700"};
  auto r = run_kinex(args(cmd));
  ASSERT_EQ(r.code, 0) << r.err;
  const fs::path d = out / "slide";
  std::set<std::string> entries;
  for (const auto& e : fs::directory_iterator(d)) entries.insert(e.path().filename().string());
  EXPECT_EQ(entries, (std::set<std::string>{"model.json", "model.urdf", "model.xml", "model.sdf", "model.html", "model_meshes"}));
  EXPECT_NE(slurp(d / "model.xml").find("</mujoco>"), std::string::npos);
  EXPECT_NE(slurp(d / "model.sdf").find("<sdf version=\"1.9\">"), std::string::npos);
  EXPECT_NE(slurp(d / "model.html").find("</html>"), std::string::npos);
  // --density reaches the inertials: the same link's mass in the URDF and the MJCF, 2.7 times water's.
  EXPECT_NE(slurp(d / "model.urdf").find("2700 kg/m^3"), std::string::npos);
  EXPECT_NE(slurp(d / "model.xml").find("2700 kg/m^3"), std::string::npos);
  // Complete: a rerun skips it; without its meshes the MJCF is not complete, and the rerun writes them again.
  r = run_kinex(args(cmd));
  EXPECT_EQ(summary(out).at("slide").at("status"), "skipped");
  fs::remove_all(d / "model_meshes");
  r = run_kinex(args({"batch", (tmp.path() / "in" / "slide").string(), "--out", out.string(), "--format", "mjcf"}));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(summary(out).at("slide").at("status"), "ok");
  EXPECT_FALSE(fs::is_empty(d / "model_meshes"));
  r = run_kinex(args({"batch", (tmp.path() / "in" / "slide").string(), "--out", out.string(), "--format", "mjcf,obj"}));
  EXPECT_EQ(r.code, 2) << r.err;
  r = run_kinex(args({"batch", (tmp.path() / "in" / "slide").string(), "--out", out.string(), "--format", "mjcf", "--density", "inf"}));
  EXPECT_EQ(r.code, 2) << r.err;
}

TEST(Batch, TimeoutKillsTheWorker) {
  kxt::TempDir tmp;
  kx::synth::Options o;
  o.resolution = 6;  // about 1M triangles: far more than three seconds
  kx::synth::write_scene(kx::synth::make("scene", o), tmp.file("big"));
  write_mechanism("revolute", tmp.path() / "small");
  const auto t0 = std::chrono::steady_clock::now();
  // Three seconds: far less than the big scene needs, enough for the small one on a loaded machine.
  const auto r = run_kinex(args({"batch", tmp.file("big"), tmp.file("small"), "--out", tmp.file("out"), "--timeout", "3"}));
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_LT(secs, 20.0);
  const auto rows = summary(tmp.path() / "out");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows.at("big").at("status"), "timeout");
  EXPECT_NE(rows.at("big").at("error").find("timeout"), std::string::npos);
  EXPECT_LT(std::stod(rows.at("big").at("seconds")), 8.0);
  EXPECT_EQ(rows.at("small").at("status"), "ok");
  EXPECT_FALSE(fs::exists(tmp.path() / "out" / "big"));
  EXPECT_NE(r.err.find("timeout big "), std::string::npos) << r.err;
}

TEST(Batch, UsageAndInputErrors) {
  kxt::TempDir tmp;
  write_mechanism("revolute", tmp.path() / "m");
  const std::string m = tmp.file("m"), out = tmp.file("out");
  for (const std::string shard : {"0/3", "4/3", "garbage", "1/0", "2", "1/2/3", "-1/2", "a/b", ""}) {
    const auto r = run_kinex({"batch", m, "--out", out, "--shard", shard});
    EXPECT_EQ(r.code, 2) << "--shard '" << shard << "'";
    EXPECT_NE(r.err.find("--shard"), std::string::npos) << r.err;
  }
  EXPECT_EQ(run_kinex({"batch", m}).code, 2);                                   // no --out
  EXPECT_EQ(run_kinex({"batch", "--out", out}).code, 2);                        // no input
  EXPECT_EQ(run_kinex({"batch", m, "--out", out, "--jobs", "0"}).code, 2);
  EXPECT_EQ(run_kinex({"batch", m, "--out", out, "--jobs", "many"}).code, 2);
  EXPECT_EQ(run_kinex({"batch", m, "--out", out, "--format", "step"}).code, 2);
  EXPECT_EQ(run_kinex({"batch", m, "--out", out, "--timeout", "-1"}).code, 2);
  EXPECT_EQ(run_kinex({"batch", m, "--out", out, "--units", "furlong"}).code, 2);
  EXPECT_EQ(run_kinex({"batch", m, "--out", out, "--frobnicate"}).code, 2);
  EXPECT_FALSE(fs::exists(out));  // nothing written on a usage error
  const auto e = run_kinex({"batch", "--each", tmp.file("absent"), "--out", out});
  EXPECT_EQ(e.code, 1);
  EXPECT_NE(e.err.find("absent"), std::string::npos);
  // Extract options reach each assembly: an unknown --base part fails that assembly's row.
  const auto b = run_kinex(args({"batch", m, "--out", out, "--base", "no_such_part"}));
  EXPECT_EQ(b.code, 4) << b.err;
  EXPECT_NE(summary(out).at("m").at("error").find("no_such_part"), std::string::npos);
}
