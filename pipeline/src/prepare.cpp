#include <cellrad/pipeline/prepare.h>

#include <cellrad/meshing/scene_reader.h>
#include <cellrad/core/quote.h>
#include <cellrad/solver/footprint.h>
#include <cellrad/solver/blocked.h>
#include <cellrad/solver/progressive.h>

#include <chrono>
#include <cmath>
#include <iomanip>
#include <sstream>

namespace cellrad::pipeline {
namespace {
double since(std::chrono::steady_clock::time_point& t) {
  const auto now = std::chrono::steady_clock::now();
  const double s = std::chrono::duration<double>(now - t).count();
  t = now;
  return s;
}
}  // namespace

Expected<std::vector<std::string>> size_check(double patches, double patch_size_m, double memory_bytes) {
  const double need = patches * double(solver::bytes_per_patch(4.0));
  if (!(patches <= kMaxPatches) || !(need <= memory_bytes))
    return bad_input("", 0, "--patch-size " + short_number(patch_size_m) + " m would make about " + short_number(patches) +
                                " patches (" + short_number(need / (1 << 20)) + " MiB of patch data; this process may use " +
                                short_number(memory_bytes / (1 << 20)) + " MiB, and at most 2^31 patches): use a larger --patch-size");
  std::vector<std::string> notes;
  if (patches > kLargePatchCount)
    notes.push_back("about " + short_number(patches) + " patches (--patch-size " + short_number(patch_size_m) +
                    " m): the solve is O(N^2) in time and in its row cache; expect a long run");
  return notes;
}

Expected<PreparedScene> prepare(const std::filesystem::path& path, const PrepareOptions& opt) {
  PreparedScene out;
  auto t = std::chrono::steady_clock::now();
  auto input = meshing::read_scene(
      path, {.require_emitter = opt.require_emitter, .scale = opt.scale, .scale_divisor = opt.scale_divisor, .confine = opt.confine});
  if (!input) return input.error();
  out.input = std::move(input.value());
  out.load_s = since(t);

  if (!std::isfinite(opt.patch_size)) return bad_input("", 0, "--patch-size must be a finite number");
  auto pieces = meshing::convex_pieces(out.input, opt.triage);
  if (!pieces) return pieces.error();
  const auto box = meshing::face_bounds(out.input);
  const double L = opt.patch_size >= 0       ? opt.patch_size
                   : opt.patch_divisions > 0 ? box.diagonal() / opt.patch_divisions
                                             : meshing::default_patch_size(out.input);
  double mesh_s = since(t);

  // Before anything is allocated: how many patches, and whether their frozen arrays fit the
  // memory this process may use (`--patch-size 1e-9` used to allocate until std::bad_alloc).
  out.estimated_patches = meshing::estimate_patch_count(pieces->patches, L);
  auto notes = size_check(out.estimated_patches, L, solver::memory_limit_bytes());
  if (!notes) return notes.error();
  out.notes = std::move(*notes);

  partition::Grid grid;
  if (!opt.grid.empty()) {
    auto g = partition::grid_from_string(box, opt.grid);
    if (!g) return g.error();
    grid = *g;
  } else if (opt.partitions == 0) {
    // Auto needs the patch count: mesh once without cuts to count (cheap next to the solve).
    const auto probe = meshing::mesh_pieces(pieces->patches, L);
    const double corners = double(probe.patches.indices.size()) / double(std::max<std::size_t>(1, probe.patches.size()));
    out.auto_choice = partition::auto_partitions(probe.patches.size(), solver::bytes_per_patch(corners));
    grid = partition::grid_for(box, out.auto_choice->partitions);
  } else if (opt.partitions >= 1) {
    grid = partition::grid_for(box, opt.partitions);
  } else {
    return bad_input("", 0, "--partitions must be >= 1 or 'auto'");
  }
  grid.box = box;
  double part_s = 0;
  // Clip into the grid's cells, mesh each piece, freeze (again, when auto's probe drops the grid).
  auto cut = [&](const partition::Grid& g) -> Status {
    auto clipped = partition::clip_to_grid(pieces->patches, g, box.diagonal());
    out.clip = clipped.stats;
    part_s += since(t);
    auto meshed = meshing::mesh_pieces(clipped.pieces, L, pieces->stats);
    out.mesh = meshed.stats;
    mesh_s += since(t);
    // Each patch lies in the cell of the piece it was meshed from.
    std::vector<std::uint32_t> patch_cell(meshed.patches.size());
    for (std::size_t k = 0; k < patch_cell.size(); ++k) patch_cell[k] = clipped.cell[meshed.patches.piece[k]];
    auto frozen = partition::freeze(out.input, meshed.patches, patch_cell, g);
    if (!frozen) return frozen.error();
    out.scene = std::move(frozen->scene);
    out.freeze = frozen->stats;
    part_s += since(t);
    return {};
  };
  if (auto st = cut(grid); !st) return st.error();
  if (out.auto_choice && out.scene.cells.size() > 1) {
    // The L2 rule sized the cells; whether blocking pays is what the first shots say.
    AutoProbe pr;
    pr.partitions = static_cast<int>(out.scene.cells.size());
    const auto t0 = std::chrono::steady_clock::now();
    solver::BlockedOptions probe = opt.probe;
    probe.tolerance = 0;
    probe.max_shots = kAutoProbeShots;
    probe.monitor = nullptr;
    auto sol = solver::solve_blocked(out.scene, probe);
    if (!sol) return sol.error();
    pr.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    pr.shots = sol->shots;
    pr.copies_processed = sol->stats.copies_processed;
    pr.copies_stopped = sol->stats.copies_stopped;
    pr.blocked = pr.copies_processed > 0 &&
                 double(pr.copies_stopped) >= kAutoStoppedFraction * double(pr.copies_processed);
    std::ostringstream why;
    why << "; probe: the first " << pr.shots << " blocked shots on those " << pr.partitions << " cells: "
        << pr.copies_stopped << " of " << pr.copies_processed << " copies stopped by empty masks ("
        << std::fixed << std::setprecision(1)
        << (pr.copies_processed ? 100.0 * double(pr.copies_stopped) / double(pr.copies_processed) : 0.0) << " %), "
        << std::defaultfloat
        << (pr.blocked ? "at least " : "below ") << std::lround(100 * kAutoStoppedFraction) << " % -> "
        << (pr.blocked ? "blocked solver on P = " + std::to_string(pr.partitions)
                       : std::string("standard solver (P = 1): walls between the cells would save little"));
    out.auto_choice->reasoning += why.str();
    t = std::chrono::steady_clock::now();  // the probe is timed on its own (AutoProbe::seconds)
    if (!pr.blocked) {
      out.auto_choice->partitions = 1;
      grid = partition::grid_for(box, 1);
      grid.box = box;
      if (auto st = cut(grid); !st) return st.error();
    }
    out.auto_probe = pr;
  }
  out.findings = std::move(pieces->findings);
  out.mesh_s = mesh_s;
  out.partition_s = part_s;
  return out;
}

}  // namespace cellrad::pipeline
