// The malformed-input corpus (tests/corpus): every entry run through `kinex extract` (and `kinex info`),
// with its exact outcome. Bad input: exit code 1, one line on stderr naming the file and the problem,
// nothing on stdout, nothing written. Odd but valid input: the model, with the parts, isolated parts,
// joints and warnings it should have.
#include "kx/model/model.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <random>
#include <thread>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numbers>
#include <ostream>
#include <set>
#include <sys/stat.h>

namespace fs = std::filesystem;

namespace {

const std::string kCorpus = std::string(KINEX_SOURCE_DIR) + "/tests/corpus";

struct Entry {
  std::string name;                 ///< file or folder in tests/corpus
  int code;                         ///< expected exit code
  std::vector<std::string> named;   ///< paths (relative to the corpus) the message must name
  std::string problem;              ///< what the message must say (bad input), empty for valid input
  std::function<void(const kx::Model&, const std::string& err)> check;  ///< valid input: the model
};

std::vector<std::string> names(const std::vector<kx::ModelPart>& parts) {
  std::vector<std::string> n;
  for (const auto& p : parts) n.push_back(p.name);
  return n;
}

// A valid file of one closed part of `triangles` triangles, touching nothing, with these warnings.
std::function<void(const kx::Model&, const std::string&)> lone_part(const std::string& part, long triangles,
                                                                    std::vector<std::string> warnings = {}) {
  return [=](const kx::Model& m, const std::string& err) {
    ASSERT_EQ(m.parts.size(), 1u);
    EXPECT_EQ(m.parts[0].name, part);
    EXPECT_EQ(m.parts[0].triangles, triangles);
    EXPECT_EQ(m.isolated, std::vector<std::string>{part});
    EXPECT_TRUE(m.joints.empty());
    for (const auto& w : warnings) EXPECT_NE(err.find(w), std::string::npos) << "missing warning '" << w << "' in:\n" << err;
    if (warnings.empty()) {
      EXPECT_EQ(err.find("warning"), std::string::npos) << err;
    }
  };
}

// A valid point cloud of one part of `points` points, touching nothing, with these warnings.
std::function<void(const kx::Model&, const std::string&)> lone_cloud(const std::string& part, long points,
                                                                     std::vector<std::string> warnings = {}) {
  return [=](const kx::Model& m, const std::string& err) {
    ASSERT_EQ(m.parts.size(), 1u);
    EXPECT_EQ(m.parts[0].name, part);
    EXPECT_EQ(m.parts[0].points, points);
    EXPECT_EQ(m.isolated, std::vector<std::string>{part});
    EXPECT_TRUE(m.joints.empty());
    for (const auto& w : warnings) EXPECT_NE(err.find(w), std::string::npos) << "missing warning '" << w << "' in:\n" << err;
    if (warnings.empty()) {
      EXPECT_EQ(err.find("warning"), std::string::npos) << err;
    }
  };
}

void PrintTo(const Entry& e, std::ostream* os) { *os << e.name; }

Entry bad(std::string name, std::string problem, std::vector<std::string> named = {}) {
  if (named.empty()) named.push_back(name);
  return {std::move(name), 1, std::move(named), std::move(problem), nullptr};
}
Entry good(std::string name, std::function<void(const kx::Model&, const std::string&)> check) {
  return {std::move(name), 0, {}, {}, std::move(check)};
}

const std::vector<Entry>& corpus() {
  static const std::vector<Entry> entries = {
      // ---- STL ----
      bad("empty.stl", ": empty file"),
      bad("stl_truncated_binary.stl", "declares 12 triangles (684 bytes) but the file has 334 bytes (truncated)"),
      bad("stl_count_mismatch.stl", "declares 11 triangles (634 bytes) but the file has 684 bytes (triangle count does not match the size)"),
      bad("stl_huge_count.stl", "declares 4294967295 triangles (214748364834 bytes) but the file has 184 bytes (truncated)"),
      bad("stl_too_short.stl", "30 bytes is too short for an STL file"),
      bad("stl_binary_empty.stl", "no triangles (empty mesh)"),
      bad("stl_ascii_no_facets.stl", "no triangles (empty mesh)"),
      bad("stl_nan_binary.stl", "vertex 7 has a non-finite coordinate (nan)"),
      bad("stl_inf_binary.stl", "vertex 8 has a non-finite coordinate (inf)"),
      bad("stl_nan_ascii.stl", "vertex 5 has a non-finite coordinate (nan)"),
      bad("stl_inf_ascii.stl", "vertex 8 has a non-finite coordinate (-inf)"),
      bad("stl_overflow_ascii.stl", "vertex 7 has a non-finite coordinate (inf)"),
      bad("stl_garbage_number.stl", "stl_garbage_number.stl:26: '1O' is not a number"),
      bad("stl_garbage_keyword.stl", "stl_garbage_keyword.stl:3: expected 'loop', found 'lop'"),
      bad("stl_garbage_text.stl", "stl_garbage_text.stl:2: expected 'normal', found 'dolor'"),
      bad("stl_ascii_truncated.stl", "stl_ascii_truncated.stl:47: file ends where a number was expected (truncated?)"),
      bad("stl_ascii_no_endsolid.stl", "stl_ascii_no_endsolid.stl:86: no 'endsolid': the file is truncated"),
      bad("stl_zero_area_only.stl", "only degenerate (zero-area) triangles, 3 of them"),
      bad("stl_coords_1e30_binary.stl", "vertex 1 has an absurd coordinate (1e+30; limit 1e+09 model units)"),
      bad("stl_coords_1e30_ascii.stl", "vertex 0 has an absurd coordinate (1e+30; limit 1e+09 model units)"),
      good("stl_binary_solid_header.stl", lone_part("stl_binary_solid_header", 12)),
      good("stl_crlf_ascii.stl", lone_part("stl_crlf_ascii", 12)),
      good("stl_nonmanifold.stl", lone_part("stl_nonmanifold", 13, {"open mesh, 2 boundary edges", "1 non-manifold edges"})),
      good("stl_degenerate_and_duplicate.stl",
           lone_part("stl_degenerate_and_duplicate", 12, {"dropped 2 degenerate triangles", "dropped 2 duplicate triangles"})),
      // ---- assemblies, folders, links ----
      good("one_part.stl", lone_part("one_part", 12)),
      good("coords_near_limit.obj", lone_part("coords_near_limit", 12)),
      good("apart",
           [](const kx::Model& m, const std::string& err) {
             EXPECT_EQ(names(m.parts), (std::vector<std::string>{"left", "right", "top"}));
             EXPECT_EQ(m.isolated, (std::vector<std::string>{"left", "right", "top"}));
             EXPECT_EQ(m.links.size(), 3u);
             EXPECT_TRUE(m.joints.empty());
             EXPECT_EQ(err.find("warning"), std::string::npos) << err;
           }),
      good("flipped_normals",
           [](const kx::Model& m, const std::string& err) {
             // Mis-oriented but valid: re-oriented with a warning per part, and the joint as the truth has it.
             EXPECT_NE(err.find("flipped_normals/bracket.stl (part 'bracket'): re-oriented 258 of 258 triangles"), std::string::npos) << err;
             EXPECT_NE(err.find("flipped_normals/shaft.stl (part 'shaft'): re-oriented 140 of 418 triangles"), std::string::npos) << err;
             std::ifstream in(kCorpus + "/flipped_normals/truth.json");
             const kx::Model truth = kx::model_from_json({std::istreambuf_iterator<char>(in), {}}, "truth.json");
             EXPECT_EQ(names(m.parts), (std::vector<std::string>{"bracket", "shaft"}));
             EXPECT_TRUE(m.isolated.empty());
             ASSERT_EQ(m.joints.size(), 1u);
             ASSERT_EQ(truth.joints.size(), 1u);
             const auto& j = m.joints[0];
             const auto& t = truth.joints[0];
             EXPECT_EQ(j.type, kx::JointType::Revolute);
             EXPECT_EQ(j.parent, "bracket");
             EXPECT_EQ(j.child, "shaft");
             EXPECT_GT(std::abs(j.direction.dot(t.direction)), std::cos(1e-3 * std::numbers::pi / 180));
             const Eigen::Vector3d d = (j.point - t.point) - (j.point - t.point).dot(t.direction) * t.direction;
             EXPECT_LT(d.norm(), 1e-3);
             ASSERT_TRUE(j.radius.has_value());
             EXPECT_NEAR(*j.radius, *t.radius, 1e-3);
           }),
      bad("duplicate_names", "duplicate part name 'a'", {"duplicate_names/a.obj", "duplicate_names/a.stl"}),
      bad("dangling_symlink", "dangling symbolic link (its target 'missing_target.stl' does not exist)", {"dangling_symlink/gone.stl"}),
      bad("dangling_symlink.stl", "dangling symbolic link (its target 'no_such_part.stl' does not exist)"),
      bad("folder_named_stl.stl", "folder holds no mesh files (.stl, .obj, .ply, .off)"),
      bad("folder_with_dir_part", "is a folder, not a mesh file", {"folder_with_dir_part/sub.stl"}),
      bad("no_meshes", "folder holds no mesh files (.stl, .obj, .ply, .off)"),
      // ---- OBJ ----
      bad("obj_bad_index.obj", "obj_bad_index.obj:16: face refers to vertex 9, but only 8 are defined so far"),
      bad("obj_zero_index.obj", "obj_zero_index.obj:9: face refers to vertex 0, but only 8 are defined so far"),
      bad("obj_negative_out_of_range.obj", "obj_negative_out_of_range.obj:9: face refers to vertex -9, but only 8 are defined so far"),
      bad("obj_garbage_number.obj", "obj_garbage_number.obj:4: '1,5' is not a number"),
      bad("obj_garbage_index.obj", "obj_garbage_index.obj:11: 'six' is not a vertex index"),
      bad("obj_short_vertex.obj", "obj_short_vertex.obj:7: vertex needs three coordinates"),
      bad("obj_no_faces.obj", "obj_no_faces.obj: no faces"),
      bad("obj_nan.obj", "vertex 5 has a non-finite coordinate (nan)"),
      good("obj_negative_indices.obj", lone_part("obj_negative_indices", 12)),
      good("obj_multi_object.obj",
           [](const kx::Model& m, const std::string& err) {
             // One part per `o`; the object without faces is left out; a repeated name continues its object.
             EXPECT_EQ(names(m.parts), (std::vector<std::string>{"first", "second"}));
             for (const auto& p : m.parts) EXPECT_EQ(p.triangles, 12);
             EXPECT_EQ(m.isolated, (std::vector<std::string>{"first", "second"}));
             EXPECT_EQ(err.find("warning"), std::string::npos) << err;
           }),
      // ---- PLY ----
      bad("ply_bad_magic.ply", "ply_bad_magic.ply:1: not a PLY file (first line is not 'ply')"),
      bad("ply_bad_format.ply", "ply_bad_format.ply:2: malformed 'format' line"),
      bad("ply_bad_element.ply", "ply_bad_element.ply:3: malformed 'element' line (count must be a whole number)"),
      bad("ply_no_end_header.ply", "PLY header has no 'end_header' (truncated?)"),
      bad("ply_huge_count.ply", "PLY header declares 4294967295 face elements, more than the 156 bytes after the header can hold (truncated?)"),
      bad("ply_binary_huge_count.ply", "PLY header declares 2000000000 vertex elements, more than the 252 bytes after the header can hold"),
      bad("ply_binary_huge_list.ply", "face element 0 declares a list of 2147483647 values, more than the rest of the file holds (truncated?)"),
      bad("ply_binary_truncated.ply", "face element 5 declares a list of 3 values, more than the rest of the file holds (truncated?)"),
      bad("ply_face_out_of_range.ply", "ply_face_out_of_range.ply:28: face refers to vertex 50, but there are only 8"),
      bad("ply_face_short.ply", "ply_face_short.ply:28: a list of 4 values, but the line holds only 3 more"),
      bad("ply_garbage_number.ply", "ply_garbage_number.ply:12: 'ten' is not a number"),
      bad("ply_nan.ply", "ply_nan.ply:15: 'nan' is not a finite number in float range"),
      bad("ply_unsupported_list.ply", "ply_unsupported_list.ply:9: list property 'texcoord' of element 'face' is not supported"),
      // ---- OFF ----
      bad("off_bad_magic.off", "not an OFF file (no 'OFF' header)"),
      bad("off_bad_counts.off", "OFF header lacks whole-number vertex and face counts"),
      bad("off_counts_on_magic_line.off", "off_counts_on_magic_line.off:1: the vertex, face and edge counts belong on the line after 'OFF'"),
      bad("off_huge_count.off", "OFF header declares 99999999 vertices and 99999999 faces, more than the file's 156 remaining bytes can hold"),
      bad("off_huge_face.off", "off_huge_face.off:21: a face of 2000000000 vertices, but the line lists only 3"),
      bad("off_truncated.off", "OFF header declares 8 vertices and 12 faces, more than the file's 116 remaining bytes can hold (truncated?)"),
      bad("off_face_out_of_range.off", "off_face_out_of_range.off:21: face refers to vertex 8, but there are only 8"),
      bad("off_face_colours_without_coff.off", "off_face_colours_without_coff.off:21: more values than the face's 3 vertex indices"),
      bad("off_nan.off", "off_nan.off:10: 'nan' is not a finite number in float range"),
      bad("off_binary.off", "binary OFF is not supported"),
      // ---- STEP (written by OpenCASCADE 7.6.3's STEPCAFControl_Writer, then cut or broken by hand) ----
      bad("step_truncated.step", "the STEP file does not end with 'END-ISO-10303-21;' (truncated?)"),
      bad("step_garbage.step", "malformed STEP data (76 syntax errors; the first: Line 11: Incorrect syntax: unexpected IDENT, expecting ENTITY)"),
      bad("step_bad_reference.step", "malformed STEP data (entity #315 ADVANCED_FACE: Parameter n0.1 (face_bound) : Entity has illegal type)"),
      bad("step_not_step.stp", "not a STEP file (it does not start with 'ISO-10303-21;')"),
      bad("step_no_shapes.step", "no shapes (the STEP file has nothing to transfer)"),
      bad("step_no_solids.step", "no solids (1 shells without a volume)"),
      bad("step_shell_without_volume.step", "no solids (1 shells without a volume)"),
      bad("step_absurd_size.step", "absurd size: coordinates reach 1e+12 mm (limit 1e+09 model units)"),
      bad("step_centimetre.step", "length unit 'centimetre' is not one kinex reads (mm, m or inch)"),
      good("step_two_parts.step",
           [](const kx::Model& m, const std::string& err) {
             // Two instances of two products in metres, apart; the instance names made file-safe.
             EXPECT_EQ(m.units, "m");
             EXPECT_EQ(names(m.parts), (std::vector<std::string>{"left_block_1", "right_.._block_1"}));
             EXPECT_EQ(m.isolated, (std::vector<std::string>{"left_block_1", "right_.._block_1"}));
             EXPECT_NEAR(m.tolerance, 2e-4 * std::sqrt(0.06 * 0.06 + 0.02 * 0.02 + 0.03 * 0.03), 1e-12);
             for (const auto& p : m.parts) EXPECT_EQ(p.source.rfind(kCorpus + "/step_two_parts.step#", 0), 0u) << p.source;
             EXPECT_TRUE(m.joints.empty());
             EXPECT_EQ(err.find("warning"), std::string::npos) << err;
           }),
      // ---- point clouds: PCD ----
      bad("pcd_empty.pcd", ": empty file"),
      bad("pcd_garbage_header.pcd", "not a PCD file (its header starts with 'Lorem')"),
      bad("pcd_bad_header.pcd", "pcd_bad_header.pcd:3: SIZE lists 2 values, but FIELDS names 3"),
      bad("pcd_no_data_line.pcd", "PCD header has no 'DATA' line (truncated?)"),
      bad("pcd_bad_data_kind.pcd", "pcd_bad_data_kind.pcd:11: DATA 'compressed' is not ascii, binary or binary_compressed"),
      bad("pcd_no_xyz.pcd", "pcd_no_xyz.pcd:3: no 'x' field (a point cloud needs x, y and z)"),
      bad("pcd_integer_xyz.pcd", "pcd_integer_xyz.pcd:3: field 'x' must be TYPE F (SIZE 4 or 8) with COUNT 1"),
      bad("pcd_huge_count.pcd", "pcd_huge_count.pcd:6: COUNT '2000000000' is not a whole number from 1 to 1048576"),
      bad("pcd_points_mismatch.pcd", "pcd_points_mismatch.pcd:10: POINTS 25, but WIDTH x HEIGHT = 20 x 1 = 20 (count mismatch)"),
      bad("pcd_truncated_binary.pcd", "declares 20 points (240 bytes of binary data) but the file has 144 bytes after the header (truncated)"),
      bad("pcd_huge_points.pcd", "declares 2000000000 points (24000000000 bytes of binary data) but the file has 240 bytes after the header (truncated)"),
      bad("pcd_ascii_huge_points.pcd", "declares 2000000000 points of 3 values, more than the 547 bytes after the header can hold (truncated?)"),
      bad("pcd_ascii_truncated.pcd", "the file ends after 15 of 20 points (truncated?)"),
      bad("pcd_ascii_short_line.pcd", "pcd_ascii_short_line.pcd:21: 2 values on the line, but a point has 3 (FIELDS and COUNT)"),
      bad("pcd_ascii_garbage_number.pcd", "pcd_ascii_garbage_number.pcd:17: '1.O' is not a number (field 'x')"),
      bad("pcd_nan.pcd", "pcd_nan.pcd:19: point 7 has a non-finite coordinate (nan)"),
      bad("pcd_inf_binary.pcd", "point 3 has a non-finite coordinate (inf)"),
      bad("pcd_coords_1e30.pcd", "pcd_coords_1e30.pcd:16: point 4 has an absurd coordinate (1e+30; limit 1e+09 model units)"),
      bad("pcd_too_few_points.pcd", "only 5 points (a cloud part needs at least 10)"),
      bad("pcd_compressed_truncated.pcd", "binary_compressed data says 248 compressed bytes, but the file has 124 bytes after the sizes (truncated)"),
      bad("pcd_compressed_size_mismatch.pcd",
          "binary_compressed data says 252 bytes uncompressed, but the header declares 20 points (240 bytes uncompressed)"),
      bad("pcd_compressed_huge.pcd", "declares 20000000 points (240000000 bytes uncompressed), more than 248 LZF-compressed bytes can expand to"),
      bad("pcd_compressed_corrupt.pcd", "binary_compressed data is corrupt (it does not decompress to the declared size)"),
      good("pcd_ascii_normals.pcd", lone_cloud("pcd_ascii_normals", 200)),
      good("pcd_binary_compressed.pcd", lone_cloud("pcd_binary_compressed", 200)),
      good("pcd_pcl_padded_binary.pcd", lone_cloud("pcd_pcl_padded_binary", 50)),
      good("pcd_pcl_padded_compressed.pcd", lone_cloud("pcd_pcl_padded_compressed", 50)),
      good("pcd_nan_normals.pcd", lone_cloud("pcd_nan_normals", 200, {"2 of 200 normals in the file are not usable (non-finite or zero); normals estimated"})),
      // ---- point clouds: PLY without faces, folders ----
      bad("ply_cloud_truncated.ply", "PLY header declares 20 vertex elements, more than the 156 bytes after the header can hold (truncated?)"),
      bad("ply_cloud_nan.ply", "point 6 has a non-finite coordinate (nan)"),
      bad("ply_cloud_edge_element.ply", "ply_cloud_edge_element.ply:8: element 'edge' is not supported in a point-cloud PLY"),
      good("ply_cloud_ascii.ply", lone_cloud("ply_cloud_ascii", 200)),
      good("ply_cloud_pcl_camera.ply", lone_cloud("ply_cloud_pcl_camera", 50)),
      bad("cloud_duplicate_names", "duplicate part name 'a'", {"cloud_duplicate_names/a.pcd", "cloud_duplicate_names/a.ply"}),
      bad("cloud_folder_part", "is a folder, not a point-cloud file", {"cloud_folder_part/sub.pcd"}),
      bad("cloud_mixed_with_mesh", "mixes mesh files", {"cloud_mixed_with_mesh/mesh.stl", "cloud_mixed_with_mesh/cloud.pcd"}),
      good("cloud_folder",
           [](const kx::Model& m, const std::string& err) {
             EXPECT_EQ(names(m.parts), (std::vector<std::string>{"left", "right"}));
             for (const auto& p : m.parts) EXPECT_EQ(p.points, 200);
             EXPECT_EQ(m.isolated, (std::vector<std::string>{"left", "right"}));
             EXPECT_EQ(err.find("warning"), std::string::npos) << err;
           }),
  };
  return entries;
}

// No sanitizer report and no signal: a crash is never an acceptable answer to bad input.
void expect_clean_exit(const kxt::Run& r) {
  EXPECT_LT(r.code, 128) << "killed by signal " << r.code - 128 << "\n" << r.err;
  for (const char* s : {"runtime error:", "AddressSanitizer", "LeakSanitizer", "UndefinedBehaviorSanitizer"})
    EXPECT_EQ(r.err.find(s), std::string::npos) << r.err;
}

void expect_bad_input(const kxt::Run& r, const Entry& e) {
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "one line expected:\n" << r.err;
  EXPECT_EQ(r.err.rfind("kinex: error: ", 0), 0u) << r.err;
  for (const auto& n : e.named) EXPECT_NE(r.err.find(kCorpus + "/" + n), std::string::npos) << "does not name " << n << ":\n" << r.err;
  EXPECT_NE(r.err.find(e.problem), std::string::npos) << "expected '" << e.problem << "' in:\n" << r.err;
}

class Corpus : public ::testing::TestWithParam<Entry> {};

TEST_P(Corpus, ExtractGivesTheExactOutcome) {
  const Entry& e = GetParam();
  const std::string input = kCorpus + "/" + e.name;
  ASSERT_TRUE(fs::exists(fs::symlink_status(input))) << input;
  kxt::TempDir out;
  const std::string model = out.file("m.json");
  const kxt::Run r = kxt::run_kinex({"extract", input, "-o", model, "--backend", "cpu"});
  expect_clean_exit(r);
  if (e.code != 0) {
    expect_bad_input(r, e);
    EXPECT_TRUE(fs::is_empty(out.path())) << "something was written";
    return;
  }
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.out.empty());
  ASSERT_TRUE(fs::exists(model)) << r.err;
  std::ifstream in(model);
  const kx::Model m = kx::model_from_json({std::istreambuf_iterator<char>(in), {}}, model);
  e.check(m, r.err);
}

TEST_P(Corpus, InfoExitsTheSameWay) {
  const Entry& e = GetParam();
  const kxt::Run r = kxt::run_kinex({"info", kCorpus + "/" + e.name});
  expect_clean_exit(r);
  if (e.code != 0) {
    expect_bad_input(r, e);
  } else {
    EXPECT_EQ(r.code, 0) << r.err;
  }
}

// Point clouds through `kinex info`: one row per part with its point count and where its normals came from.
TEST(CorpusClouds, InfoListsPartsPointsAndNormals) {
  const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
      {"pcd_ascii_normals.pcd", {"1 point-cloud parts", "pcd_ascii_normals", " 200 file"}},
      {"pcd_binary_compressed.pcd", {"pcd_binary_compressed", " 200 estimated"}},
      {"ply_cloud_ascii.ply", {"ply_cloud_ascii", " 200 file"}},
      {"cloud_folder", {"2 point-cloud parts", "left", "right", " 200 estimated"}},
  };
  for (const auto& [name, lines] : cases) {
    const kxt::Run r = kxt::run_kinex({"info", kCorpus + "/" + name});
    expect_clean_exit(r);
    EXPECT_EQ(r.code, 0) << r.err;
    for (const auto& l : lines) EXPECT_NE(r.out.find(l), std::string::npos) << name << ": missing '" << l << "' in:\n" << r.out;
  }
}

std::string test_name(const ::testing::TestParamInfo<Entry>& info) {
  std::string n;
  for (char c : info.param.name) n += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return n;
}

INSTANTIATE_TEST_SUITE_P(Entries, Corpus, ::testing::ValuesIn(corpus()), test_name);

TEST(CorpusTable, CoversEveryEntry) {
  std::set<std::string> listed, present;
  for (const auto& e : corpus()) EXPECT_TRUE(listed.insert(e.name).second) << "listed twice: " << e.name;
  for (const auto& d : fs::directory_iterator(kCorpus))
    if (d.path().filename() != "README.md") present.insert(d.path().filename().string());
  EXPECT_EQ(listed, present);
  EXPECT_GE(present.size(), 25u);
  EXPECT_TRUE(fs::is_symlink(kCorpus + "/dangling_symlink.stl")) << "the checkout must keep symbolic links";
}

// Every entry again and again, as a batch's workers meet bad files: several runs at a time on busy cores,
// with the default backend (so the OpenCL set-up starts on a background thread while the input is read),
// each entry's first run with a cold PoCL kernel cache and the rest with a warm one. Every run must end
// with the entry's documented exit code: a run that prints its message and then dies at exit (the driver
// still loading while static destructors run) shows here as a signal. KINEX_CORPUS_RUNS sets the runs per
// bad entry (default 20; valid entries run a tenth as often, at least twice).
TEST(CorpusRepeated, EveryRunEndsWithTheDocumentedExitCode) {
  long runs = 20;
  if (const char* v = std::getenv("KINEX_CORPUS_RUNS")) runs = std::max(1L, std::atol(v));
  kxt::TempDir caches;
  const std::string warm = caches.file("warm");
  struct Job {
    const Entry* e;
    std::string cache;
  };
  std::vector<Job> jobs;
  std::size_t cold = 0;
  for (const Entry& e : corpus()) {
    const long n = e.code == 0 ? std::max(2L, runs / 10) : runs;
    for (long k = 0; k < n; ++k) jobs.push_back({&e, k == 0 ? caches.file("cold" + std::to_string(cold++)) : warm});
  }
  // Interleave the entries, so that cold and warm runs and slow and fast entries run beside each other.
  std::mt19937 rng(17);
  std::shuffle(jobs.begin(), jobs.end(), rng);
  std::atomic<std::size_t> next{0};
  std::mutex m;
  std::map<std::string, std::map<int, long>> outcomes;  // entry -> exit code -> runs
  std::vector<std::string> failures;
  auto work = [&] {
    for (std::size_t i; (i = next++) < jobs.size();) {
      const Job& j = jobs[i];
      kxt::TempDir out;
      const kxt::Run r = kxt::run_kinex({"extract", kCorpus + "/" + j.e->name, "-o", out.file("m.json")}, {"POCL_CACHE_DIR=" + j.cache});
      std::lock_guard<std::mutex> lock(m);
      ++outcomes[j.e->name][r.code];
      if (r.code != j.e->code && failures.size() < 20)
        failures.push_back(j.e->name + ": exit " + std::to_string(r.code) + " (expected " + std::to_string(j.e->code) + "):\n" + r.err);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < 4; ++t) pool.emplace_back(work);
  for (auto& t : pool) t.join();
  long total = 0, wrong = 0;
  for (const auto& [name, codes] : outcomes)
    for (const auto& [code, n] : codes) {
      total += n;
      const Entry* e = nullptr;
      for (const Entry& x : corpus())
        if (x.name == name) e = &x;
      if (e && code != e->code) wrong += n;
    }
  EXPECT_EQ(total, static_cast<long>(jobs.size()));
  EXPECT_EQ(wrong, 0) << "of " << total << " runs";
  for (const auto& f : failures) ADD_FAILURE() << f;
  std::printf("%ld runs over %zu corpus entries (%zu with a cold kernel cache), %ld with another exit code than documented\n", total,
              corpus().size(), cold, wrong);
}

// Entries that cannot be committed: made here, at run time.
TEST(CorpusRuntime, PipeNamedLikeAMeshIsRefusedNotWaitedOn) {
  kxt::TempDir d;
  fs::create_directories(d.path() / "asm");
  fs::copy_file(kCorpus + "/one_part.stl", d.path() / "asm" / "one_part.stl");
  ASSERT_EQ(::mkfifo((d.path() / "asm" / "pipe.stl").c_str(), 0600), 0);
  const kxt::Run r = kxt::run_kinex({"extract", (d.path() / "asm").string(), "-o", d.file("m.json"), "--backend", "cpu"});
  expect_clean_exit(r);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("asm/pipe.stl: not a regular file"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d.file("m.json")));
}

TEST(CorpusRuntime, PipeNamedLikeACloudIsRefusedNotWaitedOn) {
  kxt::TempDir d;
  fs::create_directories(d.path() / "asm");
  fs::copy_file(kCorpus + "/pcd_ascii_normals.pcd", d.path() / "asm" / "a.pcd");
  ASSERT_EQ(::mkfifo((d.path() / "asm" / "pipe.pcd").c_str(), 0600), 0);
  for (const char* cmd : {"info", "extract"}) {
    const kxt::Run r = kxt::run_kinex({cmd, (d.path() / "asm").string()});
    expect_clean_exit(r);
    EXPECT_EQ(r.code, 1) << cmd;
    EXPECT_NE(r.err.find("asm/pipe.pcd: not a regular file"), std::string::npos) << cmd << ": " << r.err;
  }
}

TEST(CorpusRuntime, LinkToADeviceIsRefusedNotReadForever) {
  kxt::TempDir d;
  fs::create_symlink("/dev/zero", d.path() / "zero.obj");
  const kxt::Run r = kxt::run_kinex({"extract", d.file("zero.obj"), "-o", d.file("m.json"), "--backend", "cpu"});
  expect_clean_exit(r);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("zero.obj: not a regular file"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d.file("m.json")));
}

}  // namespace
