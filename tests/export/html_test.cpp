// The HTML page (kx/export/html.h) in headless Chromium (Debian's chromium; skipped when absent): it loads
// without script errors, shows one mesh per part and one slider per degree of freedom, and moving a
// slider moves the child about (or along) kinex's axis, read from the page's own scene graph; a
// screenshot of the fixture's page is left in the build folder (test-artefacts/) to look at.
//
// Tolerances: the page composes three.js matrices in double from the model's numbers; 1e-9 (metres, matrix
// entries) leaves room for the quaternion-free Rodrigues rotation three.js builds.

#include "cases.h"
#include "kx/export/html.h"
#include "kx/export/tree.h"
#include "testutil.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace {

namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3d;
using Mat4 = Eigen::Matrix4d;

bool have_chromium() { return std::system("command -v chromium >/dev/null 2>&1") == 0; }

/// Headless Chromium on `url` with `what` (--dump-dom or --screenshot=...), a profile of its own (tests run
/// in parallel), software WebGL, every host name unresolvable (the page must need no network); killed after 90 s.
kxt::Run chromium(const std::string& url, const std::string& what, const fs::path& profile) {
  fs::create_directories(profile);
  const std::string cmd = "timeout -k 5 90 chromium --headless --no-sandbox --disable-gpu --use-angle=swiftshader "
                          "--enable-unsafe-swiftshader --no-first-run --disable-extensions --host-resolver-rules='MAP * ~NOTFOUND' "
                          "--user-data-dir=" +
                          kxt::shell_quote(profile.string()) + " --virtual-time-budget=5000 --window-size=1280,800 " + what + " " +
                          kxt::shell_quote(url) + " 2>" + kxt::shell_quote((profile / "stderr.txt").string());
  return kxt::run_shell(cmd);
}

std::string unescape_html(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '&') {
      out += s[i];
      continue;
    }
    const std::size_t end = s.find(';', i);
    const std::string e = s.substr(i + 1, end - i - 1);
    out += e == "amp" ? "&" : e == "lt" ? "<" : e == "gt" ? ">" : e == "quot" ? "\"" : e == "#39" ? "'" : "?";
    i = end;
  }
  return out;
}

std::string attr(const std::string& dom, const std::string& name) {
  const std::size_t body = dom.find("<body");
  const std::size_t close = dom.find('>', body);
  const std::string tag = dom.substr(body, close - body);
  const std::size_t at = tag.find(name + "=\"");
  if (at == std::string::npos) return "";
  const std::size_t v = at + name.size() + 2;
  return tag.substr(v, tag.find('"', v) - v);
}

std::string element_text(const std::string& dom, const std::string& id) {
  const std::size_t at = dom.find("id=\"" + id + "\"");
  if (at == std::string::npos) return "<absent>";
  const std::size_t start = dom.find('>', at) + 1;
  return unescape_html(dom.substr(start, dom.find("</pre>", start) - start));
}

Mat4 matrix(const nlohmann::json& a) {
  Mat4 m;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) m(r, c) = a.at(static_cast<std::size_t>(4 * c + r)).get<double>();
  return m;
}

Mat4 about(const Vec3& p, const Vec3& a, double angle) {
  Eigen::Affine3d t = Eigen::Translation3d(p) * Eigen::AngleAxisd(angle, a) * Eigen::Translation3d(-p);
  return t.matrix();
}

Mat4 along(const Vec3& a, double d) {
  Mat4 m = Mat4::Identity();
  m.block<3, 1>(0, 3) = d * a;
  return m;
}

std::size_t dofs_of(const kx::Model& m) {
  std::size_t n = 0;
  for (const kx::ModelJoint& j : m.joints)
    n += j.type == kx::JointType::Revolute || j.type == kx::JointType::Prismatic ? 1 : j.type == kx::JointType::Cylindrical ? 2 : 3;
  return n;
}

TEST(Html, LoadsInChromiumWithoutErrorsAndItsSlidersMoveChildrenAboutKinexsAxes) {
  if (!have_chromium()) GTEST_SKIP() << "chromium not installed: the page is not checked in a browser";
  std::size_t checked = 0;
  for (kxt::ExportCase& c : kxt::export_cases()) {
    if (c.name != "fixture" && c.name != "chain" && c.name != "ball_and_planar") continue;
    SCOPED_TRACE(c.name);
    // Highlights: the fixture's first joint to check, and two of its parts in an unresolved contact.
    std::size_t to_check = 0, unresolved = 0;
    if (c.name == "fixture") {
      c.model.joints[0].needs_check = true;
      c.model.unresolved.push_back({{c.model.parts[0].name, c.model.parts[1].name}, "no readable face"});
      to_check = 1, unresolved = 2;
    }
    const kx::RobotTree t = kx::build_robot_tree(c.model, c.assembly);
    kxt::TempDir tmp;
    const std::string path = fs::absolute(tmp.file("model.html")).string();
    const kx::ExportResult r = kx::write_html(t, c.model, path);
    EXPECT_EQ(r.files, std::vector<std::string>{path});
    EXPECT_FALSE(fs::exists(tmp.file("model_meshes"))) << "the page is self-contained";
    const std::string page = kxt::read_text(path);
    // Nothing to fetch at view time (and Chromium below resolves no host name).
    EXPECT_EQ(page.find("<script src"), std::string::npos);
    EXPECT_EQ(page.find("<link"), std::string::npos);
    EXPECT_EQ(page.find("<img"), std::string::npos);

    const kxt::Run run = chromium("file://" + path + "#selftest", "--dump-dom", tmp.path() / "profile");
    ASSERT_EQ(run.code, 0) << kxt::read_text((tmp.path() / "profile" / "stderr.txt").string());
    const std::string& dom = run.out;
    ASSERT_EQ(attr(dom, "data-kinex"), "ready") << dom.substr(0, 2000);
    EXPECT_EQ(element_text(dom, "kinex-errors"), "");
    EXPECT_EQ(attr(dom, "data-webgl"), "yes") << "software WebGL (SwiftShader) did not start";
    EXPECT_EQ(attr(dom, "data-meshes"), std::to_string(c.model.parts.size()));
    EXPECT_EQ(attr(dom, "data-sliders"), std::to_string(dofs_of(c.model)));
    EXPECT_EQ(attr(dom, "data-unresolved-meshes"), std::to_string(unresolved));
    EXPECT_EQ(attr(dom, "data-check-rows"), std::to_string(to_check));

    const nlohmann::json moves = nlohmann::json::parse(element_text(dom, "kinex-selftest"));
    ASSERT_EQ(moves.size(), dofs_of(c.model));
    for (const nlohmann::json& x : moves) {
      SCOPED_TRACE(x.at("dof").get<std::string>());
      const kx::ModelJoint* mj = nullptr;
      for (const kx::ModelJoint& j : c.model.joints)
        if (x.at("link") == j.child) mj = &j;
      ASSERT_NE(mj, nullptr);
      const Vec3 p = mj->point * t.scale;
      const Vec3 n = mj->direction.normalized();
      const Vec3 axis(x.at("axis")[0].get<double>(), x.at("axis")[1].get<double>(), x.at("axis")[2].get<double>());
      const bool turn = x.at("type") == "turn";
      // The axis is kinex's: the model's direction, x/y/z for a ball, in the plane or its normal for planar.
      if (mj->type == kx::JointType::Spherical) {
        EXPECT_NEAR(axis.cwiseAbs().maxCoeff(), 1, 1e-15);
        EXPECT_NEAR(axis.cwiseAbs().sum(), 1, 1e-15);
      } else if (mj->type == kx::JointType::Planar && !turn) {
        EXPECT_NEAR(axis.norm(), 1, 1e-12);
        EXPECT_NEAR(axis.dot(n), 0, 1e-12);
      } else {
        EXPECT_LT((axis - n).norm(), 1e-12);
      }
      const double v = x.at("value").get<double>();
      EXPECT_NE(v, 0) << "the slider did not move";
      const Mat4 rest = matrix(x.at("rest")), moved = matrix(x.at("moved"));
      EXPECT_LT((rest.block<3, 1>(0, 3) - p).norm(), 1e-9) << "the child's frame is at the axis point";
      const Mat4 want = turn ? about(p, axis, v) : along(axis, v);
      EXPECT_LT((moved * rest.inverse() - want).cwiseAbs().maxCoeff(), 1e-9) << "value " << v;
      ++checked;
    }
    if (c.name == "fixture") {
      const fs::path dir = fs::path(KINEX_TEST_ARTEFACTS);
      fs::create_directories(dir);
      const fs::path shot = dir / "html_fixture.png";
      fs::remove(shot);
      const kxt::Run s = chromium("file://" + path, "--screenshot=" + kxt::shell_quote(shot.string()), tmp.path() / "profile2");
      EXPECT_EQ(s.code, 0);
      EXPECT_EQ(kxt::read_text(shot.string()).substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << shot;
    }
  }
  EXPECT_GE(checked, 10u);
}

TEST(Html, ViewCommandWritesThePage) {
  kxt::TempDir tmp;
  const std::string out = tmp.file("fixture.html");
  const kxt::Run r = kxt::run_kinex({"view", std::string(KINEX_SOURCE_DIR) + "/examples/fixture", "-o", out});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("wrote " + out), std::string::npos) << r.err;
  const std::string page = kxt::read_text(out);
  EXPECT_NE(page.find("</html>"), std::string::npos);
  EXPECT_NE(page.find("\"name\":\"m2_bracket__m2_shaft\""), std::string::npos);
  // A folder that does not exist: bad input, exit 1, nothing written.
  const kxt::Run bad = kxt::run_kinex({"view", std::string(KINEX_SOURCE_DIR) + "/examples/fixture", "-o", tmp.file("no/such/x.html")});
  EXPECT_EQ(bad.code, 1) << bad.err;
  EXPECT_NE(bad.err.find("no/such"), std::string::npos) << bad.err;
}

}  // namespace
