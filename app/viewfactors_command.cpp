// `cellrad viewfactors SCENE`: the view-factor matrix between the input faces (or OBJ groups),
// each face subdivided internally as the accuracy settings need, with row sums, reciprocity and
// error estimates reported, never silently normalised.
#include "commands.h"
#include "progress.h"

#include <cellrad/export/atomic_file.h>
#include <cellrad/export/matrix_writer.h>
#include <cellrad/export/vtk_writer.h>
#include <cellrad/pipeline/prepare.h>
#include <cellrad/solver/area_form_factor.h>
#include <cellrad/solver/grey_body.h>
#include <cellrad/solver/progressive.h>
#include <cellrad/solver/view_factor_stats.h>

#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace cellrad::app {
namespace {

struct ViewFactorArgs {
  std::string scene, output, vtk, report, pair_report, by = "face", storage = "auto";
  bool dense = false, enforce_closure = false, quiet = false;
  UnitArgs units;
  ProgressArgs progress;
  int order = 3;
  double tolerance = 1e-6;
  double abs_tolerance = 0;
  int vis_samples = 16;
  std::string shadows = "sampled";
  std::vector<std::string> obstructions;  // groups or materials that only block
  double patch_size = 0;
  int threads = 0;
  TriageArgs triage;
  std::vector<std::string> emissivity, temperature;  // NAME=VALUE: an OBJ group, a material or *
  double ambient_K = 0;
  std::string heat_flux, exchange_factors;
  CLI::Option* order_opt = nullptr;
  CLI::Option* tol_opt = nullptr;
  CLI::Option* abs_tol_opt = nullptr;
};

/// Rows: input faces (index = face index in file order) or the OBJ groups some face is in
/// (in group order; "(default)" only when a face has no group).
struct Rows {
  std::size_t count = 0;
  std::vector<std::uint32_t> of_patch;
  std::vector<std::string> names;  // groups only
  std::vector<std::uint32_t> of_face;   // the row of each input face
  std::vector<std::uint32_t> face_rows;  // faces only: the input face of each row (I, until --obstruction renumbers)
};

Rows make_rows(const pipeline::PreparedScene& p, bool by_group) {
  Rows r;
  const auto& s = p.scene;
  r.of_patch.resize(s.size());
  if (by_group) {
    constexpr std::uint32_t kUnused = ~0u;
    std::vector<std::uint32_t> row_of_group(p.input.groups.size(), kUnused);
    for (const std::uint32_t g : p.input.face_group) row_of_group[g] = 0;
    for (std::size_t g = 0; g < row_of_group.size(); ++g)
      if (row_of_group[g] != kUnused) {
        row_of_group[g] = static_cast<std::uint32_t>(r.names.size());
        r.names.push_back(p.input.groups[g]);
      }
    r.count = r.names.size();
    for (std::size_t k = 0; k < s.size(); ++k) r.of_patch[k] = row_of_group[p.input.face_group[s.source_face[k]]];
    for (const std::uint32_t g : p.input.face_group) r.of_face.push_back(row_of_group[g]);
  } else {
    r.count = p.input.face_count();
    for (std::size_t k = 0; k < s.size(); ++k) r.of_patch[k] = s.source_face[k];
    for (std::size_t f = 0; f < r.count; ++f) r.of_face.push_back(static_cast<std::uint32_t>(f));
    r.face_rows = r.of_face;
  }
  return r;
}

/// --obstruction: the patches of the named groups or materials leave the rows (they stay in the
/// scene as occluders) and the remaining rows are renumbered in order; `kept[I]` is the old row
/// index (face or group) of new row I. `obstruction_faces` counts the input faces removed.
struct Obstruction {
  std::vector<std::uint32_t> kept;
  std::size_t obstruction_faces = 0, obstruction_patches = 0;
};

Expected<Obstruction> apply_obstructions(Rows& r, const pipeline::PreparedScene& p,
                                         const std::vector<std::string>& names, const std::string& scene) {
  const auto& in = p.input;
  std::vector<char> group(in.groups.size(), 0), material(in.materials.size(), 0);
  for (const auto& n : names) {
    bool found = false;
    for (std::size_t g = 0; g < in.groups.size(); ++g)
      if (in.groups[g] == n) group[g] = found = true;
    for (std::size_t m = 0; m < in.materials.size(); ++m)
      if (in.materials[m].name == n) material[m] = found = true;
    if (!found) return bad_input(scene, 0, "--obstruction " + n + ": no group or material of that name in the scene");
  }
  for (std::size_t m = 0; m < in.materials.size(); ++m) material[m] = material[m] || in.materials[m].obstruction;
  Obstruction o;
  std::vector<char> face_out(in.face_count(), 0);
  for (std::size_t f = 0; f < in.face_count(); ++f) {
    face_out[f] = group[in.face_group[f]] || material[in.face_material[f]];
    o.obstruction_faces += face_out[f];
  }
  // A face row goes when its face is marked; a group row when every face of it is (a group only
  // partly marked, by material, keeps its other faces).
  std::vector<std::size_t> faces_in(r.count, 0), marked_in(r.count, 0);
  for (std::size_t f = 0; f < in.face_count(); ++f) {
    ++faces_in[r.of_face[f]];
    marked_in[r.of_face[f]] += face_out[f];
  }
  std::vector<std::uint32_t> renum(r.count, solver::kObstructionOnly);
  for (std::size_t I = 0; I < r.count; ++I)
    if (marked_in[I] < faces_in[I]) {
      renum[I] = static_cast<std::uint32_t>(o.kept.size());
      o.kept.push_back(static_cast<std::uint32_t>(I));
    }
  for (std::size_t k = 0; k < r.of_patch.size(); ++k) {
    const bool out = face_out[p.scene.source_face[k]];
    o.obstruction_patches += out;
    r.of_patch[k] = out ? solver::kObstructionOnly : renum[r.of_patch[k]];
  }
  if (o.kept.empty()) return bad_input(scene, 0, "--obstruction: every face is obstruction-only, no rows left");
  if (o.kept.size() == r.count) return o;
  std::vector<std::string> names_kept;
  std::vector<std::uint32_t> faces_kept;
  for (auto I : o.kept) {
    if (!r.names.empty()) names_kept.push_back(r.names[I]);
    if (!r.face_rows.empty()) faces_kept.push_back(r.face_rows[I]);
  }
  r.names = std::move(names_kept);
  r.face_rows = std::move(faces_kept);
  for (auto& row : r.of_face) row = renum[row];
  r.count = o.kept.size();
  return o;
}

nlohmann::json finite_or_null(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

/// Share of solver::memory_limit_bytes() the dense matrices may take. Unit: fraction. Reason: the
/// rest holds the scene, its patches, the per-row statistics and the writers' buffers.
constexpr double kDenseMemoryShare = 0.8;

/// The bytes view_factor_matrix allocates for `rows` rows: the exchange matrix and, with the
/// pair report (pair methods), 1 + 1 + 4 bytes an entry and, adaptive, every entry's estimate (8).
double dense_bytes(std::size_t rows, const solver::ViewFactorOptions& opt) {
  const double n2 = static_cast<double>(rows) * static_cast<double>(rows);
  return n2 * (8.0 + (opt.pair.tolerance > 0 && opt.pair_methods ? 8.0 : 0.0) + (opt.pair_methods ? 6.0 : 0.0));
}

std::string shortest(double x) {
  char b[32];
  return std::string(b, std::to_chars(b, b + sizeof b, x).ptr);
}

std::string sci(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3e", x);
  return b;
}

std::string gigabytes(double bytes) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g GB", bytes / 1e9);
  return b;
}

/// The summary's note of --ff-abs-tol ("" when not set).
std::string abs_note(double abs_tol) {
  if (!(abs_tol > 0)) return "";
  char buf[48];
  std::snprintf(buf, sizeof buf, " or %.1e absolute", abs_tol);
  return buf;
}

/// Fixed-order runs carry no estimate: the adaptive rule compares a pair's factor at two orders,
/// which a fixed order does not compute.
constexpr const char* kNoEstimate = "fixed order: no error estimate (one order per pair, nothing to compare it "
                                    "with); --ff-tol EPS computes one";

/// Grey-body exchange costs O(N³) (one LU, one back-substitution per row for 𝓕). Unit: rows.
/// Reason: 4000 rows take about a minute on one core; beyond, --by group.
constexpr std::size_t kMaxGreyBodyRows = 4000;

/// One value per row from NAME=VALUE specs (repeatable): NAME is an OBJ group, a material (face
/// rows) or `*`; a row takes its group's value, else its material's, else `*`'s. Values outside
/// [lo, hi], a NAME that names nothing and a row left without a value are refused.
Expected<std::vector<double>> per_row(const std::vector<std::string>& specs, const std::string& option, double lo,
                                      double hi, bool lo_open, std::span<const exporting::MatrixRowLabel> labels,
                                      const meshing::InputScene& in) {
  std::map<std::string, double> value;
  for (const auto& spec : specs) {
    const auto eq = spec.rfind('=');
    double v = 0;
    const char* end = spec.data() + spec.size();
    const auto r = eq == std::string::npos ? std::from_chars_result{end, std::errc::invalid_argument}
                                           : std::from_chars(spec.data() + eq + 1, end, v);
    if (eq == std::string::npos || eq == 0 || r.ec != std::errc() || r.ptr != end || !std::isfinite(v) ||
        v < lo || v > hi || (lo_open && v == lo))
      return bad_input("", 0, option + " takes NAME=VALUE with VALUE in " + (lo_open ? "(" : "[") + shortest(lo) + ", " +
                                  shortest(hi) + "] (NAME: an OBJ group, a material or *), got '" + spec + "'");
    const std::string name = spec.substr(0, eq);
    const bool known = name == "*" || std::ranges::find(in.groups, name) != in.groups.end() ||
                       std::ranges::any_of(in.materials, [&](const auto& m) { return m.name == name; });
    if (!known) return bad_input("", 0, option + " " + spec + ": '" + name + "' is no OBJ group or material of the scene");
    value[name] = v;
  }
  std::vector<double> out(labels.size());
  for (std::size_t I = 0; I < labels.size(); ++I) {
    const auto& l = labels[I];
    auto it = value.find(l.group);
    if (it == value.end() && l.face >= 0) it = value.find(l.material);
    if (it == value.end()) it = value.find("*");
    if (it == value.end())
      return bad_input(l.location, 0, option + ": no value for row " + std::to_string(I) + " (" + l.name + ", group '" +
                                          l.group + "'" + (l.face >= 0 ? ", material '" + l.material + "'" : "") +
                                          "); give NAME=VALUE for it or *=VALUE");
    out[I] = it->second;
  }
  return out;
}

int run(const ViewFactorArgs& a) {
  std::optional<tbb::global_control> threads;
  if (a.threads > 0) threads.emplace(tbb::global_control::max_allowed_parallelism, a.threads);
  const auto t_start = std::chrono::steady_clock::now();
  const fs::path scene_path(a.scene);
  const fs::path out = a.output.empty()
                           ? fs::path("out") / (scene_path.stem().string() + (a.dense ? "_viewfactors.npy" : "_viewfactors.csv"))
                           : fs::path(a.output);
  // The extension decides the format; --dense only asks for .npy.
  const auto format = exporting::matrix_format(out);
  if (!format) return fail(format.error());
  if (a.dense && *format != exporting::MatrixFormat::Npy)
    return fail(bad_input(out.string(), 0, "--dense writes NumPy .npy; this -o names a sparse format (" +
                                               out.extension().string() + "): drop --dense or name a .npy file"));
  const fs::path sidecar = exporting::matrix_sidecar_path(out);
  const fs::path report = a.report.empty() ? fs::path(out).replace_extension(".json") : fs::path(a.report);
  const bool thermal = !a.heat_flux.empty() || !a.exchange_factors.empty();
  if (!thermal && (!a.emissivity.empty() || !a.temperature.empty()))
    return fail(bad_input("", 0, "--emissivity and --temperature need --heat-flux or --exchange-factors"));
  if (!a.exchange_factors.empty())
    if (auto f = exporting::matrix_format(a.exchange_factors); !f) return fail(f.error());

  // --ff-order alone means a fixed order; --ff-tol (> 0) or --ff-abs-tol means adaptive; neither:
  // adaptive 1e-6.
  solver::ViewFactorOptions opt;
  opt.pair.order = a.order;
  opt.pair.tolerance =
      (a.order_opt->count() > 0 && a.tol_opt->count() == 0 && a.abs_tol_opt->count() == 0) ? 0.0 : a.tolerance;
  opt.pair.absolute_tolerance = a.abs_tolerance;
  if (a.abs_tolerance > 0 && !(opt.pair.tolerance > 0))
    return fail(bad_input("", 0, "--ff-abs-tol needs the adaptive mode: --ff-tol 0 asks for a fixed order"));
  opt.pair.vis_samples = a.vis_samples;
  opt.pair.exact_shadows = a.shadows == "exact";
  opt.pair_methods = !a.pair_report.empty();

  auto triage = a.triage.options();
  if (!triage) return fail(triage.error());
  pipeline::PrepareOptions popt{.patch_size = a.patch_size, .partitions = 1, .grid = "", .require_emitter = false};
  popt.triage = *triage;
  a.units.apply(popt.scale, popt.scale_divisor);
  popt.confine = a.units.confine;
  auto prepared = pipeline::prepare(scene_path, popt);
  if (!prepared) return fail(prepared.error());
  const auto& p = *prepared;
  warn_notes(p.notes);
  const auto input_warnings = print_input_warnings(p.input, a.units);
  {
    std::vector<exporting::OutputTarget> outs{{out, "-o"}, {sidecar, "-o (its .json sidecar)"}, {report, "--report"}};
    if (!a.vtk.empty()) outs.push_back({a.vtk, "--vtk"});
    if (!a.pair_report.empty()) outs.push_back({a.pair_report, "--pair-report"});
    if (!a.heat_flux.empty()) outs.push_back({a.heat_flux, "--heat-flux"});
    if (!a.exchange_factors.empty()) {
      outs.push_back({a.exchange_factors, "--exchange-factors"});
      outs.push_back({exporting::matrix_sidecar_path(a.exchange_factors), "--exchange-factors (its .json sidecar)"});
    }
    if (auto st = prepare_outputs(outs, p.input.read_files); !st) return fail(st.error());
    if (!a.vtk.empty())
      if (auto st = check_extension(a.vtk, "--vtk", {".vtp"}); !st) return fail(st.error());
  }
  const bool enclosure = solver::is_enclosure(p.scene);
  if (a.enforce_closure && !enclosure)
    return fail(bad_input(scene_path.string(), 0,
                          "--enforce-closure needs a closed scene (every edge shared by two faces, fronts inward); "
                          "this one is open"));
  Rows rows = make_rows(p, a.by == "group");
  std::optional<Obstruction> obstruction;
  // Obstruction-only surfaces: named by --obstruction, or marked in a JSON scene ("obstruction": true).
  std::vector<std::string> obstruction_names = a.obstructions;
  for (const auto& m : p.input.materials)
    if (m.obstruction) obstruction_names.push_back(m.name);
  if (!obstruction_names.empty()) {
    if (a.enforce_closure)
      return fail(bad_input(scene_path.string(), 0,
                            "--enforce-closure and obstruction-only surfaces (--obstruction, or \"obstruction\": true "
                            "in the scene): the rows do not see them, so their sums are not 1"));
    auto o = apply_obstructions(rows, p, a.obstructions, scene_path.string());
    if (!o) return fail(o.error());
    obstruction = std::move(*o);
  }
  // A sparse format is computed sparse (no N² buffer) unless an option needs the dense matrix
  // (--enforce-closure, --pair-report, grey body). Either way, refuse a matrix the process cannot
  // hold before computing it.
  // --storage auto computes sparse when the sparse rows' estimated memory is below the dense
  // matrix's, or the dense one does not fit: a nearly full matrix (the 30 x 30 cube, 83 % of its
  // entries nonzero) is faster and smaller dense (1.8-2.6 s, 257 MiB against 3.4-4.2 s, 447 MiB).
  // Both builds give the same entries bit for bit, so the files do not depend on the choice.
  const bool sparse_possible = exporting::is_sparse(*format) && !a.enforce_closure && !thermal && a.pair_report.empty();
  if (a.storage == "sparse" && !sparse_possible)
    return fail(bad_input(scene_path.string(), 0,
                          "--storage sparse needs a sparse output (-o F.npz, F.mtx or F.csv) and none of "
                          "--enforce-closure, --pair-report or the grey-body options"));
  const double have = solver::memory_limit_bytes();
  const double dense_need = dense_bytes(rows.count, opt);
  std::optional<solver::SparseEstimate> estimate;
  bool sparse_run = false;
  std::string storage_reason = sparse_possible ? "--storage dense" : "the output or an option needs the dense matrix";
  if (sparse_possible && a.storage != "dense") {
    auto e = solver::estimate_sparse_view_factors(p.scene, rows.of_patch, rows.count, opt);
    if (!e) return fail(e.error());
    estimate = *e;
    const bool dense_fits = dense_need <= kDenseMemoryShare * have;
    sparse_run = a.storage == "sparse" || e->bytes < dense_need || !dense_fits;
    storage_reason = a.storage == "sparse"   ? "--storage sparse"
                     : e->bytes < dense_need ? "the sparse rows' estimate is below the dense matrix's bytes"
                     : !dense_fits           ? "the dense matrix does not fit"
                                             : "the dense matrix takes fewer bytes than the sparse rows' estimate";
  }
  if (sparse_run) {
    const auto* e = &*estimate;
    if (e->bytes > kDenseMemoryShare * have)
      return fail(bad_input(scene_path.string(), 0,
                            "a " + std::to_string(rows.count) + "-row sparse view-factor matrix needs about " +
                                gigabytes(e->bytes) + " (about " + sci(e->entries) + " facing pairs, counted for " +
                                std::to_string(e->sampled) + " sampled rows, × " + shortest(e->bytes_per_entry) +
                                " bytes), more than 80 % of the " + gigabytes(have) +
                                " this process may use; fewer rows (--by group) or a coarser mesh would fit"));
  } else if (const double need = dense_need; need > kDenseMemoryShare * have) {
    const std::string sparse_hint =
        exporting::is_sparse(*format)
            ? "; --enforce-closure, --pair-report and the grey-body options need the dense matrix"
            : "; a sparse output (-o F.npz or F.mtx) is computed without the N² matrix";
    return fail(bad_input(scene_path.string(), 0,
                          "a " + std::to_string(rows.count) + "-row view-factor matrix asks for " + gigabytes(need) +
                              " (" + std::to_string(rows.count) + "² × " +
                              (opt.pair_methods ? (opt.pair.tolerance > 0 ? "22" : "14") : "8") + " bytes" +
                              (opt.pair_methods ? ", with the pair report" : "") + "), more than 80 % of the " +
                              gigabytes(have) + " this process may use; fewer rows (--by group) or a coarser mesh "
                              "would fit" + (opt.pair_methods ? ", or no --pair-report" : "") + sparse_hint));
  }

  auto t0 = std::chrono::steady_clock::now();
  ProgressLine progress(a.progress, a.quiet, 0, 0);
  if (progress.enabled()) {
    opt.progress_every_s = progress.interval_s();
    opt.on_progress = [&progress](std::size_t done, std::size_t total, double s) { progress.update_columns(done, total, s); };
  }
  // `m` is the dense matrix; a sparse run keeps only its rows and areas there (the .vtp's shape).
  solver::ViewFactorMatrix m;
  std::optional<solver::SparseViewFactorMatrix> sparse;
  if (sparse_run) {
    auto mat = solver::sparse_view_factor_matrix(p.scene, rows.of_patch, rows.count, opt);
    progress.finish();
    if (!mat) return fail(mat.error());
    sparse = std::move(*mat);
    m.rows = sparse->rows;
    m.area = sparse->area;
  } else {
    auto mat = solver::view_factor_matrix(p.scene, rows.of_patch, rows.count, opt);
    progress.finish();
    if (!mat) return fail(mat.error());
    m = std::move(*mat);
  }
  const solver::ViewFactorStats& S = sparse ? sparse->stats : m.stats;
  const bool estimated = sparse ? sparse->estimated() : m.estimated();
  const double vf_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::optional<solver::ClosureAdjustment> closure;
  double closure_s = 0;
  solver::ViewFactorRowStats before;
  if (a.enforce_closure) {
    before = solver::row_stats(m);
    t0 = std::chrono::steady_clock::now();
    closure = solver::enforce_closure(m);
    closure_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  const solver::ViewFactorRowStats st = sparse ? solver::row_stats(*sparse) : solver::row_stats(m);
  const auto labels = exporting::matrix_row_labels(p.input, rows.names, rows.face_rows, m.area);

  // Grey-body exchange (radiosity method) on the matrix as computed (or closed).
  std::optional<solver::GreyBodyResult> grey;
  std::vector<double> eps, temp;
  double grey_s = 0;
  if (thermal) {
    if (rows.count > kMaxGreyBodyRows)
      return fail(bad_input(scene_path.string(), 0, "grey-body exchange is O(N³): " + std::to_string(rows.count) +
                                                        " rows exceed " + std::to_string(kMaxGreyBodyRows) +
                                                        "; use --by group"));
    auto e = per_row(a.emissivity, "--emissivity", 0, 1, true, labels, p.input);
    if (!e) return fail(e.error());
    auto T = per_row(a.temperature, "--temperature", 0, 1e5, false, labels, p.input);
    if (!T) return fail(T.error());
    eps = std::move(*e), temp = std::move(*T);
    t0 = std::chrono::steady_clock::now();
    auto g = solver::grey_body_exchange(m, eps, temp,
                                        {.ambient_K = a.ambient_K, .exchange_factors = !a.exchange_factors.empty()});
    if (!g) return fail(g.error());
    grey = std::move(*g);
    grey_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  t0 = std::chrono::steady_clock::now();
  exporting::OutputGroup outputs;  // matrix, .vtp, pair report and report: together or not at all
  if (auto s = sparse ? exporting::write_view_factor_matrix(out, *sparse, labels)
                      : exporting::write_view_factor_matrix(out, m, labels);
      !s)
    return fail(s.error());
  if (grey && !a.heat_flux.empty())
    if (auto s = exporting::write_heat_flux_csv(a.heat_flux, labels, eps, temp, *grey); !s) return fail(s.error());
  if (grey && !a.exchange_factors.empty()) {
    // 𝓕 through the matrix writers: exchange areas A_i 𝓕_ij, column-major.
    solver::ViewFactorMatrix x;
    x.rows = m.rows;
    x.area = m.area;
    x.exchange.resize(m.rows * m.rows);
    for (std::size_t I = 0; I < m.rows; ++I)
      for (std::size_t J = 0; J < m.rows; ++J) x.exchange[J * m.rows + I] = m.area[I] * grey->exchange_factor[I * m.rows + J];
    if (auto s = exporting::write_view_factor_matrix(a.exchange_factors, x, labels); !s) return fail(s.error());
  }
  if (!a.vtk.empty())
    if (auto s = exporting::write_view_factor_vtp(a.vtk, p.input, p.scene, rows.of_patch, m, st,
                                                  grey ? std::span<const double>(grey->net_flux_W_m2)
                                                       : std::span<const double>());
        !s)
      return fail(s.error());
  if (!a.pair_report.empty())
    if (auto s = exporting::write_pair_report(a.pair_report, m); !s) return fail(s.error());
  const double export_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  nlohmann::json j;
  j["input"] = scene_path.string();
  j["units"] = a.units.units;
  j["scale_m_per_unit"] = a.units.metres_per_unit();
  j["input_warnings"] = input_warnings;
  j["by"] = a.by;
  j["faces"] = st.rows_used;
  j["rows"] = rows.count;
  j["patches"] = p.scene.size();
  if (a.by == "group") j["groups"] = rows.names;
  auto& surfaces = j["surfaces"] = nlohmann::json::array();
  for (std::size_t I = 0; I < labels.size(); ++I) {
    nlohmann::json r = {{"index", I}, {"name", labels[I].name}, {"area_m2", labels[I].area_m2},
                        {"group", labels[I].group}, {"row_sum", finite_or_null(st.row_sum[I])}};
    if (labels[I].face >= 0) r.update({{"face", labels[I].face}, {"material", labels[I].material},
                                       {"location", labels[I].location}});
    surfaces.push_back(std::move(r));
  }
  const std::string finding_line = findings_summary(p.findings, *triage, j["findings"]);
  j["pairs_nonzero"] = st.pairs_nonzero;
  if (sparse)
    j["storage"] = {{"kind", "sparse"},
                    {"reason", storage_reason},
                    {"entries_stored", sparse->entries()},
                    {"estimated_entries", estimate->entries},
                    {"estimated_bytes", estimate->bytes},
                    {"estimate_sampled_rows", estimate->sampled}};
  else
    j["storage"] = {{"kind", "dense"}, {"reason", storage_reason}, {"bytes", dense_need}};
  if (!sparse && estimate) j["storage"]["estimated_sparse_bytes"] = estimate->bytes;
  j["row_sum_min"] = finite_or_null(st.row_sum_min);
  j["row_sum_max"] = finite_or_null(st.row_sum_max);
  j["reciprocity_max_rel"] = st.reciprocity_max;
  j["error_estimate_max"] = !estimated ? nlohmann::json(nullptr) : nlohmann::json(st.error_max);
  j["row_error_estimate_max"] = !estimated ? nlohmann::json(nullptr) : nlohmann::json(st.row_error_max);
  if (!estimated) j["error_estimate_note"] = kNoEstimate;
  j["enclosure"] = enclosure;
  if (obstruction)
    j["obstruction"] = {{"names", obstruction_names},
                        {"faces", obstruction->obstruction_faces},
                        {"patches", obstruction->obstruction_patches},
                        {a.by == "group" ? "row_group" : "row_face", obstruction->kept},
                        {"note", "these surfaces block but have no rows: row sums exclude what they cover"}};
  j["method"] = {{"mode", opt.pair.tolerance > 0 ? "adaptive" : "fixed order"},
                 {"ff_order", opt.pair.order},
                 {"ff_tol", opt.pair.tolerance},
                 {"ff_abs_tol", opt.pair.absolute_tolerance},
                 {"vis_samples", opt.pair.vis_samples},
                 {"shadows", a.shadows},
                 {"patch_size_m", a.patch_size}};
  j["pair_stats"] = {{"patch_pairs", S.patch_pairs},
                     {"facing_pairs", S.facing_pairs},
                     {"clipped_pairs", S.clipped_pairs},
                     {"shadowed_pairs", S.shadowed_pairs},
                     {"possible_occluders", S.possible_occluders},
                     {"occluders_culled_per_pair", S.occluders_culled_per_pair},
                     {"rays", S.rays},
                     {"kernel_evaluations", S.evaluations},
                     {"not_converged_pairs", S.not_converged_pairs},
                     {"max_depth", S.max_depth},
                     {"depth_histogram", S.depth_histogram}};
  if (closure)
    j["closure"] = {{"enforced", true},
                    {"max_adjustment", closure->max_abs_change},
                    {"iterations", closure->iterations},
                    {"converged", closure->converged},
                    {"row_sum_min_before", before.row_sum_min},
                    {"row_sum_max_before", before.row_sum_max},
                    {"reciprocity_max_rel_before", before.reciprocity_max}};
  else
    j["closure"] = {{"enforced", false}};
  if (grey) {
    j["grey_body"] = {{"ambient_K", a.ambient_K},
                      {"net_power_sum_W", grey->net_power_sum_W},
                      {"exchange_row_error_max", a.exchange_factors.empty() ? nlohmann::json(nullptr)
                                                                            : nlohmann::json(grey->exchange_row_error_max)},
                      {"seconds", grey_s}};
    auto& gs = j["grey_body"]["surfaces"] = nlohmann::json::array();
    for (std::size_t I = 0; I < labels.size(); ++I)
      gs.push_back({{"index", I}, {"emissivity", eps[I]}, {"temperature_K", temp[I]},
                    {"net_flux_W_m2", grey->net_flux_W_m2[I]}, {"net_power_W", grey->net_power_W[I]}});
  }
  j["threads"] = a.threads > 0 ? a.threads : tbb::info::default_concurrency();
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  j["timings_s"] = {{"load", p.load_s}, {"mesh", p.mesh_s}, {"partition", p.partition_s}, {"viewfactors", vf_s},
                    {"closure", closure_s}, {"export", export_s}, {"total", total}};
  j["warnings"] = {{"dropped_degenerate_faces", p.mesh.dropped_degenerate},
                   {"dropped_self_intersecting_faces", p.mesh.dropped_self_intersecting},
                   {"non_planar_faces_triangulated", p.mesh.non_planar_triangulated},
                   {"non_convex_faces_split", p.mesh.non_convex_split},
                   {"dropped_degenerate_patches", p.freeze.dropped_degenerate}};
  const std::string ext = out.extension().string().substr(1);
  nlohmann::json outs = {{ext, out.string()}, {"sidecar", sidecar.string()}, {"report", report.string()}};
  if (!a.vtk.empty()) outs["vtk"] = a.vtk;
  if (!a.pair_report.empty()) outs["pair_report"] = a.pair_report;
  if (!a.heat_flux.empty()) outs["heat_flux"] = a.heat_flux;
  if (!a.exchange_factors.empty()) outs["exchange_factors"] = a.exchange_factors;
  j["outputs"] = outs;
  if (auto s = exporting::write_text_atomically(report, j.dump(2) + "\n"); !s) return fail(s.error());
  if (auto s = outputs.commit(); !s) return fail(s.error());

  if (!a.quiet) {
    std::printf("cellrad viewfactors: %s\n", scene_path.c_str());
    std::printf("  rows             %zu %s%s  (%zu patches, enclosure: %s)\n", st.rows_used,
                a.by == "group" ? "groups" : "faces", "", p.scene.size(), enclosure ? "yes" : "no");
    std::printf("  findings         %s\n", finding_line.c_str());
    if (opt.pair.tolerance > 0)
      std::printf("  method           adaptive, EPS %.1e%s, order %d, %s\n", opt.pair.tolerance,
                  abs_note(opt.pair.absolute_tolerance).c_str(), opt.pair.order,
                  a.shadows == "exact" ? "exact shadows" : (std::to_string(opt.pair.vis_samples) + " visibility samples").c_str());
    else
      std::printf("  method           fixed order %d, %s\n", opt.pair.order,
                  a.shadows == "exact" ? "exact shadows" : (std::to_string(opt.pair.vis_samples) + " visibility samples").c_str());
    std::printf("  row sums         [%.9f, %.9f]%s\n", st.row_sum_min, st.row_sum_max,
                closure ? "  (after --enforce-closure)" : "");
    if (obstruction)
      std::printf("  obstruction      %zu faces (%zu patches) block but have no rows; row sums exclude them\n",
                  obstruction->obstruction_faces, obstruction->obstruction_patches);
    if (closure)
      std::printf("  closure          largest adjustment %.3e (row sums were [%.9f, %.9f])\n", closure->max_abs_change,
                  before.row_sum_min, before.row_sum_max);
    std::printf("  reciprocity      max relative error %.3e\n", st.reciprocity_max);
    if (estimated) std::printf("  error estimate   max %.3e per factor, %.3e per row\n", st.error_max, st.row_error_max);
    else std::printf("  error estimate   none: %s\n", kNoEstimate);
    std::printf("  pairs            %llu facing, %llu shadowed, %llu rays, %llu not converged, max depth %d\n",
                static_cast<unsigned long long>(S.facing_pairs), static_cast<unsigned long long>(S.shadowed_pairs),
                static_cast<unsigned long long>(S.rays), static_cast<unsigned long long>(S.not_converged_pairs),
                S.max_depth);
    if (grey)
      std::printf("  grey body        net power sum %.3e W%s\n", grey->net_power_sum_W,
                  a.exchange_factors.empty() ? ""
                                             : ("; exchange factors: max |row sum - emissivity| " +
                                                sci(grey->exchange_row_error_max)).c_str());
    std::printf("  time [s]         prepare %.3f  viewfactors %.3f  export %.3f  total %.3f\n",
                p.load_s + p.mesh_s + p.partition_s, vf_s, export_s, total);
    std::printf("  wrote            %s\n                   %s\n                   %s\n", out.c_str(), sidecar.c_str(),
                report.c_str());
    if (!a.vtk.empty()) std::printf("                   %s\n", a.vtk.c_str());
    if (!a.pair_report.empty()) std::printf("                   %s\n", a.pair_report.c_str());
    if (!a.heat_flux.empty()) std::printf("                   %s\n", a.heat_flux.c_str());
    if (!a.exchange_factors.empty()) std::printf("                   %s\n", a.exchange_factors.c_str());
  }
  if (S.not_converged_pairs > 0)
    std::fprintf(stderr, "cellrad: warning: %llu pairs stopped at the depth or evaluation cap before --ff-tol\n",
                 static_cast<unsigned long long>(S.not_converged_pairs));
  return kExitOk;
}

}  // namespace

Command add_viewfactors(CLI::App& app) {
  auto a = std::make_shared<ViewFactorArgs>();
  auto* sub = app.add_subcommand("viewfactors", "view-factor matrix between the faces (or OBJ groups) of a scene");
  sub->add_option("scene", a->scene, "Wavefront OBJ scene")->required();
  sub->add_option("-o,--output", a->output,
                  "the matrix, format by extension: .csv (i,j,F_ij,name_i,name_j,area_i_m2 for F_ij > 0), .npy "
                  "(dense NumPy float64), .mtx (sparse Matrix Market, 1-based), .npz (sparse SciPy CSR); beside it "
                  "<file>.json names every row (area, group, material, face, file:line); the sparse formats may be "
                  "computed sparse (no N² buffer: --storage) "
                  "(default: out/<scene>_viewfactors.csv, or .npy with --dense)");
  sub->add_flag("--dense", a->dense, "default output .npy (the full matrix); refused with a sparse -o extension");
  sub->add_option("--storage", a->storage,
                  "how a sparse output (.csv, .mtx, .npz) is computed: sparse (rows compressed as they are built, no "
                  "N² buffer), dense (the full matrix, then written sparse), or auto: sparse when the estimated "
                  "sparse rows take fewer bytes than the dense matrix or the dense one does not fit (same entries "
                  "either way); --enforce-closure, --pair-report and the grey-body options need dense")
      ->default_val("auto")->check(CLI::IsMember({"auto", "dense", "sparse"}));
  sub->add_option("--vtk", a->vtk, "VTK PolyData of the faces with row_sum, reciprocity_error, error_estimate (obstruction-only faces: "
                  "obstruction = 1, zero values, row -1)");
  sub->add_option("--report", a->report, "JSON report (default: the output path with .json)");
  sub->add_option("--pair-report", a->pair_report,
                  "CSV of how each pair was computed: order, depth, rays, estimate (keeps every entry's estimate: "
                  "14 bytes more an entry)");
  sub->add_option("--by", a->by, "rows: face (every input face) or group (OBJ g/o groups)")
      ->default_val("face")->check(CLI::IsMember({"face", "group"}));
  a->order_opt = sub->add_option("--ff-order", a->order,
                                 "receiver points per direction Q (1: centroid); alone: fixed order")
                     ->default_val(3)->check(CLI::Range(1, solver::kMaxFormFactorOrder));
  a->tol_opt = sub->add_option("--ff-tol", a->tolerance, "adaptive subdivision to relative error EPS (0: fixed order)")
                   ->default_val(1e-6)->check(finite_in(0, 0.5));
  a->abs_tol_opt = sub->add_option("--ff-abs-tol", a->abs_tolerance,
                                   "adaptive: a pair also stops when its error bound is below this absolute error "
                                   "of F (default 0: relative only); far pairs then take a lower-order rule")
                       ->default_val(0.0)->check(finite_in(0, 0.5));
  sub->add_option("--vis-samples", a->vis_samples,
                  "rays from each receiver point to S stratified shooter points, for pairs something may occlude "
                  "(0: ignore occluders)")
      ->default_val(16)->check(CLI::Range(0, 4096));
  sub->add_option("--shadows", a->shadows,
                  "sampled: --vis-samples rays per receiver point; exact: the occluders clipped out of the shooter at "
                  "each receiver point (fully shadowed pairs exactly 0)")
      ->default_val("sampled")->check(CLI::IsMember({"sampled", "exact"}));
  sub->add_option("--obstruction", a->obstructions,
                  "NAME of an OBJ group or material whose faces only block: occluders for the shadows, no rows or "
                  "columns in the matrix (row sums then exclude them; rows renumbered, the report's "
                  "obstruction.row_face|row_group gives each row's face or group); repeatable. A JSON scene's mesh "
                  "entry with \"obstruction\": true is marked the same way")
      ->allow_extra_args(false)
      ->take_all();
  sub->add_flag("--enforce-closure", a->enforce_closure,
                "closed scenes only: rescale the (symmetrised) matrix so rows sum to 1, report the largest change");
  sub->add_option("--patch-size", a->patch_size, "pre-split faces into patches of this size, m (default 0: whole faces)")
      ->default_val(0)->check(finite_in(0, 1e12));
  sub->add_option("--threads", a->threads, "worker threads (default 0: all cores); results do not depend on it")
      ->default_val(0)->check(CLI::NonNegativeNumber);
  add_unit_options(*sub, a->units);
  add_progress_options(*sub, a->progress);
  sub->add_flag("-q,--quiet", a->quiet, "no summary on stdout, no progress on stderr");
  add_triage_options(*sub, a->triage, "triage: ");
  sub->add_option("--emissivity", a->emissivity,
                  "grey-body: NAME=E, E in (0, 1]; NAME an OBJ group, a material or * (repeatable; group before "
                  "material before *)")
      ->allow_extra_args(false);
  sub->add_option("--temperature", a->temperature, "grey-body: NAME=T in K, as --emissivity (repeatable)")
      ->allow_extra_args(false);
  sub->add_option("--ambient", a->ambient_K, "grey-body: temperature of what the rows do not see (open scenes), K")
      ->default_val(0)->check(finite_in(0, 1e5));
  sub->add_option("--heat-flux", a->heat_flux,
                  "grey-body: CSV per row of emissivity, T, radiosity, irradiation, net flux q (W/m², > 0: loses "
                  "heat) and net power Q (W), by the radiosity method");
  sub->add_option("--exchange-factors", a->exchange_factors,
                  "grey-body: Hottel's exchange factors (script-F) as a matrix file, format by extension as -o");
  return {sub, [a] { return run(*a); }};
}

}  // namespace cellrad::app
