#include "commands.h"
#include "progress.h"

#include <cellrad/export/atomic_file.h>
#include <cellrad/export/pvd_writer.h>
#include <cellrad/export/face_table.h>
#include <cellrad/export/paraview_script.h>
#include <cellrad/export/vtk_writer.h>
#include <cellrad/pipeline/accuracy.h>
#include <cellrad/pipeline/prepare.h>
#include <cellrad/pipeline/refine.h>
#include <cellrad/solver/effects.h>
#include <cellrad/solver/residual.h>
#include <cellrad/solver/tolerances.h>
#include <cellrad/solver/solve.h>

#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <sys/resource.h>

namespace fs = std::filesystem;

namespace cellrad::app {
namespace {

struct SolveArgs {
  SceneArgs scene;
  std::string vtp, report;
  double tolerance = 1e-3;
  std::int64_t max_shots = 10'000'000;
  std::string solver;            // "", "standard" or "blocked"
  std::string shadows = "ray";   // "ray" or "exact"
  BlockedArgs blocked;
  bool residual = false;
  std::size_t residual_sample = 0;  // --residual-sample K: the residual over K sampled patches
  bool force_effects = false;  // --force-effects: simulate every effect whatever the scene
  double target_error = 0;     // --target-error E (0: not given): patch size, tolerance and
                               // shadows from the sweeps' rules (pipeline/accuracy.h)
  bool quiet = false;
  TriageArgs triage;
  ProgressArgs progress;
  std::int64_t snapshots = 0;   // every N shots (0: not by count)
  double snapshot_every = 0;    // every S seconds (0: not by time)
  double crease_angle = exporting::tol::kCreaseAngleDeg;  // degrees
  std::string faces;  // --faces-output, "" for none
  bool adaptive = false;        // --adaptive: split receivers at shadow boundaries and gradients, solve again
  // --adaptive's defaults: from bench/run_adaptive.sh on the Cornell box (docs/accuracy.md): one
  // a-priori level (direct light and concave edges) at 1e-3 was the best of the a-priori settings
  // per second there.
  double adaptive_target = 1e-3;
  int adaptive_levels = 1;
  int adaptive_shooters = pipeline::VariationOptions{}.shooters;
  std::string adaptive_mode = "a-priori";  // --adaptive-mode a-priori | resolve
  double adaptive_coarse_tolerance = 0;     // --adaptive-coarse-tolerance (a-priori; 0: none)
  int adaptive_corner_levels = 1;           // --adaptive-corner-levels (a-priori)
};

/// The numbered snapshots OUT_0001.vtp ... beside OUT.vtp and the OUT.pvd that lists them (time
/// step = shots). Each file, and the .pvd after each one, is written atomically. The last
/// snapshot is the final output written again by the same writer: the same bytes.
class Snapshots {
 public:
  Snapshots(const fs::path& vtp, std::int64_t every_shots, double every_s)
      : vtp_(vtp), every_shots_(every_shots), every_s_(every_s) {}
  /// What write_vtp needs besides the solution: the input and the output's options (without the
  /// ParaView script, which is written for the output only; the .vtp bytes do not depend on it).
  void set_context(const meshing::InputScene& input, const partition::FrozenScene& scene,
                   exporting::SolveVtpOptions options) {
    input_ = &input;
    scene_ = &scene;
    options_ = std::move(options);
    options_.paraview_script.clear();
  }
  [[nodiscard]] bool enabled() const { return every_shots_ > 0 || every_s_ > 0; }
  [[nodiscard]] fs::path pvd() const { return fs::path(vtp_).replace_extension(".pvd"); }
  [[nodiscard]] fs::path file(std::size_t number) const {
    char n[32];
    std::snprintf(n, sizeof n, "_%04zu.vtp", number);
    return vtp_.parent_path() / (vtp_.stem().string() + n);
  }
  /// Whether a snapshot is due at this progress call.
  [[nodiscard]] bool due(const solver::ShotProgress& p) const {
    return (every_shots_ > 0 && p.shots % every_shots_ == 0) || (every_s_ > 0 && p.seconds - last_s_ >= every_s_);
  }
  Status add(const solver::Solution& sol, double seconds) {
    last_s_ = seconds;
    return write(sol, entries_.size() + 1);
  }
  /// The final state as the last snapshot (replacing one taken at the same shot count).
  Status finish(const solver::Solution& sol) {
    std::size_t number = entries_.size() + 1;
    if (!entries_.empty() && entries_.back().timestep == sol.shots) {
      entries_.pop_back();
      --number;
    }
    return write(sol, number);
  }
  [[nodiscard]] std::size_t count() const { return entries_.size(); }

 private:
  Status write(const solver::Solution& sol, std::size_t number) {
    const fs::path f = file(number);
    if (auto st = exporting::write_vtp(f, *input_, *scene_, sol, options_); !st) return st;
    entries_.push_back({sol.shots, f.filename().string()});
    return exporting::write_pvd(pvd(), entries_);
  }

  fs::path vtp_;
  std::int64_t every_shots_;
  double every_s_, last_s_ = 0;
  std::vector<exporting::PvdEntry> entries_;
  const meshing::InputScene* input_ = nullptr;
  const partition::FrozenScene* scene_ = nullptr;
  exporting::SolveVtpOptions options_;
};

double peak_rss_mib() {
  rusage ru{};
  ::getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_maxrss) / 1024.0;  // Linux reports KiB
}

Expected<pipeline::PrepareOptions> prepare_options(const SceneArgs& a) {
  pipeline::PrepareOptions o;
  o.patch_size = a.patch_size;
  o.grid = a.grid;
  a.units.apply(o.scale, o.scale_divisor);
  o.confine = a.units.confine;
  if (a.partitions == "auto") {
    o.partitions = 0;
  } else {
    try {
      std::size_t used = 0;
      o.partitions = std::stoi(a.partitions, &used);
      if (used != a.partitions.size() || o.partitions < 1 || o.partitions > 4096) throw std::invalid_argument("");
    } catch (const std::exception&) {
      return bad_input("", 0, "--partitions must be an integer in [1, 4096] or 'auto', got '" + a.partitions + "'");
    }
  }
  return o;
}

nlohmann::json partition_report(const pipeline::PreparedScene& p) {
  const auto& s = p.scene;
  std::uint32_t lo = ~0u, hi = 0;
  for (const auto& c : s.cells) { lo = std::min(lo, c.size()); hi = std::max(hi, c.size()); }
  nlohmann::json j;
  j["subscenes"] = s.cells.size();
  j["grid"] = {s.grid[0], s.grid[1], s.grid[2]};
  j["patches_per_cell"] = {lo, hi};
  j["clipped_faces"] = p.clip.clipped_faces;
  j["partition_detail"] = {{"pieces_before_clipping", p.clip.pieces_in},
                           {"pieces_after_clipping", p.clip.pieces_out},
                           {"pieces_in_a_cell_plane", p.clip.in_plane_pieces},
                           {"dropped_slivers", p.clip.dropped_slivers}};
  if (p.auto_choice)
    j["partition_auto"] = {{"partitions", p.auto_choice->partitions}, {"l2_bytes", p.auto_choice->l2_bytes},
                           {"l2_from_system", p.auto_choice->l2_from_system},
                           {"bytes_per_patch", p.auto_choice->bytes_per_patch},
                           {"reasoning", p.auto_choice->reasoning}};
  if (p.auto_probe)
    j["partition_auto"]["probe"] = {{"partitions", p.auto_probe->partitions}, {"shots", p.auto_probe->shots},
                                    {"copies_processed", p.auto_probe->copies_processed},
                                    {"copies_stopped_by_empty_mask", p.auto_probe->copies_stopped},
                                    {"blocked", p.auto_probe->blocked}, {"seconds", p.auto_probe->seconds}};
  return j;
}

/// The .vtp's provenance: the version, the command as typed and every setting as used.
exporting::SolveVtpOptions vtp_options(const SolveArgs& a, const fs::path& vtp, const pipeline::PreparedScene& p,
                                       const std::string& method) {
  exporting::SolveVtpOptions o{.crease_angle_deg = a.crease_angle, .paraview_script = exporting::paraview_script_path(vtp)};
  o.provenance.version = CELLRAD_VERSION;
  o.provenance.command_line = command_line();
  auto num = [](double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", x);
    return std::string(buf);
  };
  o.provenance.settings = {{"scene", a.scene.scene},
                           {"patch_size_m", num(p.mesh.patch_size_m)},
                           {"tolerance", num(a.tolerance)},
                           {"max_shots", std::to_string(a.max_shots)},
                           {"solver", method},
                           {"shadows", a.shadows},
                           {"grid", std::to_string(p.scene.grid[0]) + "x" + std::to_string(p.scene.grid[1]) + "x" +
                                        std::to_string(p.scene.grid[2])},
                           {"threads", std::to_string(a.scene.threads > 0 ? a.scene.threads
                                                                          : tbb::info::default_concurrency())},
                           {"crease_angle_deg", num(a.crease_angle)}};
  if (method == "blocked") o.provenance.settings.emplace_back("blocked", a.blocked.describe());
  return o;
}

/// The report's `effects`: each effect on/off, the reason, the analysis' work, and what the solve
/// did without it.
nlohmann::json effects_report(const solver::EffectAnalysis& e, bool applied, const std::string& method,
                              const solver::SolveStats& ss) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& x : e.effects) {
    nlohmann::json work = nlohmann::json::object();
    for (const auto& [k, v] : x.work) work[k] = v;
    if (applied && x.name == "occlusion") work["solve_pairs_without_visibility"] = ss.pairs_visibility_skipped;
    if (applied && x.name == "unreachable_light") work["solve_receiver_blocks_skipped"] = ss.receiver_blocks_skipped;
    list.push_back({{"name", x.name}, {"on", x.on || (x.skippable && !applied)}, {"reason", x.reason}, {"work", work}});
  }
  nlohmann::json j = {{"applied", applied}, {"forced", e.forced}, {"seconds", e.seconds}, {"list", list}};
  if (!applied && !e.forced) j["not_applied_because"] = "the " + method + " solver simulates every effect";
  return j;
}

void print_effects(const solver::EffectAnalysis& e, bool applied, const std::string& method,
                   const solver::SolveStats& ss) {
  std::printf("  effects          analysed in %.3f s%s\n", e.seconds,
              e.forced   ? "; --force-effects: every effect simulated"
              : !applied ? ("; not applied: the " + method + " solver simulates every effect").c_str()
                         : "");
  for (const auto& x : e.effects) {
    std::string extra;
    if (applied && x.name == "occlusion" && !x.on)
      extra = " [" + std::to_string(ss.pairs_visibility_skipped) + " pairs without a ray or shaft]";
    if (applied && x.name == "unreachable_light" && !x.on)
      extra = " [" + std::to_string(ss.receiver_blocks_skipped) + " receiver blocks skipped]";
    std::printf("    %-17s %-3s %s%s\n", x.name.c_str(), x.on || (x.skippable && !applied) ? "on" : "off", x.reason.c_str(), extra.c_str());
  }
}

/// The `effects` entry "shadow boundaries and corners": on with --adaptive, with its work.
nlohmann::json shadow_boundaries_report(const pipeline::AdaptiveResult* r, double target) {
  nlohmann::json work = nlohmann::json::object();
  if (r) {
    std::size_t shadow = 0, gradient = 0, smooth = 0, small = 0, added = 0;
    std::uint64_t rays = 0;
    for (const auto& l : r->levels) {
      shadow += l.marks.shadow_boundary;
      gradient += l.marks.gradient;
      smooth += l.marks.smooth;
      small += l.marks.at_min_size;
      added += l.patches_after - l.patches_before;
      rays += l.rays;
    }
    work = {{"levels", r->levels.size()}, {"patches_split_shadow_boundary", shadow}, {"patches_split_gradient", gradient},
            {"patches_left_smooth", smooth}, {"patches_at_min_size", small}, {"patches_added", added}, {"rays", rays}};
  }
  char why[200];
  std::snprintf(why, sizeof why,
                r ? "--adaptive: receivers whose irradiance varies across them beyond %.3g of their group's absorbed "
                    "power are split (a-priori: from the emitters' direct light, then one solve)"
                  : "not asked for (--adaptive splits receivers at shadow boundaries and gradients; target %.3g)",
                target);
  return {{"name", "shadow_boundaries"}, {"on", r != nullptr}, {"reason", why}, {"work", work}};
}

nlohmann::json adaptive_report(const pipeline::AdaptiveResult& r, double target, const std::string& mode) {
  nlohmann::json levels = nlohmann::json::array();
  for (const auto& l : r.levels)
    levels.push_back({{"patches_before", l.patches_before}, {"patches_after", l.patches_after},
                      {"split_shadow_boundary", l.marks.shadow_boundary}, {"split_gradient", l.marks.gradient},
                      {"split_corner", l.marks.corner}, {"left_smooth", l.marks.smooth}, {"at_min_size", l.marks.at_min_size},
                      {"children", l.split.children}, {"rays", l.rays}, {"mark_s", l.mark_s},
                      {"solve_s", l.solve_s}, {"shots", l.shots}, {"direct", l.direct}});
  return {{"target", target}, {"mode", mode}, {"levels", levels}, {"stopped_smooth", r.stopped_smooth},
          {"seconds", r.seconds}};
}

void print_adaptive(const pipeline::AdaptiveResult& r, double target) {
  std::printf("  adaptive         target %.3g, %zu level%s%s\n", target, r.levels.size(), r.levels.size() == 1 ? "" : "s",
              r.stopped_smooth ? " (the last marked nothing: every group within the target)" : "");
  for (std::size_t k = 0; k < r.levels.size(); ++k) {
    const auto& l = r.levels[k];
    std::printf("    level %zu        %zu -> %zu patches%s: split %zu at shadow boundaries, %zu at gradients, %zu at "
                "concave edges; %zu left smooth, %zu at the smallest size (mark %.3f s, solve %.3f s)\n",
                k + 1, l.patches_before, l.patches_after, l.direct ? " (direct light)" : " (from a solve)",
                l.marks.shadow_boundary, l.marks.gradient, l.marks.corner, l.marks.smooth, l.marks.at_min_size, l.mark_s,
                l.solve_s);
  }
}

/// --faces-output, after the solve.
Status write_faces(const SolveArgs& a, const pipeline::PreparedScene& p, const solver::Solution& sol) {
  if (a.faces.empty()) return {};
  auto table = exporting::face_table(p.input, p.scene, sol);
  if (!table) return table.error();
  return exporting::write_face_table(a.faces, p.input, *table);
}

int run(const SolveArgs& given) {
  SolveArgs a = given;
  // --target-error: the cheapest measured setting within it replaces patch size, tolerance, shadows.
  std::optional<pipeline::AccuracyChoice> target;
  if (a.target_error > 0) {
    target = pipeline::choose_accuracy(a.target_error);
    a.tolerance = target->rule.tolerance;
    a.shadows = target->rule.shadows == solver::Shadows::Exact ? "exact" : "ray";
    if (!target->met)
      std::fprintf(stderr, "cellrad: warning: --target-error %.3g: %s\n", a.target_error, target->why.c_str());
  }
  std::optional<tbb::global_control> threads;
  if (a.scene.threads > 0) threads.emplace(tbb::global_control::max_allowed_parallelism, a.scene.threads);
  const fs::path scene_path(a.scene.scene);
  const fs::path vtp = a.vtp.empty() ? fs::path("out") / (scene_path.stem().string() + ".vtp") : fs::path(a.vtp);
  const fs::path report = a.report.empty() ? fs::path(vtp).replace_extension(".json") : fs::path(a.report);
  if (!a.faces.empty())
    if (auto f = exporting::table_format(a.faces, "--faces-output"); !f) return fail(f.error());

  Snapshots snapshots(vtp, a.snapshots, a.snapshot_every);
  auto popt = prepare_options(a.scene);
  if (!popt) return fail(popt.error());
  auto triage = a.triage.options();
  if (!triage) return fail(triage.error());
  popt->triage = *triage;
  popt->probe = blocked_options(a.blocked, a.tolerance, a.max_shots);  // auto probes with the run's masks
  if (target) {
    popt->patch_size = -1;
    popt->patch_divisions = target->rule.patch_divisions;
  }
  auto prepared = pipeline::prepare(scene_path, *popt);
  if (!prepared) return fail(prepared.error());
  auto& p = *prepared;  // --adaptive replaces p.scene with the refined scene
  warn_notes(p.notes);
  const auto& scene = p.scene;
  const auto input_warnings = print_input_warnings(p.input, a.scene.units);
  // Before the solve: no output may replace an input, a device or the other output.
  {
    std::vector<exporting::OutputTarget> outs{{vtp, "-o"}, {report, "--report"},
                                              {exporting::paraview_script_path(vtp), "-o (its ParaView script)"}};
    if (!a.faces.empty()) outs.push_back({a.faces, "--faces-output"});
    if (snapshots.enabled()) {
      outs.push_back({snapshots.file(1), "--snapshots"});
      outs.push_back({snapshots.pvd(), "--snapshots"});
    }
    if (auto st = prepare_outputs(outs, p.input.read_files); !st) return fail(st.error());
    if (auto st = check_extension(vtp, "-o", {".vtp"}); !st) return fail(st.error());
  }

  auto clock = std::chrono::steady_clock::now();
  auto lap = [&clock] {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - clock).count();
    clock = now;
    return s;
  };
  solver::SolveOptions so{
      .method = a.solver == "standard"  ? solver::Method::Standard
                : a.solver == "blocked" ? solver::Method::Blocked
                                        : solver::Method::Auto,
      .shooting = {.tolerance = a.tolerance, .max_shots = a.max_shots, .cache_mb = a.blocked.cache_mb,
                   .reuse_rays = !a.blocked.no_ray_reuse,
                   .shadows = a.shadows == "exact" ? solver::Shadows::Exact : solver::Shadows::Ray},
      .blocked = blocked_options(a.blocked, a.tolerance, a.max_shots)};
  so.blocked.shadows = so.shooting.shadows;
  const std::string method = solver::chosen_method(scene, so) == solver::Method::Blocked ? "blocked" : "standard";
  // What the scene calls for; the standard solver leaves out the rest (the blocked solver's
  // cells and masks are not analysed: it simulates every effect).
  auto effects = solver::analyse_effects(scene, {.force = a.force_effects});
  if (!effects) return fail(effects.error());
  const bool effects_applied = method == "standard" && !a.force_effects;
  const solver::SolveOptions so_unapplied = so;  // --adaptive: each level's scene is analysed anew
  if (method == "standard") solver::apply_effects(*effects, so.shooting);
  snapshots.set_context(p.input, scene, vtp_options(a, vtp, p, method));
  // Progress lines and snapshots between shots; SIGINT / SIGTERM stop the solve after its
  // current shot, and from here on never cut a write short.
  ProgressLine progress(a.progress, a.quiet, a.tolerance, a.max_shots);
  const std::atomic<int>& stop = install_stop_handlers();
  std::optional<Error> snapshot_error;
  double last_line_s = -1;
  solver::SolveMonitor monitor{.stop = &stop, .every_shots = a.snapshots};
  for (const double s : {progress.enabled() ? progress.interval_s() : 0.0, a.snapshot_every})
    if (s > 0) monitor.every_s = monitor.every_s > 0 ? std::min(monitor.every_s, s) : s;
  monitor.on_progress = [&](const solver::ShotProgress& pr, const std::function<Expected<solver::Solution>()>& state) {
    if (progress.enabled() && (last_line_s < 0 || pr.seconds - last_line_s >= progress.interval_s())) {
      progress.update(pr);
      last_line_s = pr.seconds;
    }
    if (!snapshot_error && snapshots.enabled() && snapshots.due(pr)) {
      auto now = state();
      const Status st = now ? snapshots.add(*now, pr.seconds) : Status(now.error());
      if (!st) snapshot_error = st.error();
    }
  };
  so.shooting.monitor = so.blocked.monitor = &monitor;
  std::optional<pipeline::AdaptiveResult> adaptive;
  Expected<solver::Solution> sol = solver::Solution{};
  if (a.adaptive) {
    // Each level: the effect analysis of its own scene (its per-patch reachability), then the solve.
    auto level_solve = [&](const partition::FrozenScene& s, double tolerance) -> Expected<solver::Solution> {
      auto e = solver::analyse_effects(s, {.force = a.force_effects});
      if (!e) return e.error();
      *effects = std::move(*e);
      solver::SolveOptions o = so_unapplied;
      if (tolerance > 0) o.shooting.tolerance = o.blocked.tolerance = tolerance;
      o.shooting.monitor = o.blocked.monitor = &monitor;
      if (method == "standard") solver::apply_effects(*effects, o.shooting);
      return solver::solve(s, o);
    };
    pipeline::RefineOptions ro{.target = a.adaptive_target,
                               .max_levels = a.adaptive_levels,
                               .mode = a.adaptive_mode == "resolve" ? pipeline::RefineMode::Resolve
                                                                    : pipeline::RefineMode::APriori,
                               .coarse_tolerance = a.adaptive_coarse_tolerance,
                               .corner_levels = a.adaptive_corner_levels};
    ro.variation.ray_visibility = a.shadows == "ray";
    ro.variation.shooters = a.adaptive_shooters;
    auto r = pipeline::solve_adaptive(p.input, p.scene, ro, level_solve);
    progress.finish();
    if (!r) return fail(r.error());
    p.scene = std::move(r->scene);
    sol = std::move(r->solution);
    adaptive = std::move(*r);
  } else {
    sol = solver::solve(scene, so);
    progress.finish();
  }
  if (!sol) return fail(sol.error());
  const double solve_s = lap();
  // The solve's own error estimate (pipeline/refine.h): from the strongest shooters evaluated at
  // every patch's corners and centroid (the adaptive solve's last marking already did it).
  std::optional<pipeline::Variation> own_variation;
  if (!adaptive) {
    auto v = pipeline::irradiance_variation(p.input, scene, *sol,
                                            {.shooters = a.adaptive_shooters, .ray_visibility = a.shadows == "ray"});
    if (!v) return fail(v.error());
    own_variation = std::move(*v);
  }
  const pipeline::Variation& variation = adaptive ? adaptive->variation : *own_variation;
  const auto estimate = pipeline::estimate_error(p.input, scene, *sol, variation);
  lap();  // the estimate is timed on its own (timings_s.error_estimate), outside `total`
  std::optional<solver::ResidualResult> residual;
  if (a.residual || a.residual_sample > 0) {
    auto r = solver::mean_residual(scene, *sol, {.sample = a.residual_sample});
    if (!r) return fail(r.error());
    residual = *r;
  }
  lap();  // the residual pass is reported on its own, outside `total`
  // The .vtp, its ParaView script, the face table and the report are replaced together or not
  // at all (export/atomic_file.h).
  exporting::OutputGroup outputs;
  if (auto st = exporting::write_vtp(vtp, p.input, scene, *sol, vtp_options(a, vtp, p, method)); !st) return fail(st.error());
  if (snapshots.enabled() && !snapshot_error)
    if (auto st = snapshots.finish(*sol); !st) snapshot_error = st.error();
  if (auto st = write_faces(a, p, *sol); !st) return fail(st.error());
  const double export_s = lap();

  nlohmann::json t = {{"load", p.load_s}, {"mesh", p.mesh_s}, {"partition", p.partition_s},
                      {"solve", solve_s}, {"export", export_s},
                      {"total", p.load_s + p.mesh_s + p.partition_s + solve_s + export_s}};
  const auto& ms = p.mesh;
  const auto& ss = sol->stats;
  nlohmann::json j;
  j["input"] = scene_path.string();
  j["input_faces"] = p.input.face_count();
  j["units"] = a.scene.units.units;
  j["scale_m_per_unit"] = a.scene.units.metres_per_unit();
  j["input_warnings"] = input_warnings;
  j["patches"] = scene.size();
  j["patches_estimated"] = p.estimated_patches;  // before meshing, from which the size checks decide
  j["patch_size_m"] = ms.patch_size_m;
  j["shots"] = sol->shots;
  j["converged"] = sol->converged;
  if (sol->stopped) j["stopped_by"] = signal_name(stop.load());
  j["tolerance"] = a.tolerance;
  j["unshot_fraction"] = sol->unshot_fraction;
  j["bands"] = sol->bands;
  j["solver"] = method;
  if (method == "blocked") {
    j["visibility"] = a.blocked.visibility;
    if (a.blocked.visibility == "masks") {
      j["mask_res"] = a.blocked.mask_res;
      j["mask_kind"] = a.blocked.mask_kind;
      j["mask_refine"] = a.blocked.mask_kind == "portal" && !a.blocked.mask_no_refine;
    }
  }
  j["shadows"] = a.shadows;
  if (a.shadows == "exact")
    j["shadow_stats"] = {{"pairs_empty_shaft", ss.shadow_empty_shaft}, {"pairs_unoccluded", ss.shadow_unoccluded},
                         {"pairs_covered", ss.shadow_covered}, {"pairs_partial", ss.shadow_partial},
                         {"candidate_occluders", ss.shadow_occluders},
                         // thread-seconds by stage: group shafts, then each pair's test and clip by outcome
                         {"time_s", {{"group_shafts", ss.shadow_group_s}, {"empty_shaft", ss.shadow_empty_s},
                                     {"unoccluded", ss.shadow_unoccluded_s}, {"covered", ss.shadow_covered_s},
                                     {"partial", ss.shadow_partial_s}}}};
  j["threads"] = a.scene.threads > 0 ? a.scene.threads : tbb::info::default_concurrency();
  j["effects"] = effects_report(*effects, effects_applied, method, ss);
  j["effects"]["list"].push_back(shadow_boundaries_report(adaptive ? &*adaptive : nullptr, a.adaptive_target));
  if (adaptive) j["adaptive"] = adaptive_report(*adaptive, a.adaptive_target, a.adaptive_mode);
  j["error_estimate"] = {{"total", estimate.total}, {"worst_group", estimate.worst_group},
                         {"convergence", estimate.convergence}, {"discretisation", estimate.discretisation},
                         {"visibility", estimate.visibility}, {"shooters_evaluated", variation.shooters},
                         {"rays", variation.rays},
                         {"what", "relative error of a group's absorbed power, largest over groups: a bound on the unshot power "
                                  "that can still reach the group + "
                                  "the irradiance of the strongest shooters varying across patches (corner samples "
                                  "against the centroid) + (ray shadows) pairs whose samples disagree in visibility"}};
  if (target)
    j["target_error"] = {{"target", a.target_error}, {"met_by_a_rule", target->met},
                         {"expected_error", target->rule.expected_error},
                         {"patch_divisions", target->rule.patch_divisions}, {"tolerance", target->rule.tolerance},
                         {"shadows", a.shadows}, {"why", target->why}};
  j.update(partition_report(p));
  j["timings_s"] = t;
  j["timings_s"]["solve_build_interactions"] = ss.build_s;
  j["timings_s"]["solve_shoot"] = ss.shoot_s;
  j["timings_s"]["effects"] = effects->seconds;
  j["timings_s"]["error_estimate"] = variation.seconds + estimate.seconds;
  if (residual) {
    j["timings_s"]["residual"] = residual->seconds;
    j["mean_residual"] = residual->mean_residual;
    j["residual_pairs"] = residual->pairs;
    j["residual_sampled_patches"] = residual->sampled;
    j["residual_standard_error"] = residual->standard_error;
  }
  j["energy_W"] = {{"emitted", sol->energy.emitted}, {"absorbed", sol->energy.absorbed},
                   {"escaped", sol->energy.escaped}, {"unshot", sol->energy.unshot},
                   {"in_flight", sol->energy.in_flight}, {"imbalance", sol->energy.imbalance()}};
  j["solver_stats"] = {{"interaction_lists", ss.interaction_lists}, {"pairs_tested", ss.pairs_tested},
                       {"rays", ss.rays}, {"rays_reused", ss.rays_reused}, {"interactions", ss.interactions},
                       {"receiver_updates", ss.receiver_updates},
                       {"pairs_visibility_skipped", ss.pairs_visibility_skipped},
                       {"receiver_blocks_skipped", ss.receiver_blocks_skipped},
                       {"pairs_below_ray_resolution", ss.pairs_below_ray_resolution}};
  j["row_cache"] = {{"budget_MiB", a.blocked.cache_mb < 0 ? solver::default_cache_mb() : a.blocked.cache_mb},
                    {"hits", ss.cache_hits}, {"misses", ss.cache_misses}, {"bytes", ss.cache_bytes}, {"pair_table_bytes", ss.pair_table_bytes},
                    {"rows_not_stored", ss.cache_rows_unstored}};
  j["peak_rss_MiB"] = peak_rss_mib();
  if (method == "blocked")
    j["blocked_stats"] = {{"copies_forwarded", ss.copies_forwarded}, {"copies_stopped_by_empty_mask", ss.copies_stopped},
                          {"copies_left_scene", ss.copies_left_scene}, {"copies_processed", ss.copies_processed},
                          {"copy_cache_hits", ss.copy_cache_hits}, {"mask_rays", ss.mask_rays},
                          {"mask_regions", ss.mask_regions}, {"mask_region_vertices_max", ss.mask_region_vertices_max},
                          {"mask_region_vertices_mean", ss.mask_regions ? double(ss.mask_region_vertices) / double(ss.mask_regions) : 0.0},
                          {"mask_regions_capped", ss.mask_regions_capped}};
  // Blocked: each cell's memory at the end (its rows within its share of --cache-mb).
  std::uint64_t cell_max = 0, cell_sum = 0;
  if (!sol->cells.empty()) {
    j["cells"] = nlohmann::json::array();
    for (const auto& c : sol->cells) {
      const std::uint64_t total = c.geometry + c.rows + c.pair_table + c.masks;
      cell_max = std::max(cell_max, total);
      cell_sum += total;
      j["cells"].push_back({{"patches", c.patches},
                            {"rows_dropped", c.rows_dropped},
                            {"memory_bytes", {{"geometry", c.geometry}, {"rows", c.rows}, {"rows_peak", c.rows_peak},
                                              {"row_share", c.row_share}, {"pair_table", c.pair_table},
                                              {"masks", c.masks}, {"total", total}}}});
    }
  }
  j["warnings"] = {{"dropped_degenerate_faces", ms.dropped_degenerate},
                   {"dropped_self_intersecting_faces", ms.dropped_self_intersecting},
                   {"non_planar_faces_triangulated", ms.non_planar_triangulated},
                   {"non_convex_faces_split", ms.non_convex_split},
                   {"dropped_degenerate_patches", p.freeze.dropped_degenerate}};
  const std::string finding_line = findings_summary(p.findings, popt->triage, j["findings"]);
  j["outputs"] = {{"vtp", vtp.string()}, {"report", report.string()},
                  {"paraview_script", exporting::paraview_script_path(vtp).string()}};
  if (!a.faces.empty()) j["outputs"]["faces"] = a.faces;
  if (snapshots.enabled()) {
    j["outputs"]["pvd"] = snapshots.pvd().string();
    j["outputs"]["snapshots"] = snapshots.count();
  }
  if (auto st = exporting::write_text_atomically(report, j.dump(2) + "\n"); !st) return fail(st.error());
  if (auto st = outputs.commit(); !st) return fail(st.error());

  if (!a.quiet) {
    std::printf("cellrad solve: %s\n", scene_path.c_str());
    std::printf("  input faces      %zu  (dropped degenerate %zu, self-intersecting %zu)\n",
                p.input.face_count(), ms.dropped_degenerate, ms.dropped_self_intersecting);
    std::printf("  findings         %s\n", finding_line.c_str());
    std::printf("  patches          %zu  (patch size %.4g m, %d band%s)\n", scene.size(),
                ms.patch_size_m, sol->bands, sol->bands == 1 ? "" : "s");
    std::printf("  cells            %zu  (grid %dx%dx%d, %zu faces clipped)\n", scene.cells.size(),
                scene.grid[0], scene.grid[1], scene.grid[2], p.clip.clipped_faces);
    if (p.auto_choice) std::printf("  partitions auto  %s\n", p.auto_choice->reasoning.c_str());
    std::printf("  shots            %lld  (%s, unshot fraction %.3e, tolerance %.1e)\n",
                static_cast<long long>(sol->shots), sol->converged ? "converged" : "NOT converged",
                sol->unshot_fraction, a.tolerance);
    std::printf("  solver           %s%s\n", method.c_str(),
                method == "blocked" ? (" (" + a.blocked.describe() + ")").c_str() : "");
    print_effects(*effects, effects_applied, method, ss);
    if (adaptive) print_adaptive(*adaptive, a.adaptive_target);
    std::printf("  error estimate   %.2e worst group power (%s): unshot reach %.1e + discretisation %.1e + visibility %.1e\n",
                estimate.total, estimate.worst_group.c_str(), estimate.convergence, estimate.discretisation,
                estimate.visibility);
    if (target)
      std::printf("  target error     %.3g: %s; expected worst group power error %.2g\n", a.target_error,
                  target->why.c_str(), target->rule.expected_error);
    std::printf("  energy [W]       emitted %.6g  absorbed %.6g  escaped %.6g  unshot %.6g  in flight %.3g\n",
                sol->energy.emitted, sol->energy.absorbed, sol->energy.escaped, sol->energy.unshot, sol->energy.in_flight);
    if (method == "blocked")
      std::printf("  copies           %llu forwarded, %llu stopped by empty masks, %llu left the scene\n",
                  static_cast<unsigned long long>(ss.copies_forwarded), static_cast<unsigned long long>(ss.copies_stopped),
                  static_cast<unsigned long long>(ss.copies_left_scene));
    if (method == "blocked" && ss.mask_regions > 0)
      std::printf("  polygon regions  %llu sent, vertices mean %.1f max %llu, %llu capped\n",
                  static_cast<unsigned long long>(ss.mask_regions), double(ss.mask_region_vertices) / double(ss.mask_regions),
                  static_cast<unsigned long long>(ss.mask_region_vertices_max),
                  static_cast<unsigned long long>(ss.mask_regions_capped));
    if (!sol->cells.empty())
      std::printf("  cell memory      max %.2f MiB, sum %.2f MiB over %zu cells (geometry, rows, pair tables, masks)\n",
                  double(cell_max) / (1024.0 * 1024.0), double(cell_sum) / (1024.0 * 1024.0), sol->cells.size());
    if (a.shadows == "exact")
      std::printf("  exact shadows    pairs: %llu empty shaft, %llu unoccluded, %llu covered, %llu partial\n",
                  static_cast<unsigned long long>(ss.shadow_empty_shaft), static_cast<unsigned long long>(ss.shadow_unoccluded),
                  static_cast<unsigned long long>(ss.shadow_covered), static_cast<unsigned long long>(ss.shadow_partial));
    if (a.shadows == "exact")
      std::printf("  shadow time [s]  group shafts %.3f, per pair: empty %.3f, unoccluded %.3f, covered %.3f, partial %.3f\n",
                  ss.shadow_group_s, ss.shadow_empty_s, ss.shadow_unoccluded_s, ss.shadow_covered_s, ss.shadow_partial_s);
    if (residual && residual->sampled < scene.size())
      std::printf("  mean residual    %.6g +- %.2g (standard error; %zu of %zu patches sampled, %.3f s)\n",
                  residual->mean_residual, residual->standard_error, residual->sampled, scene.size(), residual->seconds);
    else if (residual)
      std::printf("  mean residual    %.6g  (%.3f s)\n", residual->mean_residual, residual->seconds);
    std::printf("  row cache        %llu hits, %llu misses, %.1f MiB; peak RSS %.1f MiB\n",
                static_cast<unsigned long long>(ss.cache_hits), static_cast<unsigned long long>(ss.cache_misses),
                double(ss.cache_bytes) / (1024.0 * 1024.0), peak_rss_mib());
    std::printf("  rays             %llu cast, %llu answered by the reverse pair's  (interaction lists %llu)\n",
                static_cast<unsigned long long>(ss.rays), static_cast<unsigned long long>(ss.rays_reused),
                static_cast<unsigned long long>(ss.interaction_lists));
    std::printf("  time [s]         load %.3f  mesh %.3f  partition %.3f  solve %.3f  export %.3f  total %.3f\n",
                p.load_s, p.mesh_s, p.partition_s, solve_s, export_s, t["total"].get<double>());
    std::printf("  wrote            %s\n                   %s\n", vtp.c_str(), report.c_str());
    const auto script = exporting::paraview_script_path(vtp);
    std::printf("                   %s  (pvpython %s, or paraview --script=%s)\n", script.c_str(), script.c_str(),
                script.c_str());
    if (!a.faces.empty()) std::printf("                   %s\n", a.faces.c_str());
  }
  if (sol->stopped)
    std::fprintf(stderr,
                 "cellrad: stopped by %s after %lld shots (unshot fraction %.3e): wrote the state so far, marked "
                 "converged: false\n",
                 signal_name(stop.load()).c_str(), static_cast<long long>(sol->shots), sol->unshot_fraction);
  else if (!sol->converged)
    std::fprintf(stderr, "cellrad: warning: stopped at --max-shots before reaching the tolerance\n");
  if (ss.pairs_below_ray_resolution > 0)
    std::fprintf(stderr,
                 "cellrad: warning: %llu facing patch pairs are closer than the ray caster resolves (gap below "
                 "%.1e of the scene's size); their visibility is unreliable: use --shadows exact\n",
                 static_cast<unsigned long long>(ss.pairs_below_ray_resolution),
                 tol::kRayResolutionRel / tol::kRayOffsetGapFraction);
  if (snapshot_error) return fail(*snapshot_error);
  // A stop signal (even one that came after the last shot) ends with the shell's 128 + N.
  if (const int sig = stop.load(); sig != 0) return stop_exit_code(sig);
  return kExitOk;
}

}  // namespace

Command add_solve(CLI::App& app) {
  auto args = std::make_shared<SolveArgs>();
  auto* sub = app.add_subcommand("solve", "mesh a scene into patches, solve radiosity, write .vtp and .json");
  add_scene_options(*sub, args->scene);
  sub->add_option("-o,--output", args->vtp, "VTK PolyData output (default: out/<scene>.vtp)");
  sub->add_option("--report", args->report, "JSON report (default: the output path with .json)");
  sub->add_option("--tolerance", args->tolerance, "stop when unshot / emitted power < this")
      ->default_val(1e-3)->check(finite_in(0, 1, true));
  sub->add_option("--max-shots", args->max_shots, "stop after this many shots")
      ->default_val(10'000'000)->check(CLI::PositiveNumber);
  sub->add_option("--solver", args->solver, "standard (paper Fig. 1) or blocked (Fig. 3; default when there is more than one cell)")
      ->check(CLI::IsMember({"standard", "blocked"}));
  sub->add_option("--shadows", args->shadows,
                  "ray: one centroid ray per pair (V in {0,1}); exact: occluders clipped out of the shooter as "
                  "seen from each receiver centroid (standard solver, or blocked with --visibility exact)")
      ->default_val("ray")->check(CLI::IsMember({"ray", "exact"}));
  add_blocked_options(*sub, args->blocked);
  sub->add_flag("--residual", args->residual, "also compute the mean residual error (O(N^2); reported outside total)");
  sub->add_option("--residual-sample", args->residual_sample,
                  "the mean residual over K patches drawn at random (fixed seed: the same patches for any solver "
                  "on the same scene and grid), O(K N), with its standard error; K >= the patch count = --residual")
      ->check(CLI::PositiveNumber);
  auto* target = sub->add_option("--target-error", args->target_error,
                                 "pick patch size, tolerance and shadows: the cheapest setting whose worst group power "
                                 "error stayed within E in the sweeps (docs/accuracy.md); prints which, why and the "
                                 "error to expect")
                     ->check(finite_in(1e-9, 1));
  for (const char* o : {"--patch-size", "--tolerance", "--shadows"}) target->excludes(o);
  sub->add_flag("--force-effects", args->force_effects,
                "simulate every effect (occlusion, interreflection, unreachable patches) even where the effect "
                "analysis finds the scene does not call for it; the analysis is still printed and reported");
  add_triage_options(*sub, args->triage, "triage: ");
  sub->add_flag("-q,--quiet", args->quiet, "no summary on stdout, no progress on stderr");
  sub->add_option("--crease-angle", args->crease_angle,
                  "point data: average over cells sharing a vertex only where their normals differ by less than "
                  "this (degrees) and their material is one; 0: flat, each cell its own points")
      ->default_val(exporting::tol::kCreaseAngleDeg)->check(finite_in(0, 180));
  sub->add_option("--faces-output", args->faces,
                  "per input face and per group: area-weighted radiosity and irradiance (W/m²), absorbed power (W), "
                  "area, names; F.csv or F.vtp (the extension picks the format)");
  sub->add_option("--snapshots", args->snapshots,
                  "every N shots, write OUT_0001.vtp ... beside the output and OUT.pvd listing them (time = shots); "
                  "the last is the final result")
      ->check(CLI::PositiveNumber);
  sub->add_option("--snapshot-every", args->snapshot_every, "also (or instead) a snapshot every S seconds of solving")
      ->check(finite_in(0.001, 1e9));
  add_progress_options(*sub, args->progress);
  auto* adaptive = sub->add_flag(
      "--adaptive", args->adaptive,
      "split receivers where the shot irradiance (with visibility) varies across the patch, corners against "
      "centroid, beyond --adaptive-target (shadow boundaries, corners); see --adaptive-mode");
  adaptive->excludes(sub->get_option("--snapshots"));
  adaptive->excludes(sub->get_option("--snapshot-every"));
  sub->add_option("--adaptive-target", args->adaptive_target,
                  "per group: the estimated discretisation error left unsplit, relative to its absorbed power")
      ->default_val(args->adaptive_target)->check(finite_in(1e-6, 1))->needs(adaptive);
  sub->add_option("--adaptive-levels", args->adaptive_levels, "refinement levels (resolve: each followed by a solve; a-priori: direct-light markings before the one solve)")
      ->default_val(args->adaptive_levels)->check(CLI::Range(1, 8))->needs(adaptive);
  sub->add_option("--adaptive-mode", args->adaptive_mode,
                  "a-priori: mark --adaptive-levels times from the emitters' direct light alone, then solve once; "
                  "resolve: solve, mark from the solution, split, solve again, per level")
      ->default_val(args->adaptive_mode)->check(CLI::IsMember({"a-priori", "resolve"}))->needs(adaptive);
  sub->add_option("--adaptive-coarse-tolerance", args->adaptive_coarse_tolerance,
                  "a-priori: first solve the unrefined mesh to this tolerance and mark from it (interreflection "
                  "gradients), before the direct-light levels; 0: no such solve")
      ->default_val(args->adaptive_coarse_tolerance)->check(finite_in(0, 1, true))->needs(adaptive);
  sub->add_option("--adaptive-corner-levels", args->adaptive_corner_levels,
                  "a-priori: the first N direct-light levels also split every patch at a concave edge (wall-floor, "
                  "block-floor lines), at most --adaptive-levels")
      ->default_val(args->adaptive_corner_levels)->check(CLI::Range(0, 8))->needs(adaptive);
  sub->add_option("--estimate-shooters", args->adaptive_shooters,
                  "the strongest patches (radiosity power) evaluated at every patch's corners and centroid, for the "
                  "error estimate and --adaptive's marking")
      ->default_val(pipeline::VariationOptions{}.shooters)->check(CLI::Range(1, 100000));
  return {sub, [args] { return run(*args); }};
}

}  // namespace cellrad::app
