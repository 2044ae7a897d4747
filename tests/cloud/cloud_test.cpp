// Point clouds: PCD round trips, sampling (area-uniform, reproducible, noise), estimated normals against
// the true ones, the input checks.
#include "kx/cloud/cloud.h"
#include "kx/synth/synth.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <sys/stat.h>

namespace fs = std::filesystem;
using kxt::TempDir;

namespace {

const std::string kCorpus = std::string(KINEX_SOURCE_DIR) + "/tests/corpus";

// Asserts that reading `path` throws InputError whose message names the file and contains each fragment.
void expect_input_error(const std::string& path, std::initializer_list<std::string> fragments) {
  try {
    kx::cloud::read_cloud_assembly(path);
    FAIL() << "no error reading " << path;
  } catch (const kx::InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << "message does not name the file: " << m;
    for (const auto& f : fragments) EXPECT_NE(m.find(f), std::string::npos) << "message: " << m << "\nmissing: " << f;
  }
}

kx::Assembly one_part(kx::Part p) {
  kx::Assembly a;
  a.source = "test";
  a.parts.push_back(std::move(p));
  return a;
}

// A box [0,sx] x [0,sy] x [0,sz], closed and outward.
kx::Part box(double sx, double sy, double sz) {
  kx::Part p = kxt::cube("box");
  for (Eigen::Index i = 0; i < p.V.rows(); ++i) p.V.row(i) = p.V.row(i).cwiseProduct(Eigen::RowVector3d(sx, sy, sz));
  return p;
}

// A tube about +z from z = 0 to len: outer radius ro, bore radius ri, `segs` facets around; closed and
// outward (the bore's facets face the axis, the annular caps face -z and +z).
kx::Part tube(double ro, double ri, double len, int segs) {
  kx::Part p;
  p.name = "tube";
  p.V.resize(4 * segs, 3);
  auto at = [&](int ring, int s) { return ring * segs + (s % segs); };  // rings: 0 outer z0, 1 outer z1, 2 inner z0, 3 inner z1
  for (int s = 0; s < segs; ++s) {
    const double t = 2 * std::numbers::pi * s / segs, c = std::cos(t), n = std::sin(t);
    p.V.row(at(0, s)) << ro * c, ro * n, 0;
    p.V.row(at(1, s)) << ro * c, ro * n, len;
    p.V.row(at(2, s)) << ri * c, ri * n, 0;
    p.V.row(at(3, s)) << ri * c, ri * n, len;
  }
  std::vector<std::array<int, 3>> f;
  auto quad = [&](int a, int b, int c, int d) {  // counter-clockwise seen from the side it faces
    f.push_back({a, b, c});
    f.push_back({a, c, d});
  };
  for (int s = 0; s < segs; ++s) {
    quad(at(0, s), at(0, s + 1), at(1, s + 1), at(1, s));  // outer wall, facing out
    quad(at(2, s), at(3, s), at(3, s + 1), at(2, s + 1));  // bore, facing the axis
    quad(at(1, s), at(1, s + 1), at(3, s + 1), at(3, s));  // top cap, +z
    quad(at(0, s), at(2, s), at(2, s + 1), at(0, s + 1));  // bottom cap, -z
  }
  p.F.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (std::size_t i = 0; i < f.size(); ++i) p.F.row(static_cast<Eigen::Index>(i)) << f[i][0], f[i][1], f[i][2];
  return p;
}

Eigen::Isometry3d some_pose() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()) * Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitX())).toRotationMatrix();
  T.translation() = Eigen::Vector3d(120, -45, 310);
  return T;
}

void transform(kx::cloud::CloudPart& c, const Eigen::Isometry3d& T) {
  for (Eigen::Index i = 0; i < c.P.rows(); ++i) {
    c.P.row(i) = (T * Eigen::Vector3d(c.P.row(i).transpose())).transpose();
    c.N.row(i) = (T.linear() * Eigen::Vector3d(c.N.row(i).transpose())).transpose();
  }
}

struct Agreement {
  double same_side = 0;      ///< fraction of all points whose estimated normal is on the true normal's side
  double worst_deg = 0;      ///< largest angle between the normal lines (sign aside) over the points in `interior`
  double p99_deg = 0;        ///< the 99th percentile of those angles
  std::size_t interior = 0;  ///< points counted for the angles
};

// Estimated normals of `truth` (its N are the true ones) against the truth; mask: which points lie away from edges.
Agreement estimate_and_compare(const kx::cloud::CloudPart& truth, const std::vector<char>& away_from_edges, int k = 16) {
  kx::cloud::CloudPart c = truth;
  c.N.setZero();
  kx::cloud::estimate_normals(c, k);
  Agreement a;
  std::size_t same = 0;
  std::vector<double> angles;
  for (Eigen::Index i = 0; i < c.P.rows(); ++i) {
    const double d = c.N.row(i).dot(truth.N.row(i));
    EXPECT_NEAR(c.N.row(i).norm(), 1.0, 1e-9);
    if (d > 0) ++same;
    if (away_from_edges[static_cast<std::size_t>(i)]) {
      ++a.interior;
      angles.push_back(std::acos(std::min(1.0, std::abs(d))) * 180 / std::numbers::pi);
    }
  }
  if (!angles.empty()) {
    std::sort(angles.begin(), angles.end());
    a.worst_deg = angles.back();
    a.p99_deg = angles[angles.size() * 99 / 100];
  }
  a.same_side = static_cast<double>(same) / static_cast<double>(c.P.rows());
  return a;
}

// k-NN neighbourhood radius on a surface of area `area` sampled with n points: pi r^2 n / area = k.
double knn_radius(double area, long n, int k = 16) { return std::sqrt(k * area / (std::numbers::pi * static_cast<double>(n))); }

}  // namespace

// ---- writing and reading PCD ----

TEST(CloudPcd, RoundTripWithNormals) {
  TempDir d;
  kx::cloud::SampleOptions o;
  o.points = 2000;
  const auto c = kx::cloud::sample(one_part(box(2, 3, 4)), o);
  kx::cloud::write_pcd(d.file("p.pcd"), c.parts[0], true);
  const auto r = kx::cloud::read_cloud_assembly(d.file("p.pcd"));
  ASSERT_EQ(r.parts.size(), 1u);
  const auto& p = r.parts[0];
  EXPECT_EQ(p.name, "p");
  EXPECT_EQ(p.source, d.file("p.pcd"));
  ASSERT_EQ(p.P.rows(), 2000);
  EXPECT_TRUE(p.normals_from_file);
  // float32 on disk: coordinates up to 4 round to within 2^-22 (half an ulp at 4), unit normals to 2^-24.
  EXPECT_LT((p.P - c.parts[0].P).cwiseAbs().maxCoeff(), 4.8e-7);
  EXPECT_LT((p.N - c.parts[0].N).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_TRUE(r.warnings.empty());
  for (const auto& f : fs::directory_iterator(d.path())) EXPECT_EQ(f.path().filename(), "p.pcd") << "left behind: " << f.path();
}

TEST(CloudPcd, RoundTripWithoutNormalsEstimatesThem) {
  TempDir d;
  kx::cloud::SampleOptions o;
  o.points = 3000;
  const auto c = kx::cloud::sample(one_part(box(2, 3, 4)), o);
  kx::cloud::write_pcd(d.file("q.pcd"), c.parts[0], false);
  const std::string bytes = kxt::read_text(d.file("q.pcd"));
  EXPECT_NE(bytes.find("FIELDS x y z\n"), std::string::npos);
  EXPECT_NE(bytes.find("DATA binary\n"), std::string::npos);
  EXPECT_EQ(bytes.size(), bytes.find("DATA binary\n") + 12 + 3000u * 12u);
  const auto r = kx::cloud::read_cloud_assembly(d.file("q.pcd"));
  const auto& p = r.parts[0];
  EXPECT_FALSE(p.normals_from_file);
  EXPECT_LT((p.P - c.parts[0].P).cwiseAbs().maxCoeff(), 4.8e-7);
  ASSERT_EQ(p.N.rows(), 3000);
  std::size_t same = 0;
  for (Eigen::Index i = 0; i < p.N.rows(); ++i) same += p.N.row(i).dot(c.parts[0].N.row(i)) > 0;
  EXPECT_GE(same, 2970u);  // >= 99 % on the right side
}

TEST(CloudPcd, AssemblyFolderRoundTripWithHostileNames) {
  TempDir d;
  kx::cloud::SampleOptions o;
  o.points = 500;
  kx::Assembly a;
  for (const char* n : {"../../evil", "A", "a", "con", "x/y", "plain"}) {
    kx::Part p = kxt::cube(n);
    a.parts.push_back(p);
  }
  const auto c = kx::cloud::sample(a, o);
  const auto files = kx::cloud::write_cloud_assembly(c, d.file("out"), true);
  ASSERT_EQ(files.size(), 6u);
  std::set<std::string> names;
  for (const auto& f : fs::directory_iterator(d.file("out"))) names.insert(f.path().filename().string());
  EXPECT_EQ(names, (std::set<std::string>{"_._.._evil.pcd", "A.pcd", "a_2.pcd", "_con.pcd", "x_y.pcd", "plain.pcd"}));
  for (const auto& f : files) EXPECT_EQ(fs::path(f).parent_path(), fs::path(d.file("out")));
  EXPECT_EQ(std::distance(fs::directory_iterator(d.path()), fs::directory_iterator()), 1);  // only out/
  const auto r = kx::cloud::read_cloud_assembly(d.file("out"));
  ASSERT_EQ(r.parts.size(), 6u);
  EXPECT_EQ(r.parts[0].name, "A");  // sorted by file name
  for (const auto& p : r.parts) {
    EXPECT_EQ(p.P.rows(), 500);
    EXPECT_TRUE(p.normals_from_file);
  }
}

TEST(CloudPcd, WriteFailureLeavesNothing) {
  TempDir d;
  kxt::write_text(d.file("file"), "x");
  kx::cloud::CloudPart p;
  p.name = "p";
  p.P = kx::Vertices::Zero(10, 3);
  EXPECT_THROW(kx::cloud::write_pcd(d.file("file") + "/p.pcd", p, false), kx::InputError);
  EXPECT_THROW(kx::cloud::write_pcd(d.file("n.pcd"), p, true), kx::UsageError);  // no normals to write
  EXPECT_THROW(kx::cloud::write_cloud_assembly({"", "mm", {p}, {}}, d.file("file"), false), kx::InputError);
  EXPECT_EQ(std::distance(fs::directory_iterator(d.path()), fs::directory_iterator()), 1);
}

TEST(CloudPcd, ReadsAsciiCompressedAndPly) {
  // Written by hand (tests/corpus): ascii with normals, binary_compressed, ascii PLY with nx ny nz and an
  // empty face element, and a folder of a PCD with an rgb field and a binary PLY of doubles.
  const auto a = kx::cloud::read_cloud_assembly(kCorpus + "/pcd_ascii_normals.pcd");
  ASSERT_EQ(a.parts.size(), 1u);
  EXPECT_EQ(a.parts[0].P.rows(), 200);
  EXPECT_TRUE(a.parts[0].normals_from_file);
  const auto b = kx::cloud::read_cloud_assembly(kCorpus + "/pcd_binary_compressed.pcd");
  EXPECT_LT((b.parts[0].P - a.parts[0].P).cwiseAbs().maxCoeff(), 1e-5);  // the same points (ascii has 9 digits)
  EXPECT_FALSE(b.parts[0].normals_from_file);
  // The sphere's estimated normals point out like the file's.
  for (Eigen::Index i = 0; i < 200; ++i) EXPECT_GT(b.parts[0].N.row(i).dot(a.parts[0].N.row(i)), 0.9) << i;
  const auto c = kx::cloud::read_cloud_assembly(kCorpus + "/ply_cloud_ascii.ply");
  EXPECT_TRUE(c.parts[0].normals_from_file);
  EXPECT_LT((c.parts[0].N - a.parts[0].N).cwiseAbs().maxCoeff(), 1e-6);
  const auto f = kx::cloud::read_cloud_assembly(kCorpus + "/cloud_folder");
  ASSERT_EQ(f.parts.size(), 2u);
  EXPECT_EQ(f.parts[0].name, "left");
  EXPECT_EQ(f.parts[1].name, "right");
  EXPECT_NEAR((f.parts[1].P.row(0) - f.parts[0].P.row(0)).norm(), 30.0, 1e-5);
}

TEST(CloudPcd, ReadsWhatPclWrites) {
  // Written by PCL 1.13 (tests/corpus): a PCLPointCloud2 of PointXYZRGBNormal as binary (padding with a
  // negative COUNT where the fields are out of offset order, and the file a page longer than its data)
  // and as binary_compressed (also padded to a page), and a PointNormal as binary PLY with PCL's camera
  // element. The same 50 points and normals in each.
  const auto a = kx::cloud::read_cloud_assembly(kCorpus + "/pcd_pcl_padded_binary.pcd");
  const auto b = kx::cloud::read_cloud_assembly(kCorpus + "/pcd_pcl_padded_compressed.pcd");
  const auto c = kx::cloud::read_cloud_assembly(kCorpus + "/ply_cloud_pcl_camera.ply");
  for (const auto* x : {&a, &b, &c}) {
    ASSERT_EQ(x->parts.size(), 1u);
    ASSERT_EQ(x->parts[0].P.rows(), 50);
    EXPECT_TRUE(x->parts[0].normals_from_file);
    EXPECT_TRUE(x->warnings.empty());
  }
  EXPECT_TRUE(a.parts[0].P == b.parts[0].P);
  EXPECT_TRUE(a.parts[0].P == c.parts[0].P);
  EXPECT_TRUE(a.parts[0].N == c.parts[0].N);
  // On the sphere of radius 10 they were made on, normals along the positions.
  for (Eigen::Index i = 0; i < 50; ++i) {
    EXPECT_NEAR(a.parts[0].P.row(i).norm(), 10.0, 1e-5);
    EXPECT_NEAR(a.parts[0].N.row(i).dot(a.parts[0].P.row(i) / 10.0), 1.0, 1e-6);
  }
}

TEST(CloudPcd, UnusableNormalsInTheFileAreEstimatedWithAWarning) {
  const auto a = kx::cloud::read_cloud_assembly(kCorpus + "/pcd_nan_normals.pcd");
  EXPECT_FALSE(a.parts[0].normals_from_file);
  ASSERT_EQ(a.warnings.size(), 1u);
  EXPECT_NE(a.warnings[0].find("2 of 200 normals in the file are not usable"), std::string::npos) << a.warnings[0];
  EXPECT_TRUE(a.parts[0].N.allFinite());
}

TEST(CloudInput, TellsCloudsFromMeshes) {
  TempDir d;
  kxt::write_text(d.file("m.stl"), kxt::ascii_stl(kxt::cube("m")));
  fs::create_directories(d.path() / "meshes");
  fs::copy_file(d.file("m.stl"), d.path() / "meshes" / "m.stl");
  EXPECT_FALSE(kx::cloud::is_cloud_input(d.file("m.stl")));
  EXPECT_FALSE(kx::cloud::is_cloud_input(d.file("meshes")));
  EXPECT_TRUE(kx::cloud::is_cloud_input(d.file("missing.pcd")));  // by its name: reading it says what is wrong
  EXPECT_TRUE(kx::cloud::is_cloud_input(kCorpus + "/cloud_folder"));
  EXPECT_TRUE(kx::cloud::is_cloud_input(kCorpus + "/ply_cloud_ascii.ply"));
  EXPECT_FALSE(kx::cloud::is_cloud_input(kCorpus + "/ply_face_short.ply"));  // a mesh
  EXPECT_FALSE(kx::cloud::is_cloud_input(kCorpus + "/apart"));
  EXPECT_TRUE(kx::cloud::is_cloud_input(kCorpus + "/cloud_mixed_with_mesh"));
  // A pipe named like a PLY is neither opened nor waited on.
  ASSERT_EQ(::mkfifo(d.file("pipe.ply").c_str(), 0600), 0);
  EXPECT_FALSE(kx::cloud::is_cloud_input(d.file("pipe.ply")));
  EXPECT_FALSE(kx::cloud::is_cloud_input(d.path().string()));
}

// ---- bad input ----

TEST(CloudBadInput, EachProblemNamesTheFile) {
  TempDir d;
  const std::string head = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";
  std::string pts;
  for (int i = 0; i < 20; ++i) pts += std::to_string(i) + " " + std::to_string(i * i % 7) + " " + std::to_string(i % 3) + "\n";
  std::string bin(20 * 12, '\0');
  for (int i = 0; i < 60; ++i) {
    const float v = static_cast<float>(i % 11);
    std::memcpy(bin.data() + 4 * i, &v, 4);
  }

  expect_input_error(d.file("missing.pcd"), {"no such file"});
  kxt::write_text(d.file("empty.pcd"), "");
  expect_input_error(d.file("empty.pcd"), {": empty file"});
  kxt::write_text(d.file("garbage.pcd"), "Lorem ipsum\ndolor\n");
  expect_input_error(d.file("garbage.pcd"), {"not a PCD file (its header starts with 'Lorem')"});
  kxt::write_text(d.file("trunc.pcd"), head + "WIDTH 20\nHEIGHT 1\nPOINTS 20\nDATA binary\n" + bin.substr(0, 100));
  expect_input_error(d.file("trunc.pcd"), {"declares 20 points (240 bytes of binary data) but the file has 100 bytes after the header (truncated)"});
  kxt::write_text(d.file("long.pcd"), head + "WIDTH 20\nHEIGHT 1\nPOINTS 20\nDATA binary\n" + bin + "xyz");
  expect_input_error(d.file("long.pcd"), {"has 243 bytes after the header, not all of them zero padding (point count does not match the size)"});
  // Zeros after the data are padding (PCL's writer leaves the file a page long): read.
  kxt::write_text(d.file("padded.pcd"), head + "WIDTH 20\nHEIGHT 1\nPOINTS 20\nDATA binary\n" + bin + std::string(4000, '\0'));
  EXPECT_EQ(kx::cloud::read_cloud_assembly(d.file("padded.pcd")).parts[0].P.rows(), 20);
  kxt::write_text(d.file("mismatch.pcd"), head + "WIDTH 10\nHEIGHT 1\nPOINTS 20\nDATA ascii\n" + pts);
  expect_input_error(d.file("mismatch.pcd"), {"mismatch.pcd:8: POINTS 20, but WIDTH x HEIGHT = 10 x 1 = 10 (count mismatch)"});
  kxt::write_text(d.file("more.pcd"), head + "POINTS 19\nDATA ascii\n" + pts);
  expect_input_error(d.file("more.pcd"), {"more.pcd:27: more points than the header's POINTS 19 (count mismatch)"});
  std::string nan_pts = pts;
  nan_pts.replace(nan_pts.find("5 4 2"), 5, "5 nan 2");
  kxt::write_text(d.file("nan.pcd"), head + "POINTS 20\nDATA ascii\n" + nan_pts);
  expect_input_error(d.file("nan.pcd"), {"nan.pcd:13: point 5 has a non-finite coordinate (nan)"});
  std::string nan_bin = bin;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(nan_bin.data() + 12 * 9 + 8, &nan, 4);
  kxt::write_text(d.file("nanb.pcd"), head + "POINTS 20\nDATA binary\n" + nan_bin);
  expect_input_error(d.file("nanb.pcd"), {"point 9 has a non-finite coordinate (nan)"});
  kxt::write_text(d.file("few.pcd"), head + "POINTS 3\nDATA ascii\n0 0 0\n1 0 0\n0 1 0\n");
  expect_input_error(d.file("few.pcd"), {"only 3 points (a cloud part needs at least 10)"});
  // A pipe is refused, not waited on.
  ASSERT_EQ(::mkfifo(d.file("pipe.pcd").c_str(), 0600), 0);
  expect_input_error(d.file("pipe.pcd"), {"not a regular file"});
  fs::create_directories(d.path() / "asm");
  fs::copy_file(d.file("few.pcd"), d.path() / "asm" / "few.pcd");
  fs::rename(d.file("pipe.pcd"), d.path() / "asm" / "pipe.pcd");
  expect_input_error((d.path() / "asm" / "pipe.pcd").string(), {"not a regular file"});
  try {
    kx::cloud::read_cloud_assembly((d.path() / "asm").string());
    FAIL();
  } catch (const kx::InputError& e) {
    // Both fail; the first in sorted order is reported.
    EXPECT_NE(std::string(e.what()).find("asm/few.pcd: only 3 points"), std::string::npos) << e.what();
  }
  fs::create_directories(d.path() / "none");
  kxt::write_text(d.file("none/readme.txt"), "nothing");
  expect_input_error(d.file("none"), {"folder holds no point clouds"});
}

TEST(CloudBadInput, CorpusEntriesGiveTheirMessages) {
  // The same entries run through `kinex info` in tests/cli/corpus_test.cpp; here the library call itself.
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"pcd_empty.pcd", ": empty file"},
      {"pcd_truncated_binary.pcd", "declares 20 points (240 bytes of binary data) but the file has 144 bytes after the header (truncated)"},
      {"pcd_huge_points.pcd", "declares 2000000000 points (24000000000 bytes of binary data) but the file has 240 bytes"},
      {"pcd_compressed_huge.pcd", "more than 248 LZF-compressed bytes can expand to (corrupt)"},
      {"pcd_compressed_corrupt.pcd", "binary_compressed data is corrupt"},
      {"ply_cloud_nan.ply", "point 6 has a non-finite coordinate (nan)"},
      {"cloud_mixed_with_mesh", "mixes mesh files"},
  };
  for (const auto& [name, problem] : cases) expect_input_error(kCorpus + "/" + name, {problem});
}

// ---- sampling ----

TEST(CloudSample, AreaUniformOverTheFaces) {
  // A unit cube: 60000 points, 10000 expected per face; binomial sigma sqrt(60000 (1/6)(5/6)) = 91, so
  // +-500 is 5.5 sigma.
  kx::cloud::SampleOptions o;
  o.points = 60000;
  const auto c = kx::cloud::sample(one_part(kxt::cube("c")), o);
  std::map<std::pair<int, int>, int> per_face;  // (axis, sign) -> count
  for (Eigen::Index i = 0; i < c.parts[0].P.rows(); ++i) {
    const Eigen::RowVector3d n = c.parts[0].N.row(i);
    Eigen::Index ax = 0;
    n.cwiseAbs().maxCoeff(&ax);
    ++per_face[{static_cast<int>(ax), n(ax) > 0 ? 1 : -1}];
    // On the surface: the face's coordinate is 0 or 1, the others within [0, 1].
    const double on = c.parts[0].P(i, ax);
    EXPECT_NEAR(on, n(ax) > 0 ? 1.0 : 0.0, 1e-15);
  }
  ASSERT_EQ(per_face.size(), 6u);
  for (const auto& [face, count] : per_face) EXPECT_NEAR(count, 10000, 500) << "axis " << face.first << " sign " << face.second;
  // Within a face: each quarter of the face x = 1 gets a quarter (2500, sigma 43; +-250 is 5.8 sigma).
  int quarter[4] = {0, 0, 0, 0};
  for (Eigen::Index i = 0; i < c.parts[0].P.rows(); ++i)
    if (c.parts[0].N(i, 0) > 0.5) ++quarter[(c.parts[0].P(i, 1) > 0.5) + 2 * (c.parts[0].P(i, 2) > 0.5)];
  for (int q : quarter) EXPECT_NEAR(q, 2500, 250);
}

TEST(CloudSample, LargeFacesGetTwiceTheSmall) {
  // A 2 x 1 x 1 box: the four 2 x 1 faces hold 1/5 of the area each, the two 1 x 1 faces 1/10.
  // 100000 points: 20000 (sigma 126) and 10000 (sigma 95); +-600 is over 4.7 sigma.
  kx::cloud::SampleOptions o;
  o.points = 100000;
  const auto c = kx::cloud::sample(one_part(box(2, 1, 1)), o);
  int large = 0, small = 0;
  std::map<int, int> by_axis;
  for (Eigen::Index i = 0; i < c.parts[0].P.rows(); ++i) {
    Eigen::Index ax = 0;
    c.parts[0].N.row(i).cwiseAbs().maxCoeff(&ax);
    ++by_axis[static_cast<int>(ax)];
    (ax == 0 ? small : large)++;
  }
  EXPECT_NEAR(by_axis[0], 20000, 600);  // the two small faces together
  EXPECT_NEAR(by_axis[1], 40000, 800);
  EXPECT_NEAR(by_axis[2], 40000, 800);
  EXPECT_NEAR(static_cast<double>(large) / 4 / (static_cast<double>(small) / 2), 2.0, 0.1);
}

TEST(CloudSample, ReproducibleBySeed) {
  kx::cloud::SampleOptions o;
  o.points = 1000;
  o.noise = 0.01;
  kx::Assembly a = one_part(kxt::cube("a"));
  a.parts.push_back(kxt::cube("b", 2.0, {5, 0, 0}));
  const auto c1 = kx::cloud::sample(a, o), c2 = kx::cloud::sample(a, o);
  ASSERT_EQ(c1.parts.size(), 2u);
  EXPECT_TRUE(c1.parts[0].P == c2.parts[0].P);
  EXPECT_TRUE(c1.parts[1].P == c2.parts[1].P);
  EXPECT_TRUE(c1.parts[1].N == c2.parts[1].N);
  o.seed = 2;
  const auto c3 = kx::cloud::sample(a, o);
  EXPECT_FALSE(c1.parts[0].P == c3.parts[0].P);
  // Parts draw from streams of their own: the second part's points are not the first's, scaled.
  EXPECT_GT(((c1.parts[1].P.rowwise() - Eigen::RowVector3d(5, 0, 0)) / 2 - c1.parts[0].P).cwiseAbs().maxCoeff(), 0.1);
  // The same numbers everywhere: the first point of seed 1 without noise is pinned (mt19937_64, the
  // uniform mapping and sqrt are exact in IEEE arithmetic; the tolerance allows a fused multiply-add).
  o.seed = 1;
  o.noise = 0;
  const auto c4 = kx::cloud::sample(one_part(kxt::cube("a")), o);
  EXPECT_NEAR(c4.parts[0].P(0, 0), 1.0, 1e-15);
  EXPECT_NEAR(c4.parts[0].P(0, 1), 0.204186694838669, 1e-15);
  EXPECT_NEAR(c4.parts[0].P(0, 2), 0.35903904042664853, 1e-15);
}

TEST(CloudSample, NoiseSigmaMeasuredBack) {
  // Each clean sample lies on its face's plane, so a point's offset from that plane is exactly the
  // normal component of its noise: N(0, sigma^2). Over n = 120000 points the rms estimates sigma with a
  // relative standard error of 1/sqrt(2n) = 0.2 %, so 2 % is 10 standard errors; per axis (40000
  // points each) 0.35 %, so 3 % is over 8. The mean is within 5 sigma/sqrt(n).
  const double sigma = 0.01;
  kx::cloud::SampleOptions o;
  o.points = 120000;
  o.noise = sigma;
  o.seed = 7;
  const auto c = kx::cloud::sample(one_part(kxt::cube("c")), o);
  double sum = 0, sum2 = 0;
  double axis2[3] = {0, 0, 0};
  int axis_n[3] = {0, 0, 0};
  const auto& p = c.parts[0];
  for (Eigen::Index i = 0; i < p.P.rows(); ++i) {
    Eigen::Index ax = 0;
    p.N.row(i).cwiseAbs().maxCoeff(&ax);
    const double plane = p.N(i, ax) > 0 ? 1.0 : 0.0;
    const double off = p.P(i, ax) - plane;
    sum += off;
    sum2 += off * off;
    axis2[ax] += off * off;
    ++axis_n[ax];
  }
  const double n = static_cast<double>(p.P.rows());
  EXPECT_NEAR(std::sqrt(sum2 / n), sigma, 0.02 * sigma);
  EXPECT_NEAR(sum / n, 0, 5 * sigma / std::sqrt(n));
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(std::sqrt(axis2[k] / axis_n[k]), sigma, 0.03 * sigma) << "axis " << k;
}

// True when x lies on the surface of the axis-aligned box [lo, lo + size]^3.
bool on_box(const Eigen::RowVector3d& x, const Eigen::RowVector3d& lo, double size) {
  bool face = false;
  for (int k = 0; k < 3; ++k) {
    const double u = x[k] - lo[k];
    if (u < -1e-12 || u > size + 1e-12) return false;
    face = face || std::abs(u) <= 1e-12 || std::abs(u - size) <= 1e-12;
  }
  return face;
}

TEST(CloudSample, ScannerViewsSeeOnlyUnoccludedSurface) {
  // Cube b stands on cube a: a's top face and b's bottom face touch, so no scanner sees them.
  kx::Assembly a = one_part(kxt::cube("a"));
  a.parts.push_back(kxt::cube("b", 1.0, {0, 0, 1}));
  kx::cloud::SampleOptions o;
  o.points = 4000;
  o.views = 12;
  o.seed = 3;
  const auto c = kx::cloud::sample(a, o);
  ASSERT_EQ(c.parts.size(), 2u);
  for (int pi = 0; pi < 2; ++pi) {
    const auto& p = c.parts[static_cast<std::size_t>(pi)];
    ASSERT_EQ(p.P.rows(), o.points) << "every point of a free face is seen by some view";
    int hidden = 0, top = 0;
    for (Eigen::Index i = 0; i < p.P.rows(); ++i) {
      EXPECT_TRUE(on_box(p.P.row(i), {0, 0, static_cast<double>(pi)}, 1.0));
      const bool shared_face = pi == 0 ? p.N(i, 2) > 0.5 : p.N(i, 2) < -0.5;
      hidden += shared_face;
      top += pi == 1 && p.N(i, 2) > 0.5;
    }
    EXPECT_EQ(hidden, 0) << "part " << p.name;
    if (pi == 1) {
      EXPECT_GT(top, 0);
    }
  }
  // One view sees at most three faces of a lone cube, and from then on only points on them.
  o.views = 1;
  const auto one = kx::cloud::sample(one_part(kxt::cube("c")), o);
  std::set<int> faces;
  for (Eigen::Index i = 0; i < one.parts[0].P.rows(); ++i) {
    Eigen::Index ax = 0;
    one.parts[0].N.row(i).cwiseAbs().maxCoeff(&ax);
    faces.insert(static_cast<int>(2 * ax + (one.parts[0].N(i, ax) > 0)));
  }
  EXPECT_GE(faces.size(), 1u);
  EXPECT_LE(faces.size(), 3u);
  // Reproducible by seed.
  o.views = 12;
  EXPECT_TRUE(kx::cloud::sample(a, o).parts[1].P == c.parts[1].P);
}

TEST(CloudSample, ScannerViewsLeaveOutHiddenParts) {
  // A small cube wholly inside a larger one is never seen: it is left out, with a warning naming it.
  kx::Assembly a = one_part(kxt::cube("outer", 3.0));
  a.parts.push_back(kxt::cube("inner", 1.0, {1, 1, 1}));
  kx::cloud::SampleOptions o;
  o.points = 500;
  o.views = 4;
  const auto c = kx::cloud::sample(a, o);
  ASSERT_EQ(c.parts.size(), 1u);
  EXPECT_EQ(c.parts[0].name, "outer");
  ASSERT_FALSE(c.warnings.empty());
  EXPECT_NE(c.warnings.back().find("inner"), std::string::npos) << c.warnings.back();
  EXPECT_NE(c.warnings.back().find("left out"), std::string::npos) << c.warnings.back();
}

TEST(CloudSample, OutliersAreTheAskedFractionAndLeaveTheRestAlone) {
  kx::cloud::SampleOptions o;
  o.points = 20000;
  o.seed = 5;
  const auto clean = kx::cloud::sample(one_part(kxt::cube("c")), o);
  o.outliers = 0.05;
  const auto dirty = kx::cloud::sample(one_part(kxt::cube("c")), o);
  const auto& pc = clean.parts[0];
  const auto& pd = dirty.parts[0];
  ASSERT_EQ(pd.P.rows(), o.points);
  int off = 0, moved = 0;
  double farthest = 0;
  for (Eigen::Index i = 0; i < pd.P.rows(); ++i) {
    if (pd.P.row(i) != pc.P.row(i)) {
      ++moved;
      farthest = std::max(farthest, (pd.P.row(i) - pc.P.row(i)).norm());
    }
    off += !on_box(pd.P.row(i), {0, 0, 0}, 1.0);
  }
  // Exactly round(0.05 n) points moved (a displacement that lands back on the surface has probability 0),
  // each within 1 % of the cube's diagonal.
  EXPECT_EQ(moved, 1000);
  EXPECT_EQ(off, 1000);
  EXPECT_LE(farthest, 0.01 * std::sqrt(3.0) + 1e-12);
  EXPECT_GT(farthest, 0.5 * 0.01 * std::sqrt(3.0));
}

TEST(CloudSample, RefusesBadOptionsAndEmptyParts) {
  kx::cloud::SampleOptions o;
  const auto a = one_part(kxt::cube("c"));
  o.points = 0;
  {
    kx::cloud::SampleOptions bad;
    bad.views = -1;
    EXPECT_THROW(kx::cloud::sample(a, bad), kx::UsageError);
    bad.views = 0;
    bad.outliers = 1.5;
    EXPECT_THROW(kx::cloud::sample(a, bad), kx::UsageError);
  }
  EXPECT_THROW(kx::cloud::sample(a, o), kx::UsageError);
  o.points = 10;
  o.noise = -1;
  EXPECT_THROW(kx::cloud::sample(a, o), kx::UsageError);
  o.noise = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(kx::cloud::sample(a, o), kx::UsageError);
  o.noise = 0;
  kx::Part flat = kxt::cube("flat");
  flat.V.col(1).setZero();  // every triangle degenerate: all vertices on the x axis
  flat.V.col(2).setZero();
  EXPECT_THROW(kx::cloud::sample(one_part(flat), o), kx::InputError);
  kx::Part broken = kxt::cube("broken");
  broken.F(3, 1) = 99;
  EXPECT_THROW(kx::cloud::sample(one_part(broken), o), kx::InputError);
}

// ---- estimated normals ----

TEST(CloudNormals, CubeAgreesWithTheTruth) {
  // 50000 points on a cube of side 10 in a general pose. Away from the edges (twice the 16-neighbour
  // radius) the local plane is the face itself, so only float rounding separates the normals; 3 degrees
  // leaves room for that and more.
  const double side = 10;
  const long n = 50000;
  kx::cloud::SampleOptions o;
  o.points = n;
  auto c = kx::cloud::sample(one_part(kxt::cube("c", side)), o).parts[0];
  const double margin = 2 * knn_radius(6 * side * side, n);
  std::vector<char> away(static_cast<std::size_t>(n), 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Index ax = 0;
    c.N.row(i).cwiseAbs().maxCoeff(&ax);
    double edge = side;
    for (int k = 0; k < 3; ++k)
      if (k != ax) edge = std::min({edge, c.P(i, k), side - c.P(i, k)});
    away[static_cast<std::size_t>(i)] = edge > margin;
  }
  transform(c, some_pose());
  const Agreement a = estimate_and_compare(c, away);
  EXPECT_GE(a.same_side, 0.99);
  EXPECT_GT(a.interior, static_cast<std::size_t>(n) * 8 / 10);
  EXPECT_LT(a.worst_deg, 3.0);
  RecordProperty("same_side", std::to_string(a.same_side));
}

TEST(CloudNormals, NoisyCubeStillAgrees) {
  // Noise of a fifth of the point spacing (spacing about sqrt(600 / 50000) = 0.11): the sign is as safe.
  // The fitted plane tilts by about noise / neighbourhood radius (0.022 / 0.25: 5 degrees) at one sigma,
  // so 99 % within 15 degrees (10.6 measured).
  const double side = 10;
  const long n = 50000;
  kx::cloud::SampleOptions o;
  o.points = n;
  o.noise = 0.022;
  auto c = kx::cloud::sample(one_part(kxt::cube("c", side)), o).parts[0];
  const double margin = 2 * knn_radius(6 * side * side, n);
  std::vector<char> away(static_cast<std::size_t>(n), 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Index ax = 0;
    c.N.row(i).cwiseAbs().maxCoeff(&ax);
    double edge = side;
    for (int k = 0; k < 3; ++k)
      if (k != ax) edge = std::min({edge, c.P(i, k), side - c.P(i, k)});
    away[static_cast<std::size_t>(i)] = edge > margin;
  }
  transform(c, some_pose());
  const Agreement a = estimate_and_compare(c, away);
  EXPECT_GE(a.same_side, 0.99);
  EXPECT_LT(a.p99_deg, 15.0);
}

TEST(CloudNormals, ThinPlateFacesPointAwayFromEachOther) {
  // A plate 40 x 40 x 0.6 at 50000 points: the 16 nearest neighbours reach about 0.6, so near the rim and
  // beyond the neighbour graph joins the two faces. Their normals are opposite, parallel as lines: a
  // spanning tree that weighs only the normals' angle steps across the plate as readily as round its rim,
  // and a step across turns one whole face into the plate (half the points wrong, measured at thickness
  // 0.45, 0.6 and 0.8). A step across leaves both points' tangent planes; weighed by that, the tree goes
  // round the rim (over 99 % right at 0.6 to 1.2; at 0.45, 93 %).
  const long n = 50000;
  kx::cloud::SampleOptions o;
  o.points = n;
  auto c = kx::cloud::sample(one_part(box(40, 40, 0.6)), o).parts[0];
  std::vector<char> away(static_cast<std::size_t>(n), 0);
  for (Eigen::Index i = 0; i < n; ++i)
    away[static_cast<std::size_t>(i)] = std::abs(c.N(i, 2)) > 0.9 && std::min({c.P(i, 0), 40 - c.P(i, 0), c.P(i, 1), 40 - c.P(i, 1)}) > 1;
  transform(c, some_pose());
  const Agreement a = estimate_and_compare(c, away);
  EXPECT_GE(a.same_side, 0.99);
  RecordProperty("same_side", std::to_string(a.same_side));
}

TEST(CloudNormals, TubeWallsPointOutAndTheBoreTowardTheAxis) {
  // Outer radius 10, bore 5, length 30, 128 facets around: a facet's normal is up to 180/128 = 1.4
  // degrees from the smooth surface's, which the estimate follows. The estimate is the surface normal at
  // the centroid of the 16 neighbours, which random sampling puts up to about a neighbourhood radius
  // (0.53 here) from the point: 0.53 / 5 rad = 6 degrees on the bore at worst. So away from the edges
  // 99 % within 3 degrees (2.2 measured) and all within 8 (4.9 measured).
  const double ro = 10, ri = 5, len = 30;
  const long n = 60000;
  const int segs = 128;
  kx::cloud::SampleOptions o;
  o.points = n;
  auto c = kx::cloud::sample(one_part(tube(ro, ri, len, segs)), o).parts[0];
  const double area = 2 * std::numbers::pi * (ro + ri) * len + 2 * std::numbers::pi * (ro * ro - ri * ri);
  const double margin = 2 * knn_radius(area, n);
  std::vector<char> away(static_cast<std::size_t>(n), 0), bore(static_cast<std::size_t>(n), 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double r = std::hypot(c.P(i, 0), c.P(i, 1)), z = c.P(i, 2);
    const bool cap = std::abs(c.N(i, 2)) > 0.9;
    away[static_cast<std::size_t>(i)] = cap ? std::min(r - ri, ro - r) > margin : std::min(z, len - z) > margin;
    bore[static_cast<std::size_t>(i)] = !cap && r < 0.5 * (ri + ro);
  }
  // The truth as the test states it, before any estimate: outer wall out, bore toward the axis.
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d radial(c.P(i, 0), c.P(i, 1), 0);
    if (std::abs(c.N(i, 2)) < 0.9) {
      EXPECT_EQ(c.N.row(i).dot(radial) < 0, bore[static_cast<std::size_t>(i)] != 0);
    }
  }
  const Eigen::Isometry3d T = some_pose();
  transform(c, T);
  kx::cloud::CloudPart est = c;
  est.N.setZero();
  kx::cloud::estimate_normals(est);
  const Agreement a = estimate_and_compare(c, away);
  EXPECT_GE(a.same_side, 0.99);
  EXPECT_LT(a.p99_deg, 3.0);
  EXPECT_LT(a.worst_deg, 8.0);
  // Explicitly: on the bore the estimated normals point toward the axis, on the outer wall away from it.
  const Eigen::Vector3d axis = T.linear() * Eigen::Vector3d::UnitZ(), origin = T.translation();
  std::size_t bore_in = 0, bore_n = 0, wall_out = 0, wall_n = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (std::abs(c.N.row(i).dot(axis.transpose())) > 0.9) continue;  // caps
    Eigen::Vector3d radial = Eigen::Vector3d(c.P.row(i).transpose()) - origin;
    radial -= radial.dot(axis) * axis;
    const bool inward = est.N.row(i).dot(radial.transpose()) < 0;
    if (bore[static_cast<std::size_t>(i)]) ++bore_n, bore_in += inward;
    else ++wall_n, wall_out += !inward;
  }
  EXPECT_GE(static_cast<double>(bore_in) / static_cast<double>(bore_n), 0.99);
  EXPECT_GE(static_cast<double>(wall_out) / static_cast<double>(wall_n), 0.99);
}

// Boxes [lo, lo + size] merged into one part (each closed and outward), as a link's bodies are.
kx::Part boxes(const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& lo_size) {
  kx::Part all;
  all.name = "link";
  for (const auto& [lo, size] : lo_size) {
    kx::Part b = box(size.x(), size.y(), size.z());
    const Eigen::Index base = all.V.rows();
    all.V.conservativeResize(base + b.V.rows(), 3);
    for (Eigen::Index i = 0; i < b.V.rows(); ++i) all.V.row(base + i) = b.V.row(i) + lo.transpose();
    const Eigen::Index f0 = all.F.rows();
    all.F.conservativeResize(f0 + b.F.rows(), 3);
    for (Eigen::Index i = 0; i < b.F.rows(); ++i) all.F.row(f0 + i) = b.F.row(i).array() + static_cast<int>(base);
  }
  return all;
}

TEST(CloudNormals, BodiesOfOneLinkFaceTheOutside) {
  // A link of several bodies, as CAD exports them: a yoke (a base plate and two arms), a servo case held
  // between the arms (its sides on the arms' inner faces), a horn block on top of the case. Sampled as one
  // part (40000 points, noise 0.02) in a random pose. Where bodies touch, the faces are hidden and the
  // orientation propagates over the other body's coincident face; every point that the outside sees (not
  // on another body's face) must point out: 99.2 % do (before the outside votes, 63 %; the rest lie on edges).
  using V = Eigen::Vector3d;
  const std::vector<std::pair<V, V>> bodies{{V(0, 0, 0), V(40, 20, 3)},     // base plate
                                            {V(0, 0, 3), V(3, 20, 25)},     // arm
                                            {V(37, 0, 3), V(3, 20, 25)},    // arm
                                            {V(3, 2, 6), V(34, 16, 18)},    // servo case between the arms
                                            {V(15, 6, 24), V(10, 8, 4)}};   // horn block on the case
  kx::cloud::SampleOptions o;
  o.points = 40000;
  o.noise = 0.02;
  auto c = kx::cloud::sample(one_part(boxes(bodies)), o).parts.at(0);
  // Seen from outside: not within 0.05 of another body's closed box.
  std::vector<char> seen(static_cast<std::size_t>(c.P.rows()), 1);
  for (Eigen::Index i = 0; i < c.P.rows(); ++i) {
    int inside = 0;
    for (const auto& [lo, size] : bodies) {
      const V p = c.P.row(i).transpose();
      inside += ((p - lo).array() >= -0.05).all() && ((p - lo - size).array() <= 0.05).all();
    }
    seen[static_cast<std::size_t>(i)] = inside <= 1;
  }
  transform(c, some_pose());
  kx::cloud::CloudPart est = c;
  est.N.setZero();
  kx::cloud::estimate_normals(est);
  std::size_t out = 0, n = 0;
  for (Eigen::Index i = 0; i < c.P.rows(); ++i)
    if (seen[static_cast<std::size_t>(i)]) ++n, out += est.N.row(i).dot(c.N.row(i)) > 0;
  const double share = static_cast<double>(out) / static_cast<double>(n);
  std::printf("[ normals  ] link of 5 bodies: %.4f of %zu seen points point out\n", share, n);
  EXPECT_GE(share, 0.99);
}

TEST(CloudNormals, GeneratedMechanisms) {
  // Every generated mechanism's parts sampled (20000 points each) and their normals estimated: at least
  // 99 % of each part's points on the true side.
  for (const std::string kind : {"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance"}) {
    kx::synth::Options so;
    so.seed = 3;
    const kx::synth::Scene s = kx::synth::make(kind, so);
    kx::cloud::SampleOptions o;
    o.points = 20000;
    const auto c = kx::cloud::sample(s.assembly, o);
    for (const auto& part : c.parts) {
      const Agreement a = estimate_and_compare(part, std::vector<char>(static_cast<std::size_t>(part.P.rows()), 0));
      EXPECT_GE(a.same_side, 0.99) << kind << " / " << part.name;
      std::printf("[ normals  ] %-12s %-10s %.4f on the true side\n", kind.c_str(), part.name.c_str(), a.same_side);
    }
  }
}

TEST(CloudNormals, RefusesTooFewPointsAndTooFewNeighbours) {
  kx::cloud::CloudPart p;
  p.name = "p";
  p.P = kx::Vertices::Random(5, 3);
  EXPECT_THROW(kx::cloud::estimate_normals(p), kx::InputError);
  p.P = kx::Vertices::Random(50, 3);
  EXPECT_THROW(kx::cloud::estimate_normals(p, 2), kx::UsageError);
}

TEST(CloudSpacing, MedianNearestNeighbourDistance) {
  // A 20 x 20 grid at spacing 0.5 and a 10 x 10 grid at spacing 2: 400 points at 0.5, 100 at 2.
  kx::cloud::CloudAssembly c;
  auto grid = [](int m, double h) {
    kx::cloud::CloudPart p;
    p.P.resize(m * m, 3);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j) p.P.row(i * m + j) << i * h + 1000, j * h - 500, 42;
    return p;
  };
  c.parts.push_back(grid(20, 0.5));
  c.parts.push_back(grid(10, 2.0));
  EXPECT_NEAR(kx::cloud::point_spacing(c), 0.5, 1e-4);  // float resolution about the centroid
  c.parts.erase(c.parts.begin());
  EXPECT_NEAR(kx::cloud::point_spacing(c), 2.0, 1e-4);
  EXPECT_EQ(kx::cloud::point_spacing({}), 0.0);
}
