// The kinex command line: help, version, usage errors and their exit codes (CLI.md).
#include "kx/mesh/io.h"
#include "testutil.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

using kxt::run_kinex;

TEST(Cli, HelpAndVersion) {
  auto h = run_kinex({"--help"});
  EXPECT_EQ(h.code, 0);
  EXPECT_NE(h.out.find("info"), std::string::npos);
  EXPECT_NE(h.out.find("synth"), std::string::npos);
  auto v = run_kinex({"--version"});
  EXPECT_EQ(v.code, 0);
  EXPECT_NE(v.out.find("kinex 0."), std::string::npos);
}

TEST(Cli, UsageErrorsExit2) {
  auto none = run_kinex({});
  EXPECT_EQ(none.code, 2);
  auto unknown = run_kinex({"info", "x", "--frobnicate"});
  EXPECT_EQ(unknown.code, 2);
  EXPECT_NE(unknown.err.find("frobnicate"), std::string::npos);
  auto missing = run_kinex({"info"});
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.err.find("INPUT"), std::string::npos);
  auto units = run_kinex({"info", "x", "--units", "furlong"});
  EXPECT_EQ(units.code, 2);
  auto sub = run_kinex({"teleport"});
  EXPECT_EQ(sub.code, 2);
}

TEST(Cli, BadInputExit1NamesFile) {
  kxt::TempDir d;
  auto r = run_kinex({"info", d.file("absent")});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("absent"), std::string::npos);
  EXPECT_TRUE(r.out.empty());
  kxt::write_text(d.file("e.stl"), "");
  r = run_kinex({"info", d.file("e.stl")});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("e.stl: empty file"), std::string::npos);
}

TEST(Cli, InfoPrintsPartsAndWarnsOnStderr) {
  kxt::TempDir d;
  auto c = kxt::cube("box", 10.0);
  kx::write_stl(d.file("box.stl"), c.V, c.F);
  c.F.conservativeResize(10, 3);
  kx::write_stl(d.file("open.stl"), c.V, c.F);
  auto r = run_kinex({"info", d.path().string()});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("box"), std::string::npos);
  EXPECT_NE(r.out.find("open"), std::string::npos);
  EXPECT_NE(r.err.find("warning:"), std::string::npos);
  EXPECT_EQ(r.out.find("warning"), std::string::npos);
}

// ---- contacts and extract ---------------------------------------------------------------------------

#include "kx/model/model.h"
#include "kx/synth/synth.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

namespace {
void write_revolute(const kxt::TempDir& d) {
  kx::synth::Options o;
  o.seed = 7;
  kx::synth::write_scene(kx::synth::make("revolute", o), d.file("mech"));
}
}  // namespace

TEST(Cli, ContactsJson) {
  kxt::TempDir d;
  write_revolute(d);
  auto r = run_kinex({"contacts", d.file("mech"), "--format", "json", "--backend", "cpu"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["contacts"].size(), 1u);
  EXPECT_EQ(j["contacts"][0]["parts"], nlohmann::json::array({"bracket", "shaft"}));
  EXPECT_GT(j["contacts"][0]["area"].get<double>(), 0.0);
  EXPECT_NE(r.err.find("backend cpu"), std::string::npos);
  EXPECT_EQ(run_kinex({"contacts", d.file("mech"), "--backend", "cuda"}).code, 2);
  EXPECT_EQ(run_kinex({"contacts", d.file("mech"), "--tolerance", "-1"}).code, 2);
}

TEST(Cli, ExtractTableJsonAndTruth) {
  kxt::TempDir d;
  write_revolute(d);
  auto table = run_kinex({"extract", d.file("mech"), "--backend", "cpu"});
  ASSERT_EQ(table.code, 0) << table.err;
  EXPECT_NE(table.out.find("bracket__shaft"), std::string::npos);
  EXPECT_NE(table.out.find("revolute"), std::string::npos);
  auto js = run_kinex({"extract", d.file("mech"), "--format", "json", "--backend", "cpu"});
  ASSERT_EQ(js.code, 0) << js.err;
  const kx::Model m = kx::model_from_json(js.out, "stdout");
  ASSERT_EQ(m.joints.size(), 1u);
  EXPECT_EQ(m.joints[0].type, kx::JointType::Revolute);
  EXPECT_GT(m.tolerance, 0.0);
  // -o with the format from the extension; the file equals what stdout carried.
  auto o = run_kinex({"extract", d.file("mech"), "-o", d.file("model.json"), "--backend", "cpu"});
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_TRUE(o.out.empty());
  EXPECT_EQ(kxt::read_text(d.file("model.json")), js.out);
}

TEST(Cli, ExtractJsonMatchesTheSchema) {
  const std::string shared = kxt::shared_dir();
  if (shared.empty()) GTEST_SKIP() << "../shared absent";
  if (std::system("python3 -c 'import jsonschema' >/dev/null 2>&1") != 0) GTEST_SKIP() << "python3-jsonschema absent";
  kxt::TempDir d;
  const std::string model = d.file("fixture.json");
  auto r = run_kinex({"extract", std::string(KINEX_SOURCE_DIR) + "/examples/fixture", "-o", model});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string cmd = "python3 -c 'import json,sys,jsonschema; jsonschema.validate(json.load(open(sys.argv[1])), "
                          "json.load(open(sys.argv[2])))' '" + model + "' '" + shared + "/spec/kinex-model.schema.json'";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
}

TEST(Cli, ExtractUrdfLoadsInCheckUrdf) {
  kxt::TempDir d;
  write_revolute(d);
  auto r = run_kinex({"extract", d.file("mech"), "-o", d.file("robot.urdf"), "--backend", "cpu"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(d.file("robot_meshes")));
  const std::string urdf = kxt::read_text(d.file("robot.urdf"));
  EXPECT_NE(urdf.find("type=\"continuous\""), std::string::npos);  // revolute without measured limits
  if (std::system("command -v check_urdf >/dev/null 2>&1") != 0) GTEST_SKIP() << "check_urdf absent";
  EXPECT_EQ(std::system(("check_urdf '" + d.file("robot.urdf") + "' >/dev/null 2>&1").c_str()), 0);
}

TEST(Cli, ExtractSimulatorFormatsByExtensionOrFormat) {
  kxt::TempDir d;
  write_revolute(d);
  // The extension picks the format; --format wins over it.
  for (const auto& [file, tag] : std::vector<std::pair<std::string, std::string>>{
           {"m.xml", "<mujoco "}, {"m.sdf", "<sdf version=\"1.9\">"}, {"m.html", "<!DOCTYPE html>"}, {"m.URDF", "<robot "}}) {
    auto r = run_kinex({"extract", d.file("mech"), "-o", d.file(file), "--backend", "cpu"});
    ASSERT_EQ(r.code, 0) << file << ": " << r.err;
    EXPECT_NE(kxt::read_text(d.file(file)).find(tag), std::string::npos) << file;
  }
  EXPECT_TRUE(std::filesystem::is_directory(d.file("m_meshes")));
  auto r = run_kinex({"extract", d.file("mech"), "-o", d.file("as_mjcf.txt"), "--format", "mjcf", "--density", "7850", "--backend", "cpu"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(kxt::read_text(d.file("as_mjcf.txt")).find("7850 kg/m^3"), std::string::npos);
  // Usage errors: no -o for a format with meshes, a bad density, --mesh-uri outside URDF or malformed.
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"--format", "mjcf"}, {"--format", "html"}, {"-o", d.file("x.xml"), "--density", "0"},
        {"-o", d.file("x.xml"), "--density", "nan"}, {"-o", d.file("x.xml"), "--mesh-uri", "file"},
        {"-o", d.file("x.urdf"), "--mesh-uri", "ftp://x"}}) {
    std::vector<std::string> args{"extract", d.file("mech")};
    args.insert(args.end(), bad.begin(), bad.end());
    const auto e = run_kinex(args);
    EXPECT_EQ(e.code, 2) << bad.back() << ": " << e.err;
  }
  EXPECT_FALSE(std::filesystem::exists(d.file("x.xml")));
  EXPECT_FALSE(std::filesystem::exists(d.file("x.urdf")));
}

TEST(Cli, ExtractErrorsWriteNothing) {
  kxt::TempDir d;
  kxt::write_text(d.file("empty.stl"), "");
  auto bad = run_kinex({"extract", d.file("empty.stl"), "-o", d.file("m.json")});
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("empty.stl"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(d.file("m.json")));
  write_revolute(d);
  EXPECT_EQ(run_kinex({"extract", d.file("mech"), "-o", d.file("m.txt")}).code, 2);
  EXPECT_EQ(run_kinex({"extract", d.file("mech"), "--format", "urdf"}).code, 2);
  EXPECT_EQ(run_kinex({"extract", d.file("mech"), "--format", "yaml"}).code, 2);
  auto base = run_kinex({"extract", d.file("mech"), "--base", "nosuch"});
  EXPECT_EQ(base.code, 1);
  EXPECT_NE(base.err.find("nosuch"), std::string::npos);
  EXPECT_EQ(run_kinex({"extract", d.file("mech"), "-o", d.file("no/such/dir/m.json")}).code, 1);
  // Nothing but the inputs was left in the folder: no temporary files.
  for (const auto& e : std::filesystem::directory_iterator(d.path()))
    EXPECT_TRUE(e.path().filename() == "empty.stl" || e.path().filename() == "mech") << e.path();
}

// kinex explain: the verdict, every contact read between the two with its cues and the motions tried, and
// what decided; the same as JSON; a name that is neither a part nor a link is bad input naming near names.
TEST(Cli, ExplainSaysWhatDecided) {
  kxt::TempDir d;
  const std::string dir = d.file("pocket");
  ASSERT_EQ(run_kinex({"synth", "pocket", "--seed", "1", "-o", dir}).code, 0);
  const auto seated = run_kinex({"explain", dir, "servo", "bracket", "--backend", "cpu"});
  ASSERT_EQ(seated.code, 0) << seated.err;
  EXPECT_NE(seated.out.find("verdict: one link"), std::string::npos) << seated.out;
  EXPECT_NE(seated.out.find("[seated]"), std::string::npos) << seated.out;
  EXPECT_NE(seated.out.find("pulls off"), std::string::npos) << seated.out;
  EXPECT_NE(seated.out.find("deeper into"), std::string::npos) << seated.out;
  // And where: the blocked motions' deepest points lie on the servo or the bracket, moved by the trial step.
  const auto seated_json = run_kinex({"explain", dir, "servo", "bracket", "--backend", "cpu", "--format", "json"});
  ASSERT_EQ(seated_json.code, 0) << seated_json.err;
  const kx::Assembly pocket = kx::read_assembly(dir);
  Eigen::AlignedBox3d box;
  for (const auto& p : pocket.parts)
    if (p.name == "servo" || p.name == "bracket")
      for (Eigen::Index i = 0; i < p.V.rows(); ++i) box.extend(Eigen::Vector3d(p.V.row(i).transpose()));
  int placed = 0;
  const auto seated_doc = nlohmann::json::parse(seated_json.out);
  for (const auto& rd : seated_doc["readings"])
    for (const auto& m : rd["motions"])
      if (m["blocked"].get<bool>()) {
        ASSERT_TRUE(m.contains("at")) << m;
        const Eigen::Vector3d at(m["at"][0].get<double>(), m["at"][1].get<double>(), m["at"][2].get<double>());
        EXPECT_LE(box.exteriorDistance(at), m["step"].get<double>() + 1e-9) << m;
        ++placed;
      }
  EXPECT_GT(placed, 0) << seated_json.out;

  const auto joint = run_kinex({"explain", dir, "arm", "servo", "--backend", "cpu", "--format", "json"});
  ASSERT_EQ(joint.code, 0) << joint.err;
  const auto j = nlohmann::json::parse(joint.out);
  EXPECT_EQ(j["verdict"].get<std::string>().rfind("revolute joint", 0), 0u) << j["verdict"];
  EXPECT_EQ(j["joint"]["type"], "revolute");
  ASSERT_FALSE(j["readings"].empty());
  bool turned = false;
  for (const auto& rd : j["readings"])
    for (const auto& m : rd["motions"]) turned |= m["motion"] == "turn" && m["verdict"] == "free";
  EXPECT_TRUE(turned) << joint.out;

  const auto typo = run_kinex({"explain", dir, "servvo", "arm", "--backend", "cpu"});
  EXPECT_EQ(typo.code, 1);
  EXPECT_NE(typo.err.find("no part or link named 'servvo'"), std::string::npos) << typo.err;
  EXPECT_NE(typo.err.find("near names: servo"), std::string::npos) << typo.err;
  EXPECT_TRUE(typo.out.empty());
}
