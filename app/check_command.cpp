// `cellrad check SCENE`: the triage that runs before every solve, on its own, with a table of
// findings by kind, a JSON list of every finding and a .vtp of the input faces coloured by them.
#include "commands.h"

#include <cellrad/export/atomic_file.h>
#include <cellrad/export/vtk_writer.h>
#include <cellrad/meshing/mesher.h>
#include <cellrad/meshing/scene_reader.h>
#include <cellrad/meshing/triage.h>

#include <vector>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>

namespace fs = std::filesystem;

namespace cellrad::app {
namespace {

struct CheckArgs {
  std::string scene, report, vtk;
  TriageArgs triage;
  UnitArgs units;
  bool quiet = false;
};

int run(const CheckArgs& a) {
  const auto triage = a.triage.options();
  if (!triage) return fail(triage.error());
  const meshing::TriageOptions& opt = *triage;

  const auto t0 = std::chrono::steady_clock::now();
  meshing::ReadOptions ro{.require_emitter = false};
  a.units.apply(ro.scale, ro.scale_divisor);
  ro.confine = a.units.confine;
  auto scene = meshing::read_scene(a.scene, ro);
  if (!scene) return fail(scene.error());
  const auto input_warnings = print_input_warnings(*scene, a.units);
  {
    std::vector<exporting::OutputTarget> outs;
    if (!a.report.empty()) outs.push_back({a.report, "--report"});
    if (!a.vtk.empty()) outs.push_back({a.vtk, "--vtk"});
    if (auto st = prepare_outputs(outs, scene->read_files); !st) return fail(st.error());
    if (!a.vtk.empty())
      if (auto st = check_extension(a.vtk, "--vtk", {".vtp"}); !st) return fail(st.error());
  }
  const auto t1 = std::chrono::steady_clock::now();
  const auto result = meshing::triage(*scene, opt);
  const auto t2 = std::chrono::steady_clock::now();
  const auto& findings = result.mesh.findings;

  // Per kind: how many, and by action.
  std::array<std::array<std::size_t, 4>, meshing::kFindingKinds> by{};
  for (const auto& f : findings) ++by[static_cast<int>(f.kind)][static_cast<int>(f.action)];
  std::vector<char> affected(scene->face_count(), 0);
  for (const auto& f : findings)
    if (f.face < affected.size()) affected[f.face] = 1;
  const auto faces_affected = static_cast<std::size_t>(std::count(affected.begin(), affected.end(), 1));
  // What `solve` would refuse beyond the triage's verdict: a scene with no light in it.
  std::string solve_refusal;
  if (result.error) solve_refusal = "the triage refuses it: " + result.error->message;
  else if (std::none_of(scene->face_material.begin(), scene->face_material.end(),
                        [&](std::uint32_t m) { return scene->materials[m].emits(); }))
    solve_refusal = "no emitter: no face has a material with Ke > 0 (MTL) or an 'emission' > 0 (scene file), so "
                    "nothing is lit (viewfactors needs none)";

  nlohmann::json j;
  j["input"] = a.scene;
  j["input_faces"] = scene->face_count();
  j["input_vertices"] = scene->vertices.size();
  j["convex_pieces"] = result.error ? 0 : result.mesh.patches.size();
  j["ok"] = !result.error.has_value();
  j["error"] = result.error ? nlohmann::json(result.error->to_string()) : nlohmann::json(nullptr);
  j["faces_with_findings"] = faces_affected;
  j["solve_would_refuse"] = !solve_refusal.empty();
  j["solve_refusal"] = solve_refusal.empty() ? nlohmann::json(nullptr) : nlohmann::json(solve_refusal);
  j["units"] = a.units.units;
  j["scale_m_per_unit"] = a.units.metres_per_unit();
  j["input_warnings"] = input_warnings;
  j["timings_s"] = {{"load", std::chrono::duration<double>(t1 - t0).count()},
                    {"triage", std::chrono::duration<double>(t2 - t1).count()}};
  nlohmann::json policies = nlohmann::json::object(), counts = nlohmann::json::object();
  for (int k = 0; k < meshing::kFindingKinds; ++k) {
    const auto kind = static_cast<meshing::FindingKind>(k);
    policies[std::string(meshing::name(kind))] = std::string(meshing::name(opt[kind]));
    std::size_t n = 0;
    for (auto c : by[k]) n += c;
    counts[std::string(meshing::name(kind))] = n;
  }
  j["policies"] = policies;
  j["counts"] = counts;
  nlohmann::json list = nlohmann::json::array();
  for (const auto& f : findings)
    list.push_back({{"kind", std::string(meshing::name(f.kind))}, {"face", f.face},
                    {"action", std::string(meshing::action_name(f.action))}, {"detail", f.detail},
                    {"location", scene->face_location(f.face)},
                    {"group", f.face < scene->face_group.size() ? scene->groups[scene->face_group[f.face]] : std::string()}});
  j["findings"] = std::move(list);

  exporting::OutputGroup outputs;  // report and .vtp: together or not at all
  if (!a.report.empty())
    if (auto st = exporting::write_text_atomically(a.report, j.dump(2) + "\n"); !st) return fail(st.error());
  if (!a.vtk.empty())
    if (auto st = exporting::write_findings_vtp(a.vtk, *scene, findings); !st) return fail(st.error());
  if (auto st = outputs.commit(); !st) return fail(st.error());

  if (!a.quiet) {
    std::printf("cellrad check: %s  (%zu faces, %zu vertices)\n", a.scene.c_str(), scene->face_count(), scene->vertices.size());
    std::printf("  %-18s %-7s %7s %9s %8s %7s %6s\n", "kind", "policy", "found", "repaired", "skipped", "warned", "error");
    for (int k = 0; k < meshing::kFindingKinds; ++k) {
      const auto kind = static_cast<meshing::FindingKind>(k);
      const auto& c = by[k];
      std::printf("  %-18s %-7s %7zu %9zu %8zu %7zu %6zu\n", std::string(meshing::name(kind)).c_str(),
                  std::string(meshing::name(opt[kind])).c_str(), c[0] + c[1] + c[2] + c[3], c[0], c[1], c[2], c[3]);
    }
    std::printf("  %zu finding%s on %zu face%s; %s\n", findings.size(), findings.size() == 1 ? "" : "s", faces_affected,
                faces_affected == 1 ? "" : "s",
                result.error ? "REFUSED (a finding's policy is 'error', or nothing is left)"
                : solve_refusal.empty() ? "the scene can be solved"
                                        : ("solve would refuse it: " + solve_refusal).c_str());
    if (!a.report.empty()) std::printf("  wrote %s\n", a.report.c_str());
    if (!a.vtk.empty()) std::printf("  wrote %s\n", a.vtk.c_str());
  }
  if (result.error) return fail(*result.error);
  return kExitOk;
}

}  // namespace

Command add_check(CLI::App& app) {
  auto args = std::make_shared<CheckArgs>();
  auto* sub = app.add_subcommand("check", "triage a scene's geometry (the checks every solve runs first): table, JSON, VTK");
  sub->add_option("scene", args->scene, "scene: .obj, .off, .ply, .stl or a .json scene file")->required();
  sub->add_option("--report", args->report, "JSON report with every finding {kind, face, action, detail}");
  sub->add_option("--vtk", args->vtk, "VTK PolyData of the input faces with the cell array 'finding' (kind index, -1 none)");
  add_triage_options(*sub, args->triage);
  add_unit_options(*sub, args->units);
  sub->add_flag("-q,--quiet", args->quiet, "no table on stdout");
  return {sub, [args] { return run(*args); }};
}

}  // namespace cellrad::app
