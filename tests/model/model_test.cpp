// The kinetic-model document: serialisation round trip and atomic writes.
#include "kx/model/model.h"
#include "kx/core/assembly.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

TEST(ModelJson, RoundTrip) {
  kx::Model m;
  m.source = "examples/fixture";
  m.tolerance = 0.025;
  m.parts = {{"bracket", "bracket.stl", 544, -1}, {"shaft", "shaft.stl", 96, -1}};
  m.links = {{"bracket", {"bracket"}}, {"shaft", {"shaft"}}};
  m.roots = {"bracket"};
  kx::ModelJoint j;
  j.name = "bracket__shaft";
  j.type = kx::JointType::Cylindrical;
  j.parent = "bracket";
  j.child = "shaft";
  j.point = {2.97, -185.0, -26.5};
  j.direction = {-0.0978, 0.0989, 0.9903};
  j.limits = kx::Limits{std::nullopt, 12.5};
  j.contact_parts = {"bracket", "shaft"};
  j.contact_triangles = {128, 96};
  j.contact_area = 628.3;
  j.surface = "cylinder";
  j.radius = 5.0;
  j.rms = 0.0004;
  j.needs_check = true;
  j.axis_cue = "cylinder";
  m.joints.push_back(j);
  m.isolated = {"loose"};
  m.stops.push_back({{"a", "b"}, "rests on"});
  const std::string text = kx::to_json(m);
  const kx::Model r = kx::model_from_json(text, "mem");
  EXPECT_EQ(kx::to_json(r), text);
  ASSERT_EQ(r.joints.size(), 1u);
  EXPECT_EQ(r.joints[0].limits->upper, 12.5);
  EXPECT_FALSE(r.joints[0].limits->lower.has_value());
  EXPECT_EQ(r.joints[0].point, j.point);
  EXPECT_NE(text.find("\"format\": \"kinex-model/1\""), std::string::npos);
}

TEST(ModelJson, MalformedNamesOrigin) {
  EXPECT_THROW(kx::model_from_json("{", "a.json"), kx::InputError);
  try {
    kx::model_from_json("{\"format\": \"other\"}", "b.json");
    FAIL();
  } catch (const kx::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("b.json"), std::string::npos);
  }
}

// Joint types are MODEL.md's five; any other name is refused with the file and the joint named.
TEST(ModelJson, UnknownJointTypeIsRefused) {
  kx::Model m;
  m.parts.push_back({"a", "a.stl", 12, -1});
  m.parts.push_back({"b", "b.stl", 12, -1});
  m.links = {{"a", {"a"}}, {"b", {"b"}}};
  m.roots = {"a"};
  kx::ModelJoint j;
  j.name = "a__b";
  j.parent = "a";
  j.child = "b";
  j.type = kx::JointType::Planar;
  m.joints.push_back(j);
  const std::string text = kx::to_json(m);
  EXPECT_EQ(kx::model_from_json(text, "m.json").joints.at(0).type, kx::JointType::Planar);
  std::string bad = text;
  bad.replace(bad.find("\"planar\""), 8, "\"screw\"");
  try {
    kx::model_from_json(bad, "m.json");
    FAIL() << "accepted";
  } catch (const kx::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("m.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("joint 'a__b': unknown type 'screw'"), std::string::npos) << e.what();
  }
  for (const char* t : {"revolute", "prismatic", "cylindrical", "spherical", "planar"}) EXPECT_STREQ(kx::to_string(*kx::parse_joint_type(t)), t);
}

TEST(AtomicWrite, ReplacesWholeAndLeavesNoTemporary) {
  kxt::TempDir d;
  kx::write_file_atomic(d.file("m.json"), "first");
  kx::write_file_atomic(d.file("m.json"), "second");
  std::ifstream in(d.file("m.json"));
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(s, "second");
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(d.path()), std::filesystem::directory_iterator()), 1);
  EXPECT_THROW(kx::write_file_atomic(d.file("no/such/dir/m.json"), "x"), kx::InputError);
}
