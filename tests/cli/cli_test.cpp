// The kinex command line: help, version, usage errors and their exit codes (CLI.md).
#include "kx/mesh/io.h"
#include "testutil.h"

#include <gtest/gtest.h>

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
