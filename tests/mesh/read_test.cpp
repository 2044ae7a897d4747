// Readers: each format, each error the input checks name.
#include "kx/mesh/io.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <unistd.h>

using kxt::TempDir;

namespace {

// Asserts that reading `path` throws InputError whose message contains every fragment.
void expect_input_error(const std::string& path, std::initializer_list<const char*> fragments) {
  try {
    kx::read_assembly(path);
    FAIL() << "no error reading " << path;
  } catch (const kx::InputError& e) {
    const std::string m = e.what();
    for (const char* f : fragments) EXPECT_NE(m.find(f), std::string::npos) << "message: " << m << "\nmissing: " << f;
  }
}

std::string binary_stl_bytes(const kx::Part& p, const TempDir& d) {
  const std::string f = d.file("tmp_bin.stl");
  kx::write_stl(f, p.V, p.F);
  std::ifstream in(f, std::ios::binary);
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::filesystem::remove(f);
  return s;
}

}  // namespace

TEST(ReadStl, BinaryRoundTripWeldsVertices) {
  TempDir d;
  const auto c = kxt::cube("c", 2.0, {1, 2, 3});
  kx::write_stl(d.file("c.stl"), c.V, c.F);
  const auto a = kx::read_assembly(d.file("c.stl"));
  ASSERT_EQ(a.parts.size(), 1u);
  EXPECT_EQ(a.parts[0].name, "c");
  EXPECT_EQ(a.parts[0].V.rows(), 8);  // 36 soup corners welded to the cube's 8
  EXPECT_EQ(a.parts[0].F.rows(), 12);
  EXPECT_TRUE(a.reports[0].closed());
  EXPECT_NEAR(kx::signed_volume(a.parts[0].V, a.parts[0].F), 8.0, 1e-12);  // exact in float: 2^3
  EXPECT_TRUE(a.warnings.empty());
}

TEST(ReadStl, AsciiIncludingBinaryLookingHeader) {
  TempDir d;
  kxt::write_text(d.file("a.stl"), kxt::ascii_stl(kxt::cube("a")));
  const auto a = kx::read_assembly(d.file("a.stl"));
  EXPECT_EQ(a.parts[0].F.rows(), 12);
  EXPECT_NEAR(kx::signed_volume(a.parts[0].V, a.parts[0].F), 1.0, 1e-12);
  // A binary STL whose 80-byte header starts with "solid" is still binary when the size says so.
  auto c = kxt::cube("b");
  kx::write_stl(d.file("b.stl"), c.V, c.F, "solid but binary");
  EXPECT_EQ(kx::read_assembly(d.file("b.stl")).parts[0].F.rows(), 12);
}

TEST(ReadStl, Errors) {
  TempDir d;
  kxt::write_text(d.file("empty.stl"), "");
  expect_input_error(d.file("empty.stl"), {"empty.stl", "empty file"});
  expect_input_error(d.file("missing.stl"), {"missing.stl", "no such file"});

  const std::string bin = binary_stl_bytes(kxt::cube("t"), d);
  kxt::write_text(d.file("trunc.stl"), bin.substr(0, bin.size() - 30));
  expect_input_error(d.file("trunc.stl"), {"trunc.stl", "declares 12 triangles", "truncated"});
  kxt::write_text(d.file("long.stl"), bin + std::string(50 * 3 + 7, '\0'));
  expect_input_error(d.file("long.stl"), {"long.stl", "does not match the size"});
  kxt::write_text(d.file("short.stl"), "xyz");
  expect_input_error(d.file("short.stl"), {"short.stl", "too short"});

  kxt::write_text(d.file("garbage.stl"), "solid g\n facet normal 0 0 1\n outer loop\n vertex 0 0 zero\n");
  expect_input_error(d.file("garbage.stl"), {"garbage.stl:4", "'zero' is not a number"});
  kxt::write_text(d.file("cut.stl"), "solid g\n facet normal 0 0 1\n outer loop\n vertex 0 0 0\n vertex 1 0 0\n");
  expect_input_error(d.file("cut.stl"), {"cut.stl", "truncated"});
  kxt::write_text(d.file("nan.stl"), "solid g\n facet normal 0 0 1\n outer loop\n vertex 0 0 nan\n vertex 1 0 0\n vertex 0 1 0\n endloop\n endfacet\nendsolid\n");
  expect_input_error(d.file("nan.stl"), {"nan.stl", "non-finite"});

  auto huge = kxt::cube("h");
  huge.V *= 1e30;
  kx::write_stl(d.file("huge.stl"), huge.V, huge.F);
  expect_input_error(d.file("huge.stl"), {"huge.stl", "absurd coordinate"});

  auto inf = kxt::cube("i");
  inf.V(3, 1) = std::numeric_limits<double>::infinity();
  kx::write_stl(d.file("inf.stl"), inf.V, inf.F);
  expect_input_error(d.file("inf.stl"), {"inf.stl", "non-finite"});

  auto flat = kxt::cube("z");
  flat.V.col(2).setZero();  // every triangle of the sides collapses; top and bottom overlap exactly
  flat.V.col(1).setZero();
  kx::write_stl(d.file("flat.stl"), flat.V, flat.F);
  expect_input_error(d.file("flat.stl"), {"flat.stl", "only degenerate"});
}

TEST(ReadObj, SingleAndMultiObject) {
  TempDir d;
  const std::string two =
      "# two tetrahedra\n"
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
      "o first\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
      "v 5 0 0\nv 6 0 0\nv 5 1 0\nv 5 0 1\n"
      "o second\nusemtl x\ng ignored_group\nf -4/1/1 -2/1/1 -3/1/1\nf 5 6 8\nf 5 8 7\nf 6 7 8\n";
  kxt::write_text(d.file("pair.obj"), two);
  const auto a = kx::read_assembly(d.file("pair.obj"));
  ASSERT_EQ(a.parts.size(), 2u);
  EXPECT_EQ(a.parts[0].name, "first");
  EXPECT_EQ(a.parts[1].name, "second");
  EXPECT_EQ(a.parts[1].source, d.file("pair.obj") + "#second");
  for (const auto& p : a.parts) {
    EXPECT_EQ(p.V.rows(), 4);
    EXPECT_NEAR(kx::signed_volume(p.V, p.F), 1.0 / 6.0, 1e-12);
  }
  // Without `o`, `g` groups are the parts; a quad is fan-triangulated.
  kxt::write_text(d.file("g.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\ng a\nf 1 4 3 2\nf 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\n");
  const auto g = kx::read_assembly(d.file("g.obj"));
  ASSERT_EQ(g.parts.size(), 1u);
  EXPECT_EQ(g.parts[0].name, "a");
  EXPECT_EQ(g.parts[0].F.rows(), 6);
  EXPECT_NEAR(kx::signed_volume(g.parts[0].V, g.parts[0].F), 1.0 / 3.0, 1e-12);

  kxt::write_text(d.file("bad.obj"), "v 0 0 0\nv 1 0 0\nf 1 2 3\n");
  expect_input_error(d.file("bad.obj"), {"bad.obj:3", "vertex 3", "only 2"});
  kxt::write_text(d.file("text.obj"), "v 0 0 x\n");
  expect_input_error(d.file("text.obj"), {"text.obj:1", "not a number"});
  kxt::write_text(d.file("nofaces.obj"), "v 0 0 0\n");
  expect_input_error(d.file("nofaces.obj"), {"nofaces.obj", "no faces"});
  kxt::write_text(d.file("dup.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\no x\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\no y\nf 1 3 2\no y2\n");
  EXPECT_EQ(kx::read_assembly(d.file("dup.obj")).parts.size(), 2u);
}

TEST(ReadOpenMesh, PlyAndOff) {
  TempDir d;
  kxt::write_text(d.file("tet.off"), "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  kxt::write_text(d.file("big.ply"),
                  "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                  "element face 4\nproperty list uchar int vertex_indices\nend_header\n"
                  "0 0 0\n2 0 0\n0 2 0\n0 0 2\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  kxt::write_text(d.file("notes.txt"), "not a mesh, ignored");
  const auto a = kx::read_assembly(d.path().string());
  ASSERT_EQ(a.parts.size(), 2u);
  EXPECT_EQ(a.parts[0].name, "big");  // sorted by file name
  EXPECT_EQ(a.parts[1].name, "tet");
  EXPECT_NEAR(kx::signed_volume(a.parts[0].V, a.parts[0].F), 8.0 / 6.0, 1e-12);
  EXPECT_NEAR(kx::signed_volume(a.parts[1].V, a.parts[1].F), 1.0 / 6.0, 1e-12);

  TempDir e;
  kxt::write_text(e.file("broken.ply"), "ply\nformat ascii 1.0\nelement vertex four\nend_header\n");
  expect_input_error(e.file("broken.ply"), {"broken.ply"});
  kxt::write_text(e.file("broken.off"), "OFF\n4 1 0\n0 0 0\n1 0 0\n");
  expect_input_error(e.file("broken.off"), {"broken.off"});
  kxt::write_text(e.file("empty.ply"), "");
  expect_input_error(e.file("empty.ply"), {"empty.ply", "empty file"});
}

TEST(ReadAssembly, FolderErrors) {
  TempDir d;
  expect_input_error(d.path().string(), {"no mesh files"});
  const auto c = kxt::cube("x");
  kx::write_stl(d.file("same.stl"), c.V, c.F);
  kxt::write_text(d.file("same.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n");
  expect_input_error(d.path().string(), {"duplicate part name 'same'", "same.obj", "same.stl"});
  expect_input_error(d.file("nowhere"), {"nowhere", "no such file or folder"});
  EXPECT_THROW(kx::read_assembly(d.path().string(), {"furlong"}), kx::UsageError);
}

TEST(ReadAssembly, UnreadableFile) {
  if (::geteuid() == 0) GTEST_SKIP() << "root reads files regardless of permissions";
  TempDir d;
  const auto c = kxt::cube("x");
  kx::write_stl(d.file("locked.stl"), c.V, c.F);
  std::filesystem::permissions(d.file("locked.stl"), std::filesystem::perms::none);
  expect_input_error(d.file("locked.stl"), {"locked.stl", "cannot open"});
}
