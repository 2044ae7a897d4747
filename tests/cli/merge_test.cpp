// kinex batch --shard K/N into one OUT and kinex batch --merge (README, "Batch runs"): each shard's own
// summaries and record of its run, the merge in input order, refusing shards of different runs, naming
// missing and unfinished shards.
#include "kx/synth/synth.h"
#include "testutil.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

namespace fs = std::filesystem;
using kxt::run_kinex;

namespace {

/// The records of a summary CSV, each a list of fields (the summaries never break a field across lines).
std::vector<std::vector<std::string>> read_csv(const fs::path& path) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(kxt::read_text(path.string()));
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

/// The lines of a file (for comparing summary rows as written).
std::vector<std::string> lines(const fs::path& path) {
  std::vector<std::string> v;
  std::istringstream in(kxt::read_text(path.string()));
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}

std::vector<std::string> args(std::vector<std::string> a) {
  for (const char* x : {"--backend", "cpu", "--jobs", "2", "--quiet"}) a.emplace_back(x);
  return a;
}

/// Six assemblies under in/ (five mechanisms and one folder holding an empty STL); one of them is
/// named like a shard's summary, which its output folder must not become.
class BatchMerge : public ::testing::Test {
 protected:
  void SetUp() override {
    in_ = tmp_.path() / "in";
    const std::vector<std::pair<std::string, std::string>> mechs = {
        {"revolute", "a_hinge"}, {"cylindrical", "b_rod"}, {"channel", "d_slide"}, {"dshaft", "e_dshaft"}, {"revolute", "summary.shard-1-of-3.csv"}};
    std::uint64_t seed = 1;
    for (const auto& [kind, name] : mechs) {
      kx::synth::Options o;
      o.seed = seed++;
      o.resolution = 0.3;
      kx::synth::write_scene(kx::synth::make(kind, o), (in_ / name).string());
    }
    fs::create_directories(in_ / "c_bad");
    kxt::write_text((in_ / "c_bad" / "empty.stl").string(), "");
    out_ = tmp_.path() / "out";
  }
  kxt::Run shard(const std::string& k_of_n, std::vector<std::string> extra = {}) const {
    std::vector<std::string> a{"batch", "--each", in_.string(), "--out", out_.string(), "--shard", k_of_n};
    a.insert(a.end(), extra.begin(), extra.end());
    return run_kinex(args(a));
  }
  kxt::Run merge() const { return run_kinex({"batch", "--merge", out_.string()}); }

  kxt::TempDir tmp_;
  fs::path in_, out_;
};

}  // namespace

TEST_F(BatchMerge, ShardsShareOutAndMergeInInputOrder) {
  // Sorted: a_hinge b_rod c_bad d_slide e_dshaft summary.shard-1-of-3.csv; shard 1 holds a_hinge and
  // d_slide, shard 2 b_rod and e_dshaft, shard 3 c_bad and the last.
  EXPECT_EQ(shard("1/3").code, 0);
  EXPECT_EQ(shard("2/3").code, 0);
  EXPECT_EQ(shard("3/3").code, 4);  // c_bad
  // Each shard wrote its own summaries and record, and none wrote the whole run's.
  EXPECT_FALSE(fs::exists(out_ / "summary.csv"));
  EXPECT_FALSE(fs::exists(out_ / "summary.json"));
  const std::string last = "summary.shard-1-of-3.csv_2";  // the assembly's folder, beside the shard's summary
  EXPECT_TRUE(fs::is_regular_file(out_ / last / "model.json"));
  for (int k = 1; k <= 3; ++k) {
    const std::string stem = "summary.shard-" + std::to_string(k) + "-of-3";
    EXPECT_TRUE(fs::is_regular_file(out_ / (stem + ".csv"))) << stem;
    EXPECT_TRUE(fs::is_regular_file(out_ / (stem + ".json"))) << stem;
    const auto rec = nlohmann::json::parse(kxt::read_text((out_ / (stem + ".run.json")).string()));
    EXPECT_EQ(rec["format"], "kinex-batch-run/1");
    EXPECT_EQ(rec["shard"], k);
    EXPECT_EQ(rec["shards"], 3);
    EXPECT_EQ(rec["inputs"], 6);
    EXPECT_EQ(rec["options"]["backend"], "cpu");
    EXPECT_TRUE(rec["options"]["tolerance"].is_null());
  }
  const auto r1 = nlohmann::json::parse(kxt::read_text((out_ / "summary.shard-1-of-3.run.json").string()));
  const auto r3 = nlohmann::json::parse(kxt::read_text((out_ / "summary.shard-3-of-3.run.json").string()));
  EXPECT_EQ(r1["run"], r3["run"]);
  EXPECT_EQ(r1["assemblies"], (nlohmann::json{"a_hinge", "d_slide"}));
  EXPECT_EQ(r3["assemblies"], (nlohmann::json{"c_bad", last}));

  const auto m = merge();
  EXPECT_EQ(m.code, 4) << m.err;  // one failed row
  EXPECT_NE(m.err.find("6 assemblies from 3 shards: 5 ok, 0 skipped, 1 failed, 0 timed out"), std::string::npos) << m.err;
  const auto csv = read_csv(out_ / "summary.csv");
  ASSERT_EQ(csv.size(), 7u);
  std::vector<std::string> order, status;
  for (std::size_t i = 1; i < csv.size(); ++i) {
    order.push_back(csv[i][0]);
    status.push_back(csv[i][1]);
  }
  EXPECT_EQ(order, (std::vector<std::string>{"a_hinge", "b_rod", "c_bad", "d_slide", "e_dshaft", last}));
  EXPECT_EQ(status, (std::vector<std::string>{"ok", "ok", "failed", "ok", "ok", "ok"}));
  EXPECT_NE(csv[3].back().find("empty.stl"), std::string::npos) << csv[3].back();
  // The merged rows are the shards' rows as they wrote them, header once.
  std::multiset<std::string> from_shards, merged;
  for (int k = 1; k <= 3; ++k) {
    const auto l = lines(out_ / ("summary.shard-" + std::to_string(k) + "-of-3.csv"));
    ASSERT_FALSE(l.empty());
    EXPECT_EQ(l[0], lines(out_ / "summary.csv")[0]);
    from_shards.insert(l.begin() + 1, l.end());
  }
  const auto all = lines(out_ / "summary.csv");
  merged.insert(all.begin() + 1, all.end());
  EXPECT_EQ(merged, from_shards);
  const auto j = nlohmann::json::parse(kxt::read_text((out_ / "summary.json").string()));
  ASSERT_EQ(j.size(), 6u);
  EXPECT_EQ(j[0]["assembly"], "a_hinge");
  EXPECT_EQ(j[0]["revolute"], 1);
  EXPECT_EQ(j[3]["prismatic"], 1);
  EXPECT_TRUE(j[2]["parts"].is_null());

  // A shard run again skips what it did; the merge then says skipped.
  EXPECT_EQ(shard("2/3").code, 0);
  const auto again = merge();
  EXPECT_EQ(again.code, 4);
  EXPECT_NE(again.err.find("6 assemblies from 3 shards: 3 ok, 2 skipped, 1 failed, 0 timed out"), std::string::npos) << again.err;
  // Into another folder, with the shards' folder given twice (counted once).
  const auto elsewhere = run_kinex({"batch", "--merge", out_.string(), out_.string(), "--out", tmp_.file("merged"), "--quiet"});
  EXPECT_EQ(elsewhere.code, 4) << elsewhere.err;
  EXPECT_EQ(elsewhere.err, "");
  EXPECT_EQ(kxt::read_text(tmp_.file("merged/summary.csv")), kxt::read_text((out_ / "summary.csv").string()));
}

TEST_F(BatchMerge, RefusesShardsOfDifferentRuns) {
  // Sorted: shard 1/2 holds a_hinge, c_bad, e_dshaft; 2/2 the others.
  EXPECT_EQ(shard("1/2").code, 4);
  EXPECT_EQ(shard("2/2", {"--tolerance", "0.05"}).code, 0);
  auto m = merge();
  EXPECT_EQ(m.code, 2) << m.err;
  EXPECT_NE(m.err.find("summary.shard-1-of-2.run.json"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("summary.shard-2-of-2.run.json"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("different runs"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("--tolerance the default and 0.05"), std::string::npos) << m.err;
  EXPECT_FALSE(fs::exists(out_ / "summary.csv"));

  EXPECT_EQ(shard("2/2", {"--keep-fasteners"}).code, 0);
  m = merge();
  EXPECT_EQ(m.code, 2) << m.err;
  EXPECT_NE(m.err.find("--keep-fasteners false and true"), std::string::npos) << m.err;

  // The same options again: one run.
  EXPECT_EQ(shard("2/2").code, 0);
  EXPECT_EQ(merge().code, 4);

  // Another number of shards in the same folder.
  EXPECT_EQ(shard("1/3").code, 0);
  m = merge();
  EXPECT_EQ(m.code, 2) << m.err;
  EXPECT_NE(m.err.find("2 and 3 shards"), std::string::npos) << m.err;
  fs::remove(out_ / "summary.shard-1-of-3.run.json");

  // Other inputs: one assembly fewer.
  fs::remove_all(in_ / "e_dshaft");
  EXPECT_EQ(shard("1/2").code, 4);
  m = merge();
  EXPECT_EQ(m.code, 2) << m.err;
  EXPECT_NE(m.err.find("5 and 6 inputs"), std::string::npos) << m.err;
}

TEST_F(BatchMerge, NamesMissingAndUnfinishedShards) {
  EXPECT_EQ(shard("1/3").code, 0);
  EXPECT_EQ(shard("3/3").code, 4);
  auto m = merge();
  EXPECT_EQ(m.code, 1) << m.err;
  EXPECT_NE(m.err.find("1 of 3 shards missing or unfinished"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("2/3 (no summary.shard-2-of-3.run.json)"), std::string::npos) << m.err;
  EXPECT_EQ(m.err.find("1/3"), std::string::npos) << m.err;
  EXPECT_FALSE(fs::exists(out_ / "summary.csv"));  // nothing merged while a shard is missing

  // What a shard killed after its first assembly leaves: its record, and a summary of what finished.
  const fs::path json2 = out_ / "summary.shard-2-of-3.json";
  EXPECT_EQ(shard("2/3").code, 0);
  auto rows = nlohmann::json::parse(kxt::read_text(json2.string()));
  ASSERT_EQ(rows.size(), 2u);
  rows.erase(1);
  kxt::write_text(json2.string(), rows.dump(2));
  fs::remove(out_ / "summary.shard-3-of-3.json");
  m = merge();
  EXPECT_EQ(m.code, 1) << m.err;
  EXPECT_NE(m.err.find("2 of 3 shards missing or unfinished"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("2/3 (unfinished: 1 of 2 assemblies in summary.shard-2-of-3.json)"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("3/3 (no summary.shard-3-of-3.json)"), std::string::npos) << m.err;
  EXPECT_FALSE(fs::exists(out_ / "summary.csv"));

  // Run again, they finish (what was done is skipped), and the merge is whole.
  EXPECT_EQ(shard("2/3").code, 0);
  EXPECT_EQ(shard("3/3").code, 4);
  m = merge();
  EXPECT_EQ(m.code, 4) << m.err;
  EXPECT_NE(m.err.find("6 assemblies from 3 shards: 2 ok, 3 skipped, 1 failed, 0 timed out"), std::string::npos) << m.err;
  EXPECT_EQ(read_csv(out_ / "summary.csv").size(), 7u);
}

TEST_F(BatchMerge, ShardRemovesOnlyItsOwnStaleTemporaries) {
  fs::create_directories(out_);
  // A process id that no longer runs: a child that has exited and been reaped.
  const kxt::Run gone_run = kxt::run_shell("sh -c 'echo $$'");
  const long gone = std::stol(gone_run.out);
  const std::string tmp = ".kinex-tmp-";
  const fs::path stale_own = out_ / (tmp + std::to_string(gone) + "-12345-summary.shard-1-of-2.csv");
  const fs::path stale_record = out_ / (tmp + std::to_string(gone) + "-999-summary.shard-1-of-2.run.json");
  const fs::path live_own = out_ / (tmp + std::to_string(::getpid()) + "-678-summary.shard-1-of-2.json");
  const fs::path other_shard = out_ / (tmp + std::to_string(gone) + "-5-summary.shard-2-of-2.json");  // maybe another node's
  const fs::path whole = out_ / (tmp + std::to_string(gone) + "-5-summary.csv");                       // not this run's name
  for (const fs::path& p : {stale_own, stale_record, live_own, other_shard, whole}) kxt::write_text(p.string(), "x");
  EXPECT_EQ(shard("1/2").code, 4);
  EXPECT_FALSE(fs::exists(stale_own));
  EXPECT_FALSE(fs::exists(stale_record));
  EXPECT_TRUE(fs::exists(live_own));
  EXPECT_TRUE(fs::exists(other_shard));
  EXPECT_TRUE(fs::exists(whole));
  // The merge writes the whole run's summaries: it removes the stale ones of those, not the shards'.
  EXPECT_EQ(shard("2/2").code, 0);
  EXPECT_FALSE(fs::exists(other_shard));
  EXPECT_EQ(merge().code, 4);
  EXPECT_FALSE(fs::exists(whole));
  EXPECT_TRUE(fs::exists(live_own));
}

TEST_F(BatchMerge, UsageAndInputErrors) {
  EXPECT_EQ(shard("1/2").code, 4);
  for (const std::vector<std::string>& bad : std::vector<std::vector<std::string>>{
           {"batch", "--merge", out_.string(), "--shard", "1/2"},
           {"batch", "--merge", out_.string(), "--each", in_.string()},
           {"batch", "--merge", out_.string(), "--tolerance", "0.1"},
           {"batch", "--merge", out_.string(), "--force"},
           {"batch", "--merge", out_.string(), tmp_.file("other")},  // two folders, no --out
           {"batch", "--merge"}}) {
    const auto r = run_kinex(bad);
    EXPECT_EQ(r.code, 2) << bad.back() << ": " << r.err;
  }
  auto r = run_kinex({"batch", "--merge", tmp_.file("absent")});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("absent: no such folder"), std::string::npos) << r.err;
  r = run_kinex({"batch", "--merge", in_.string()});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no shard summaries to merge"), std::string::npos) << r.err;
  kxt::write_text((out_ / "summary.shard-2-of-2.run.json").string(), "{\"format\": \"kinex-batch-run/1\"");
  r = merge();
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("summary.shard-2-of-2.run.json: not a record of shard 2/2"), std::string::npos) << r.err;
}
