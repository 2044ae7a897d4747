// Input dispatch by registry: which source reads a path, what it opens, and what it refuses.
#include "kx/cloud/cloud.h"
#include "kx/fit/extract.h"
#include "kx/input/input.h"
#include "kx/mesh/io.h"
#include "testutil.h"

#include <gtest/gtest.h>

namespace {

TEST(MeshFormats, RegistryListsEveryFormatOnce) {
  std::vector<std::string> names;
  for (const auto& f : kx::mesh_formats()) {
    names.push_back(f.name);
    EXPECT_NE(f.objects == nullptr, f.assembly == nullptr) << f.name << ": exactly one reader";
    for (const auto& e : f.extensions) EXPECT_EQ(kx::mesh_format("part" + e), &f) << e;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"STL", "OBJ", "PLY", "OFF", "STEP"}));
  ASSERT_NE(kx::mesh_format("A.STP"), nullptr);
  EXPECT_EQ(kx::mesh_format("A.STP")->name, "STEP");
  EXPECT_EQ(kx::mesh_format("a.xyz"), nullptr);
  EXPECT_EQ(kx::mesh_extensions(true), ".stl, .obj, .ply or .off");
  EXPECT_EQ(kx::mesh_extensions(false, ", "), ".stl, .obj, .ply, .off, .step, .stp");
  EXPECT_TRUE(kx::is_mesh_file("x.Obj"));
  EXPECT_FALSE(kx::is_mesh_file("x.step"));
  EXPECT_TRUE(kx::is_step_file("x.STEP"));
}

TEST(MeshFormats, UnknownFileNamesWhatIsRead) {
  kxt::TempDir d;
  kxt::write_text(d.file("a.xyz"), "1 2 3\n");
  try {
    kx::read_assembly(d.file("a.xyz"));
    FAIL() << "read";
  } catch (const kx::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("unsupported file type '.xyz' (expected .stl, .obj, .ply, .off, .step or .stp)"),
              std::string::npos)
        << e.what();
  }
}

TEST(InputSources, PathsGoToTheirSource) {
  kxt::TempDir d;
  std::filesystem::create_directories(d.path() / "meshes");
  std::filesystem::create_directories(d.path() / "clouds");
  const kx::Part a = kxt::cube("a"), b = kxt::cube("b", 1.0, {1, 0, 0});
  kx::write_stl((d.path() / "meshes" / "a.stl").string(), a.V, a.F);
  kx::write_stl((d.path() / "meshes" / "b.stl").string(), b.V, b.F);
  kx::Assembly both;
  both.parts = {a, b};
  kx::cloud::SampleOptions so;
  so.points = 2000;
  const kx::cloud::CloudAssembly c = kx::cloud::sample(both, so);
  kx::cloud::write_cloud_assembly(c, (d.path() / "clouds").string(), true);

  EXPECT_EQ(kx::input::source_of((d.path() / "meshes").string()).name, "meshes");
  EXPECT_EQ(kx::input::source_of((d.path() / "clouds").string()).name, "point clouds");
  EXPECT_EQ(kx::input::source_of((d.path() / "clouds" / "a.pcd").string()).name, "point clouds");
  EXPECT_EQ(kx::input::source_of(d.file("nothing-here")).name, "meshes");  // the last source names what is wrong
  EXPECT_EQ(kx::input::sources().back().name, "meshes");

  for (const std::string f : {"a.stl", "a.OBJ", "a.ply", "a.off", "a.step", "a.stp", "a.pcd"}) EXPECT_TRUE(kx::input::is_assembly_file(f)) << f;
  for (const std::string f : {"a.xyz", "a", "a.json"}) EXPECT_FALSE(kx::input::is_assembly_file(f)) << f;

  const kx::input::Opened m = kx::input::open((d.path() / "meshes").string(), {"", 0, kx::gpu::Backend::Cpu, true});
  EXPECT_EQ(m.source, "meshes");
  ASSERT_TRUE(m.mesh);
  EXPECT_EQ(m.mesh->parts.size(), 2u);
  ASSERT_TRUE(m.geometry);
  EXPECT_EQ(m.geometry->part_count(), 2);
  ASSERT_EQ(m.phases.size(), 2u);
  EXPECT_EQ(m.phases[0].first, "read");
  EXPECT_EQ(m.phases[1].first, "trees");

  kx::input::Options in;
  in.units = "m";
  const kx::input::Opened p = kx::input::open((d.path() / "clouds").string(), in);
  EXPECT_EQ(p.source, "point clouds");
  EXPECT_FALSE(p.mesh);
  ASSERT_TRUE(p.geometry);
  EXPECT_EQ(p.geometry->part_count(), 2);
  EXPECT_EQ(p.geometry->units(), "m");
  EXPECT_NE(p.summary.find("2 clouds"), std::string::npos) << p.summary;

  // Meshes asked of clouds: refused before the files are read (a file that does not exist says so only
  // when read).
  in.meshes = true;
  EXPECT_THROW(kx::input::open((d.path() / "clouds" / "missing.pcd").string(), in), kx::UsageError);
}

}  // namespace
