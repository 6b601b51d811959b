#include "commands.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace cellrad::app {

namespace {
std::string& typed_command() {
  static std::string line;
  return line;
}
}  // namespace

void set_command_line(int argc, char** argv) {
  auto& line = typed_command();
  line.clear();
  for (int k = 0; k < argc; ++k) {
    const std::string arg = argv[k];
    const bool quote = arg.empty() || arg.find_first_of(" \t'\"$\\") != std::string::npos;
    std::string quoted = "'";
    for (char c : arg) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
    line += (k ? " " : "") + (quote ? quoted + "'" : arg);
  }
}

const std::string& command_line() { return typed_command(); }

int fail(const Error& e) {
  std::cerr << "cellrad: error: " << e.to_string() << "\n";
  return e.kind == ErrorKind::BadInput ? kExitBadInput : kExitFailure;
}

Status check_extension(const std::filesystem::path& path, const std::string& option,
                       std::initializer_list<const char*> accepted) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  std::string list;
  for (const char* a : accepted) {
    if (ext == a) return {};
    list += (list.empty() ? "" : ", ") + std::string(a);
  }
  return bad_input(path.string(), 0,
                   option + ": the extension decides the format; '" + (ext.empty() ? std::string("(none)") : ext) +
                       "' is not one cellrad writes here (accepted: " + list + ")");
}

Status prepare_outputs(std::span<const exporting::OutputTarget> outputs, std::span<const std::string> inputs) {
  for (const auto& o : outputs) {
    const auto dir = o.path.parent_path();
    std::error_code ec;
    if (dir.empty() || std::filesystem::exists(dir, ec)) continue;
    std::filesystem::create_directories(dir, ec);
    if (ec) return bad_input(o.path.string(), 0, o.option + ": cannot create the folder " + dir.string() + ": " + ec.message());
    std::cerr << "cellrad: note: created the folder " << dir.string() << " for " << o.option << "\n";
  }
  return exporting::check_output_targets(outputs, inputs);
}

void warn_notes(const std::vector<std::string>& notes) {
  for (const auto& n : notes) std::cerr << "cellrad: warning: " << n << "\n";
}

CLI::Validator finite_in(double lo, double hi, bool hi_open) {
  return CLI::Validator(
      [lo, hi, hi_open](std::string& text) -> std::string {
        double v = 0;
        try {
          std::size_t used = 0;
          v = std::stod(text, &used);
          if (used != text.size()) return "'" + text + "' is not a number";
        } catch (const std::out_of_range&) {
          return "'" + text + "' is beyond the range of a double (subnormal or overflowing)";
        } catch (const std::exception&) {
          return "'" + text + "' is not a number";
        }
        if (!std::isfinite(v)) return "'" + text + "' is not a finite number";
        if (v < lo || v > hi || (hi_open && v == hi)) {
          std::ostringstream m;
          m.precision(6);
          m << text << " is outside [" << lo << ", " << hi << (hi_open ? ")" : "]");
          return m.str();
        }
        return {};
      },
      "FINITE");
}

void UnitArgs::apply(double& scale_out, double& divisor_out) const {
  scale_out = scale;
  divisor_out = units == "mm" ? 1000 : units == "cm" ? 100 : 1;
  if (units == "in") scale_out = scale * 0.0254;  // the international inch, exactly 25.4 mm
}

double UnitArgs::metres_per_unit() const {
  double s = 1, d = 1;
  apply(s, d);
  return s / d;
}

void add_unit_options(CLI::App& sub, UnitArgs& a) {
  sub.add_option("--units", a.units, "unit of the scene's coordinates: mm, cm, m or in (converted to metres at read time)")
      ->default_val("m")->check(CLI::IsMember({"mm", "cm", "m", "in"}));
  sub.add_option("--scale", a.scale, "multiply every coordinate by S at read time (after --units)")
      ->default_val(1)->check(finite_in(1e-12, 1e12));
  sub.add_flag("--confine", a.confine,
               "refuse any file the scene names (mtllib, a JSON scene's meshes) that resolves outside the scene's folder "
               "(symbolic links and .. followed): for running cellrad on scenes from others");
}

std::vector<std::string> print_input_warnings(const meshing::InputScene& scene, const UnitArgs& units) {
  std::vector<std::string> all = scene.warnings;
  if (units.units == "m" && units.scale == 1)
    if (auto u = meshing::units_warning(scene); !u.empty()) all.push_back(u);
  for (const auto& w : all) std::cerr << "cellrad: warning: " << w << "\n";
  return all;
}

void add_scene_options(CLI::App& sub, SceneArgs& a) {
  sub.add_option("scene", a.scene, "scene: OBJ (+MTL: Kd = reflectance, Ke = emission W/m²), OFF, PLY, STL, or a JSON scene file")
      ->required();
  sub.add_option("--patch-size", a.patch_size,
                 "longest patch edge in metres; 0 keeps input faces whole (default: bbox diagonal / 40)")
      ->check(finite_in(0, 1e12));
  sub.add_option("--partitions", a.partitions,
                 "P equal cells (P >= 1), or 'auto': cells sized so one cell's solver data fills half the L2 cache, kept (blocked solver) only if the first 200 blocked shots see empty masks stop at least half the copies, else one cell (standard solver)")
      ->default_val("1");
  sub.add_option("--grid", a.grid, "cells per axis as PXxPYxPZ (overrides --partitions)");
  sub.add_option("--threads", a.threads, "worker threads (default 0: all cores)")
      ->default_val(0)->check(CLI::NonNegativeNumber);
  add_unit_options(sub, a.units);
}

void add_triage_options(CLI::App& sub, TriageArgs& a, const std::string& prefix) {
  std::string kinds;
  for (int k = 0; k < meshing::kFindingKinds; ++k)
    kinds += (k ? ", " : "") + std::string(meshing::name(static_cast<meshing::FindingKind>(k)));
  sub.add_option("--policy", a.policies, prefix + "kind=repair|skip|warn|error, repeatable; kinds: " + kinds)
      ->allow_extra_args(false)
      ->take_all()
      ->check(CLI::Validator(
          [](std::string& v) -> std::string {  // at parse time, so a bad policy is a usage error
            meshing::TriageOptions scratch;
            auto st = scratch.set(v);
            return st ? std::string() : st.error().message;
          },
          "KIND=ACTION"));
  sub.add_flag("--fix-orientation", a.fix_orientation,
               prefix + "flip faces whose normal points away from the rest of a closed shell");
}

Expected<meshing::TriageOptions> TriageArgs::options() const {
  meshing::TriageOptions opt;
  for (const auto& p : policies)
    if (auto st = opt.set(p); !st) return st.error();
  if (fix_orientation) opt.policy[static_cast<int>(meshing::FindingKind::FlippedNormal)] = meshing::Policy::Repair;
  return opt;
}

std::string findings_summary(const std::vector<meshing::Finding>& findings, const meshing::TriageOptions& triage,
                             nlohmann::json& by_kind) {
  std::array<std::array<std::size_t, 4>, meshing::kFindingKinds> by{};
  for (const auto& f : findings) ++by[static_cast<int>(f.kind)][static_cast<int>(f.action)];
  by_kind = nlohmann::json::object();
  std::string line;
  for (int k = 0; k < meshing::kFindingKinds; ++k) {
    std::size_t total = 0;
    for (int act = 0; act < 4; ++act) total += by[k][act];
    if (total == 0) continue;
    const auto kind = static_cast<meshing::FindingKind>(k);
    auto& e = by_kind[std::string(meshing::name(kind))] = {{"found", total}};
    for (int act = 0; act < 4; ++act)
      if (by[k][act] > 0) e[std::string(meshing::action_name(static_cast<meshing::Policy>(act)))] = by[k][act];
    line += (line.empty() ? "" : ", ") + std::string(meshing::name(kind)) + " " + std::to_string(total) + " (" +
            std::string(meshing::action_name(triage[kind])) + ")";
  }
  return line.empty() ? "none" : line + "; details: cellrad check";
}

void add_blocked_options(CLI::App& sub, BlockedArgs& a) {
  sub.add_option("--visibility", a.visibility, "blocked solver: masks (cell-local, the paper's) or exact (global rays)")
      ->default_val("masks")->check(CLI::IsMember({"masks", "exact"}));
  sub.add_option("--mask-res", a.mask_res, "blocked solver: R x R texels per mask")
      ->default_val(8)->check(CLI::Range(2, 1024));
  sub.add_option("--mask-kind", a.mask_kind,
                 "blocked solver: polygon (the exact open region of the cell face crossed, as polygons; lossless up to named tolerances, docs/paper-reproduction.md; --mask-res unused), portal (R x R texels on the face crossed) or octahedral (one R x R map of the sphere)")
      ->default_val("polygon")->check(CLI::IsMember({"portal", "octahedral", "polygon"}));
  sub.add_flag("--no-mask-refine", a.mask_no_refine,
               "portal masks: do not refine texels on a mask edge into 8x8 sub-texels");
  sub.add_option("--cache-mb", a.cache_mb, "row cache budget in MiB (default: a quarter of the memory this process may use: the least of RAM, ulimit -v and its cgroup's limit)")
      ->check(finite_in(0, 1e9));
  sub.add_flag("--no-ray-reuse", a.no_ray_reuse,
               "cast a ray for both directions of every pair (default: the reverse pair re-uses it)");
}

solver::BlockedOptions blocked_options(const BlockedArgs& a, double tolerance, std::int64_t max_shots) {
  return {.tolerance = tolerance,
          .max_shots = max_shots,
          .mask_res = a.mask_res,
          .visibility = a.visibility == "exact" ? solver::CellVisibility::Exact : solver::CellVisibility::Masks,
          .mask_kind = a.mask_kind == "octahedral" ? solver::MaskKind::Octahedral
                       : a.mask_kind == "portal"   ? solver::MaskKind::Portal
                                                   : solver::MaskKind::Polygon,
          .mask_refine = !a.mask_no_refine,
          .cache_mb = a.cache_mb,
          .reuse_rays = !a.no_ray_reuse};
}

std::string BlockedArgs::describe() const {
  if (visibility == "exact") return "exact visibility";
  if (mask_kind == "polygon") return "polygon masks (exact regions)";
  const std::string r = std::to_string(mask_res);
  return mask_kind + " masks " + r + "x" + r + (mask_kind == "portal" && !mask_no_refine ? " (edges refined 8x8)" : "");
}

}  // namespace cellrad::app
