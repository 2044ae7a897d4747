// Input checks: warnings counted, repairs made, errors named.
#include "kx/mesh/check.h"
#include "testutil.h"

#include <gtest/gtest.h>

namespace {

kx::MeshReport check(kx::Part& p, std::vector<std::string>* warn = nullptr) {
  std::vector<std::string> w;
  auto r = kx::check_part(p, w);
  if (warn) *warn = w;
  return r;
}

bool any_contains(const std::vector<std::string>& v, const std::string& s) {
  for (const auto& x : v)
    if (x.find(s) != std::string::npos) return true;
  return false;
}

}  // namespace

TEST(Check, CleanCubeUnchanged) {
  auto p = kxt::cube("c");
  std::vector<std::string> w;
  const auto r = check(p, &w);
  EXPECT_TRUE(r.closed());
  EXPECT_EQ(r.faces_flipped, 0u);
  EXPECT_EQ(r.components, 1u);
  EXPECT_TRUE(w.empty());
}

TEST(Check, InsideOutCubeTurnedOutward) {
  auto p = kxt::cube("c");
  p.F.col(1).swap(p.F.col(2));
  EXPECT_NEAR(kx::signed_volume(p.V, p.F), -1.0, 1e-12);
  std::vector<std::string> w;
  const auto r = check(p, &w);
  EXPECT_EQ(r.faces_flipped, 12u);
  EXPECT_NEAR(kx::signed_volume(p.V, p.F), 1.0, 1e-12);
  EXPECT_TRUE(any_contains(w, "re-oriented 12 of 12"));
}

TEST(Check, SingleFlippedFaceMadeConsistent) {
  auto p = kxt::cube("c");
  std::swap(p.F(2, 1), p.F(2, 2));  // one of the two z = 1 triangles turned inward
  EXPECT_NEAR(kx::signed_volume(p.V, p.F), 2.0 / 3.0, 1e-12);  // its tetrahedron (1/6) now counts negative
  const auto r = check(p);
  EXPECT_EQ(r.faces_flipped, 1u);
  EXPECT_NEAR(kx::signed_volume(p.V, p.F), 1.0, 1e-12);
}

TEST(Check, OpenMeshWarnsAndKeepsMajorityOrientation) {
  auto p = kxt::cube("c");
  p.F.conservativeResize(10, 3);  // drop the x = 1 side: a box open on one side
  std::vector<std::string> w;
  const auto r = check(p, &w);
  EXPECT_FALSE(r.closed());
  EXPECT_EQ(r.boundary_edges, 4u);
  EXPECT_EQ(r.faces_flipped, 0u);
  EXPECT_TRUE(any_contains(w, "open mesh, 4 boundary edges"));
}

TEST(Check, NonManifoldEdgeCountedAndProcessed) {
  auto p = kxt::cube("c");
  // A fin: one more triangle on the edge (0,1), sticking out below the cube.
  p.V.conservativeResize(9, 3);
  p.V.row(8) << 0.5, 0.5, -1.0;
  p.F.conservativeResize(13, 3);
  p.F.row(12) << 0, 1, 8;
  std::vector<std::string> w;
  const auto r = check(p, &w);
  EXPECT_EQ(r.nonmanifold_edges, 1u);
  EXPECT_EQ(r.boundary_edges, 2u);
  EXPECT_EQ(p.F.rows(), 13);
  EXPECT_TRUE(any_contains(w, "1 non-manifold edges"));
}

TEST(Check, DegenerateAndDuplicateTrianglesDropped) {
  auto p = kxt::cube("c");
  p.V.conservativeResize(10, 3);
  p.V.row(8) = p.V.row(0);  // an unwelded copy of vertex 0
  p.V.row(9) = 0.5 * (p.V.row(0) + p.V.row(1));  // collinear with 0 and 1
  p.F.conservativeResize(15, 3);
  p.F.row(12) << 0, 1, 9;   // zero area
  p.F.row(13) << 8, 2, 1;   // duplicate of face 0 through the copy
  p.F.row(14) << 3, 3, 2;   // repeated vertex
  std::vector<std::string> w;
  const auto r = check(p, &w);
  EXPECT_EQ(r.degenerate_removed, 2u);
  EXPECT_EQ(r.duplicate_faces_removed, 1u);
  EXPECT_EQ(p.F.rows(), 12);
  EXPECT_EQ(p.V.rows(), 9);  // the copy welded away; the collinear point stays (unreferenced points do not)
  EXPECT_TRUE(r.closed());
}

TEST(Check, TwoComponentsEachOutward) {
  auto a = kxt::cube("a");
  auto b = kxt::cube("b", 1.0, {3, 0, 0});
  b.F.col(1).swap(b.F.col(2));
  kx::Part p;
  p.name = "two";
  p.V.resize(16, 3);
  p.V << a.V, b.V;
  p.F.resize(24, 3);
  p.F << a.F, (b.F.array() + 8).matrix();
  const auto r = check(p);
  EXPECT_EQ(r.components, 2u);
  EXPECT_EQ(r.faces_flipped, 12u);
  EXPECT_NEAR(kx::signed_volume(p.V, p.F), 2.0, 1e-12);
}

TEST(Check, Errors) {
  kx::Part empty;
  empty.name = "e";
  empty.source = "e.stl";
  EXPECT_THROW(check(empty), kx::InputError);
  auto bad = kxt::cube("b");
  bad.F(3, 1) = 99;
  try {
    check(bad);
    FAIL();
  } catch (const kx::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("refers to vertex 99"), std::string::npos);
  }
  std::vector<kx::Part> parts{kxt::cube("a"), kxt::cube("a")};
  EXPECT_THROW(kx::check_unique_names(parts), kx::InputError);
}

TEST(Check, NestedShellsKeepTheirOrientation) {
  // A cube with a cube-shaped cavity: the inner shell faces inward, as written, and stays so; a body
  // embedded in another (written outward) stays outward too. Only shells inside no other are turned.
  for (bool cavity : {true, false}) {
    auto outer = kxt::cube("o", 4.0);
    outer.F.col(1).swap(outer.F.col(2));  // the outer shell inside out: it is turned
    auto inner = kxt::cube("i", 1.0, {1.5, 1.5, 1.5});
    if (cavity) inner.F.col(1).swap(inner.F.col(2));
    kx::Part p;
    p.name = "nested";
    p.V.resize(16, 3);
    p.V << outer.V, inner.V;
    p.F.resize(24, 3);
    p.F << outer.F, (inner.F.array() + 8).matrix();
    const auto r = check(p);
    EXPECT_EQ(r.components, 2u);
    EXPECT_EQ(r.faces_flipped, 12u);
    EXPECT_NEAR(kx::signed_volume(p.V, p.F), cavity ? 63.0 : 65.0, 1e-9);
  }
}
