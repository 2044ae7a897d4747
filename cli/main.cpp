// kinex: the command-line face of the library. Parse, call, print; every capability is a library call.
#include "batch.h"
#include "explain.h"
#include "input.h"
#include "kx/cloud/cloud.h"
#include "kx/model/compare.h"
#include "kx/fit/extract.h"
#include "kx/gpu/contacts.h"
#include "kx/mesh/check.h"
#include "kx/mesh/io.h"
#include "kx/core/assembly.h"
#include "kx/model/model.h"
#include "kx/synth/synth.h"
#include "kx/export/html.h"
#include "kx/export/mjcf.h"
#include "kx/export/sdf.h"
#include "kx/export/tree.h"
#include "kx/export/urdf.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cctype>
#include <chrono>
#include <cmath>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <iostream>
#include <limits>
#include <new>
#include <system_error>

namespace {

// Exit codes, as CLI.md fixes them.
enum Exit : int { kOk = 0, kBadInput = 1, kBadUsage = 2, kCannotRun = 3, kModelsDiffer = 5 };

void print_warnings(const kx::Assembly& a) {
  for (const auto& w : a.warnings) std::cerr << "warning: " << w << "\n";
}

int cmd_info_cloud(const std::string& input, const std::string& units) {
  kx::cloud::CloudAssembly c = kx::cloud::read_cloud_assembly(input);
  c.units = units;
  for (const auto& w : c.warnings) std::cerr << "warning: " << w << "\n";
  Eigen::RowVector3d lo = Eigen::RowVector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const auto& p : c.parts) {
    lo = lo.cwiseMin(p.P.colwise().minCoeff());
    hi = hi.cwiseMax(p.P.colwise().maxCoeff());
  }
  std::printf("%s: %zu point-cloud parts, units %s, bounding-box diagonal %.6g, point spacing %.6g\n", c.source.c_str(), c.parts.size(),
              c.units.c_str(), (hi - lo).norm(), kx::cloud::point_spacing(c));
  std::printf("%-32s %10s %s\n", "part", "points", "normals");
  for (const auto& p : c.parts)
    std::printf("%-32s %10ld %s\n", p.name.c_str(), static_cast<long>(p.P.rows()), p.normals_from_file ? "file" : "estimated");
  return kOk;
}

// B-rep faces by surface type (" 6 plane 3 cylinder"), over a set of parts; empty for meshes.
std::string face_kinds(const std::vector<const kx::Part*>& parts) {
  static const char* const kinds[] = {"plane", "cylinder", "cone", "sphere", "torus", "other"};
  std::size_t n[6] = {0, 0, 0, 0, 0, 0};
  for (const kx::Part* p : parts)
    for (const auto& f : p->brep_faces) ++n[static_cast<int>(f.kind)];
  std::string s;
  for (int k = 0; k < 6; ++k)
    if (n[k]) s.append(" ").append(std::to_string(n[k])).append(" ").append(kinds[k]);
  return s;
}

// A STEP part's B-rep faces by surface type ("  faces: 6 plane 3 cylinder"), empty for meshes.
std::string brep_summary(const kx::Part& p) {
  if (p.brep_faces.empty()) return {};
  return "  faces:" + face_kinds({&p});
}

std::string solid_line(const kx::Part& p) {
  return "solid " + p.name + ", " + std::to_string(p.brep_faces.size()) + " faces" + (p.brep_faces.empty() ? "" : ":" + face_kinds({&p}));
}

// One node of a STEP file's tree and what it holds, indented two spaces a level.
void print_step_node(const kx::StepNode& n, const kx::Assembly& a, int depth) {
  const std::string indent(2 * static_cast<std::size_t>(depth), ' ');
  const std::string name = n.name.empty() ? "(unnamed)" : n.name, product = n.product.empty() ? "(unnamed)" : n.product;
  std::string line = indent + name;
  if (depth > 0 || n.name != n.product) line += " (" + product + ")";
  if (n.assembly) {
    std::printf("%s: assembly, %zu instances\n", line.c_str(), n.children.size());
    for (const auto& c : n.children) print_step_node(c, a, depth + 1);
  } else if (n.solids.size() == 1) {
    std::printf("%s: %s\n", line.c_str(), solid_line(a.parts[n.solids[0]]).c_str());
  } else {
    std::printf("%s: %zu solids\n", line.c_str(), n.solids.size());
    for (const std::size_t s : n.solids) std::printf("%s  %s\n", indent.c_str(), solid_line(a.parts[s]).c_str());
  }
}

// `units` empty: not stated (mm, or what a STEP file says).
int cmd_info(const std::string& input, const std::string& units) {
  if (kx::cloud::is_cloud_input(input)) return cmd_info_cloud(input, units.empty() ? "mm" : units);
  kx::StepTree tree;
  const kx::Assembly a = kx::read_assembly(input, {units}, &tree);
  print_warnings(a);
  std::printf("%s: %zu parts, units %s, bounding-box diagonal %.6g\n", a.source.c_str(), a.parts.size(), a.units.c_str(),
              kx::bounds(a).diagonal());
  std::printf("%-32s %10s %10s %14s %s\n", "part", "triangles", "vertices", "volume", "mesh");
  for (std::size_t i = 0; i < a.parts.size(); ++i) {
    const auto& p = a.parts[i];
    const auto& r = a.reports[i];
    std::printf("%-32s %10ld %10ld %14.6g %s%s\n", p.name.c_str(), static_cast<long>(p.F.rows()), static_cast<long>(p.V.rows()),
                kx::signed_volume(p.V, p.F), r.closed() ? "closed" : "open", brep_summary(p).c_str());
  }
  if (!tree.roots.empty()) {  // a STEP file: its assembly tree, every solid by the part it became
    std::vector<const kx::Part*> all;
    std::size_t faces = 0;
    for (const auto& p : a.parts) all.push_back(&p), faces += p.brep_faces.size();
    std::printf("assembly tree: %zu products, %zu instances, %zu solids, %zu faces:%s\n", tree.products, tree.instances, a.parts.size(), faces,
                face_kinds(all).c_str());
    for (const auto& r : tree.roots) print_step_node(r, a, 0);
  }
  return kOk;
}

int cmd_contacts(const std::string& input, const std::string& units, double tolerance, const std::string& backend,
                 const std::string& format) {
  const auto t0 = std::chrono::steady_clock::now();
  const kx::gpu::BackendWarmup warmup(kx::gpu::parse_backend(backend));  // waited for on every way out
  const kx::Assembly a = kx::read_assembly(input, {units, tolerance});
  print_warnings(a);
  const double tol = tolerance > 0 ? tolerance : kx::gpu::default_tolerance(a);
  const auto t1 = std::chrono::steady_clock::now();
  const kx::gpu::ContactEngine engine(a, kx::gpu::parse_backend(backend));
  const auto t2 = std::chrono::steady_clock::now();
  const kx::gpu::ContactResult r = engine.contacts(tol);
  const auto t3 = std::chrono::steady_clock::now();
  auto secs_between = [](auto x, auto y) { return std::chrono::duration<double>(y - x).count(); };
  std::vector<char> touched(a.parts.size(), 0);
  for (const auto& c : r.pairs) touched[static_cast<std::size_t>(c.a)] = touched[static_cast<std::size_t>(c.b)] = 1;
  if (format == "json") {
    nlohmann::ordered_json j;
    j["tolerance"] = tol;
    j["contacts"] = nlohmann::ordered_json::array();
    for (const auto& c : r.pairs)
      j["contacts"].push_back({{"parts", {a.parts[static_cast<std::size_t>(c.a)].name, a.parts[static_cast<std::size_t>(c.b)].name}},
                               {"triangles", {c.tris_a.size(), c.tris_b.size()}},
                               {"area", c.area}});
    j["isolated"] = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < a.parts.size(); ++i)
      if (!touched[i]) j["isolated"].push_back(a.parts[i].name);
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%zu parts, tolerance %.6g %s, %zu touching pairs\n", a.parts.size(), tol, a.units.c_str(), r.pairs.size());
    std::printf("%-28s %-28s %10s %10s %12s\n", "part a", "part b", "tris a", "tris b", "area");
    for (const auto& c : r.pairs)
      std::printf("%-28s %-28s %10zu %10zu %12.6g\n", a.parts[static_cast<std::size_t>(c.a)].name.c_str(),
                  a.parts[static_cast<std::size_t>(c.b)].name.c_str(), c.tris_a.size(), c.tris_b.size(), c.area);
    for (std::size_t i = 0; i < a.parts.size(); ++i)
      if (!touched[i]) std::printf("isolated: %s touches nothing at tolerance %.6g\n", a.parts[i].name.c_str(), tol);
  }
  std::fprintf(stderr, "backend %s, %zu candidate triangle pairs, %.3f s (read %.3f, trees %.3f, contacts %.3f)\n",
               r.backend.c_str(), r.candidate_pairs, secs_between(t0, t3), secs_between(t0, t1), secs_between(t1, t2),
               secs_between(t2, t3));
  return kOk;
}

struct ExtractArgs {
  std::string input, units, out, format, backend = "auto", mesh_uri;  // units empty: not stated
  double tolerance = 0, density = 1000;
  std::vector<std::string> base;
  bool keep_fasteners = false;
};

/// The format an output file's extension names, or "" for none.
std::string format_of_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".json") return "json";
  if (ext == ".urdf") return "urdf";
  if (ext == ".xml" || ext == ".mjcf") return "mjcf";
  if (ext == ".sdf") return "sdf";
  if (ext == ".html" || ext == ".htm") return "html";
  return "";
}

int cmd_extract(const ExtractArgs& x) {
  // Output format: --format, else the -o file's extension, else the table (JSON with --format json).
  std::string format = x.format;
  if (format.empty() && !x.out.empty()) {
    format = format_of_extension(x.out);
    if (format.empty())
      throw kx::UsageError("-o " + x.out + ": say --format json, urdf, mjcf, sdf or html (the extension '" +
                           std::filesystem::path(x.out).extension().string() + "' names none of them)");
  }
  const bool simulator = format == "urdf" || format == "mjcf" || format == "sdf" || format == "html";
  if (simulator && x.out.empty()) throw kx::UsageError("--format " + format + " needs -o FILE (its meshes are written beside it)");
  kx::check_mesh_uri(x.mesh_uri);
  if (!x.mesh_uri.empty() && format != "urdf") throw kx::UsageError("--mesh-uri is for URDF output only");
  const auto t0 = std::chrono::steady_clock::now();
  const kx::gpu::Backend backend = kx::gpu::parse_backend(x.backend);
  kx::fit::ExtractOptions opt;
  opt.tolerance = x.tolerance;
  opt.base = x.base;
  opt.keep_fasteners = x.keep_fasteners;
  const kx::cli::Extracted ext = kx::cli::extract_input(x.input, {x.units, x.tolerance, backend, simulator}, opt);
  const auto t_write = std::chrono::steady_clock::now();
  const kx::fit::ExtractResult& r = ext.result;
  const kx::Assembly& a = ext.mesh();
  if (simulator) {
    kx::ExportOptions eo;
    eo.density = x.density;
    const kx::RobotTree tree = kx::build_robot_tree(r.model, a, eo);
    for (const auto& w : tree.warnings) std::cerr << "warning: " << w << "\n";
    kx::ExportResult u;
    if (format == "urdf") u = kx::write_urdf(tree, x.out, kx::UrdfOptions{x.mesh_uri});
    else if (format == "mjcf") u = kx::write_mjcf(tree, x.out);
    else if (format == "sdf") u = kx::write_sdf(tree, x.out);
    else u = kx::write_html(tree, r.model, x.out);
    for (const auto& w : u.warnings) std::cerr << "warning: " << w << "\n";
  } else if (format == "json") {
    const std::string text = kx::to_json(r.model);
    if (x.out.empty()) std::cout << text;
    else kx::write_file_atomic(x.out, text);
  } else {
    std::cout << kx::joint_table(r.model);
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::fprintf(stderr, "%zu joints, %zu links; tolerance %.6g %s; backend %s; %.3f s (%s)\n", r.model.joints.size(),
               r.model.links.size(), r.model.tolerance, r.model.units.c_str(), r.backend.c_str(), secs,
               kx::cli::phase_times(ext, std::chrono::duration<double>(std::chrono::steady_clock::now() - t_write).count()).c_str());
  return kOk;
}

kx::Model read_model(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw kx::InputError(path + ": no such file");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw kx::InputError(path + ": cannot be read");
  std::ostringstream s;
  s << f.rdbuf();
  return kx::model_from_json(s.str(), path);
}

int cmd_compare(const std::string& path_a, const std::string& path_b, double deg, double dist, const std::string& format) {
  const kx::Model a = read_model(path_a), b = read_model(path_b);
  // Axes within twice the contact tolerance are as close as the contacts can tell.
  if (dist <= 0) dist = 2 * std::max(a.tolerance, b.tolerance);
  if (dist <= 0) throw kx::UsageError("neither model states its tolerance: give --dist");
  const kx::Comparison c = kx::compare(a, b, deg, dist);
  std::cout << (format == "json" ? kx::comparison_json(c) : kx::comparison_table(c));
  return c.all_within ? kOk : kModelsDiffer;
}

int cmd_sample(const std::string& input, const std::string& out, const kx::cloud::SampleOptions& opt) {
  const kx::Assembly a = kx::read_assembly(input, {});
  const kx::cloud::CloudAssembly c = kx::cloud::sample(a, opt);
  for (const auto& w : c.warnings) std::cerr << "warning: " << w << "\n";  // the input's, then the scanners'
  const std::vector<std::string> files = kx::cloud::write_cloud_assembly(c, out, opt.normals);
  std::cerr << "wrote " << files.size() << " point clouds (" << (opt.views > 0 ? "up to " : "") << opt.points << " points each";
  if (opt.views > 0) std::cerr << ", seen from " << opt.views << " scanner views";
  if (opt.outliers > 0) std::cerr << ", " << opt.outliers * 100 << " % outliers";
  std::cerr << (opt.normals ? ", with normals" : "") << ") to " << out << "\n";
  return kOk;
}

int cmd_synth(const std::string& kind, const std::string& out, std::uint64_t seed, double resolution, bool no_pose) {
  kx::synth::Options o;
  o.seed = seed;
  o.resolution = resolution;
  o.random_pose = !no_pose;
  const kx::synth::Scene s = kx::synth::make(kind, o);
  kx::synth::write_scene(s, out);
  std::size_t tris = 0;
  for (const auto& p : s.assembly.parts) tris += static_cast<std::size_t>(p.F.rows());
  std::cerr << "wrote " << s.assembly.parts.size() << " parts (" << tris << " triangles) and truth.json to " << out << "\n";
  return kOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"kinex: the kinetic model of a CAD assembly (which parts move against which, how, about which axis)"};
  app.set_version_flag("--version", std::string("kinex ") + KINEX_VERSION);
  app.require_subcommand(1);

  std::string units = "mm";
  std::string input;

  auto* info = app.add_subcommand("info", "Read and check an assembly; print its parts (and a STEP file's assembly tree)");
  info->add_option("INPUT", input, "a folder of part files or a multi-object OBJ")->required();
  info->add_option("--units", units, "unit of the input's coordinates")->check(CLI::IsMember({"mm", "m", "in"}));

  double tolerance = 0;
  std::string backend = "auto", format = "text";
  auto* contacts = app.add_subcommand("contacts", "Print which parts touch, on how many triangles, over which area");
  contacts->add_option("INPUT", input, "a folder of part files or a multi-object OBJ")->required();
  contacts->add_option("--units", units, "unit of the input's coordinates")->check(CLI::IsMember({"mm", "m", "in"}));
  contacts->add_option("--tolerance", tolerance, "contact tolerance in model units (default 2e-4 x bounding-box diagonal)")
      ->check(CLI::PositiveNumber);
  contacts->add_option("--backend", backend, "triangle tests on auto|opencl|cpu")->check(CLI::IsMember({"auto", "opencl", "cpu"}));
  contacts->add_option("--format", format, "text or json")->check(CLI::IsMember({"text", "json"}));

  ExtractArgs ex;
  const CLI::Validator positive_finite(
      [](std::string& v) -> std::string {
        double d = 0;
        std::istringstream in(v);
        return (in >> d) && in.eof() && std::isfinite(d) && d > 0 ? std::string() : "must be a finite number above 0, not " + v;
      },
      "KG/M^3");
  auto add_extract_options = [&](CLI::App* sub) {
    sub->add_option("INPUT", ex.input, "a folder of part files or a multi-object OBJ")->required();
    sub->add_option("--units", ex.units, "unit of the input's coordinates")->check(CLI::IsMember({"mm", "m", "in"}));
    sub->add_option("--tolerance", ex.tolerance, "contact tolerance in model units (default 2e-4 x bounding-box diagonal)")
        ->check(CLI::PositiveNumber);
    sub->add_option("--base", ex.base, "parts that stay put (comma-separated)")->delimiter(',');
    sub->add_option("--backend", ex.backend, "triangle tests on auto|opencl|cpu")->check(CLI::IsMember({"auto", "opencl", "cpu"}));
    sub->add_flag("--keep-fasteners", ex.keep_fasteners, "read nuts, bolts, screws and washers as the geometry says, not rigid with what they clamp");
    sub->add_option("--density", ex.density, "kg/m^3 of every part, for the simulator formats' inertials (default 1000)")
        ->check(positive_finite);
  };
  auto* extract = app.add_subcommand("extract", "Write the kinetic model: links, joints, axes (JSON, URDF, MJCF, SDF, HTML or a table)");
  add_extract_options(extract);
  extract->add_option("-o,--out", ex.out, "output file (format from --format or the extension .json .urdf .xml (MJCF) .sdf .html)");
  extract->add_option("--format", ex.format, "json, urdf, mjcf, sdf or html; without -o and --format a table is printed")
      ->check(CLI::IsMember({"json", "urdf", "mjcf", "sdf", "html"}));
  extract->add_option("--mesh-uri", ex.mesh_uri, "URDF mesh references: relative (default), file (absolute file://) or package://NAME");

  std::string view_out;
  auto* view = app.add_subcommand("view", "Write a self-contained HTML page of the model: parts by link, axes, a slider per joint");
  add_extract_options(view);
  view->add_option("-o,--out", view_out, "the page (default: <input's base name>.html in the current folder)");

  std::string kind, out;
  std::uint64_t seed = 1;
  double resolution = 1.0;
  bool no_pose = false;
  auto* synth = app.add_subcommand("synth", "Write a generated mechanism with its true kinetic model (truth.json)");
  std::string kinds_list;
  for (const std::string& k : kx::synth::kinds()) kinds_list += (kinds_list.empty() ? "" : ", ") + k;
  synth->add_option("KIND", kind, "mechanism: " + kinds_list)->required();
  synth->add_option("-o,--out", out, "output folder")->required();
  synth->add_option("--seed", seed, "random seed (pose and dimensions)");
  synth->add_option("--resolution", resolution, "scales every segment count")->check(CLI::Range(1e-4, 100.0));
  synth->add_flag("--no-pose", no_pose, "leave the mechanism in its local frame");

  std::string cmp_a, cmp_b, cmp_format = "text";
  double cmp_deg = 0.1, cmp_dist = 0;
  auto* compare = app.add_subcommand("compare", "Compare two kinetic models joint by joint: type, axis angle, axis offset, radius");
  compare->add_option("A", cmp_a, "a model (kinex-model JSON)")->required();
  compare->add_option("B", cmp_b, "another model of the same assembly")->required();
  compare->add_option("--deg", cmp_deg, "largest axis angle difference that matches, degrees")->check(CLI::NonNegativeNumber);
  compare->add_option("--dist", cmp_dist, "largest axis offset that matches, model units (default twice the larger tolerance)")
      ->check(CLI::PositiveNumber);
  compare->add_option("--format", cmp_format, "text or json")->check(CLI::IsMember({"text", "json"}));

  std::string sample_in, sample_out;
  kx::cloud::SampleOptions sample_opt;
  auto* sample = app.add_subcommand("sample", "Sample every part of a mesh assembly to a point cloud (one binary PCD per part)");
  sample->add_option("INPUT", sample_in, "a folder of part files or a multi-object OBJ")->required();
  sample->add_option("-o,--out", sample_out, "output folder (created; one <part>.pcd per part)")->required();
  sample->add_option("--points", sample_opt.points, "points per part, area-uniform")->check(CLI::Range(1L, 1000000000L));
  const CLI::Validator finite_non_negative(
      [](std::string& v) -> std::string {
        double x = 0;
        std::istringstream in(v);
        return (in >> x) && in.eof() && std::isfinite(x) && x >= 0 ? std::string() : "must be a finite number >= 0, not " + v;
      },
      "SIGMA>=0");
  sample->add_option("--noise", sample_opt.noise, "Gaussian noise sigma per coordinate, model units")->check(finite_non_negative);
  sample->add_option("--seed", sample_opt.seed, "random seed (the same seed gives the same clouds)");
  sample->add_flag("--normals", sample_opt.normals, "write the triangles' normals too (normal_x normal_y normal_z)");
  sample->add_option("--views", sample_opt.views,
                     "scanner positions around the assembly (0: every surface); points only where a scanner sees the surface, "
                     "occlusion by every part included, denser where nearer and square-on")
      ->check(CLI::Range(0, kx::cloud::kMaxViews));
  sample->add_option("--outliers", sample_opt.outliers,
                     "fraction of each part's points moved off the surface (within 1 % of the part's bounding-box diagonal)")
      ->check(CLI::Range(0.0, 1.0));

  kx::cli::BatchArgs batch_args;
  auto* batch = kx::cli::add_batch_subcommand(app, batch_args);
  kx::cli::ExplainArgs explain_args;
  auto* explain = kx::cli::add_explain_subcommand(app, explain_args);
  kx::cli::WorkerArgs worker_args;
  auto* batch_worker = kx::cli::add_worker_subcommand(app, worker_args);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kBadUsage;
  }

  // --units not given: not stated, so a STEP file's own unit is taken without a word.
  if ((*info && info->count("--units") == 0) || (*contacts && contacts->count("--units") == 0)) units.clear();
  if (*extract && extract->count("--units") == 0) ex.units.clear();
  try {
    if (*info) return cmd_info(input, units);
    if (*extract) return cmd_extract(ex);
    if (*view) {
      ExtractArgs v = ex;
      v.format = "html";
      v.out = view_out;
      if (v.out.empty()) {
        std::string base = v.input;
        while (base.size() > 1 && base.back() == '/') base.pop_back();
        std::filesystem::path p(base);
        std::string stem = std::filesystem::is_directory(p) ? p.filename().string() : p.stem().string();
        if (stem.empty() || stem == "." || stem == "..") stem = "model";
        v.out = kx::safe_file_name(stem) + ".html";
      }
      const int rc = cmd_extract(v);
      std::cerr << "wrote " << v.out << " (open it in a browser; it needs no network)\n";
      return rc;
    }
    if (*contacts) return cmd_contacts(input, units, tolerance, backend, format);
    if (*synth) return cmd_synth(kind, out, seed, resolution, no_pose);
    if (*sample) return cmd_sample(sample_in, sample_out, sample_opt);
    if (*compare) return cmd_compare(cmp_a, cmp_b, cmp_deg, cmp_dist, cmp_format);
    if (*batch) return kx::cli::run_batch(batch_args);
    if (*explain) return kx::cli::run_explain(explain_args);
    if (*batch_worker) return kx::cli::run_worker(worker_args);
  } catch (const kx::InputError& e) {
    std::cerr << "kinex: error: " << e.what() << "\n";
    return kBadInput;
  } catch (const kx::UsageError& e) {
    std::cerr << "kinex: error: " << e.what() << "\n";
    return kBadUsage;
  } catch (const kx::RuntimeFailure& e) {
    std::cerr << "kinex: cannot run: " << e.what() << "\n";
    return kCannotRun;
  } catch (const std::bad_alloc&) {
    std::cerr << "kinex: cannot run: out of memory\n";
    return kCannotRun;
  } catch (const std::system_error& e) {
    // A thread or a mapping that could not be had (a process or address-space limit).
    if (e.code() == std::errc::resource_unavailable_try_again || e.code() == std::errc::not_enough_memory) {
      std::cerr << "kinex: cannot run: out of memory (" << e.what() << ")\n";
      return kCannotRun;
    }
    std::cerr << "kinex: internal error: " << e.what() << "\n";
    return kCannotRun;
  } catch (const std::exception& e) {
    std::cerr << "kinex: internal error: " << e.what() << "\n";
    return kCannotRun;
  }
  return kBadUsage;
}
