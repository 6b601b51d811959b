#pragma once
// Each subcommand registers its options on the CLI and returns what to run when it is chosen.
#include <cellrad/core/expected.h>
#include <cellrad/export/atomic_file.h>
#include <cellrad/meshing/scene.h>
#include <cellrad/meshing/triage.h>
#include <cellrad/solver/blocked.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <functional>
#include <initializer_list>
#include <span>
#include <string>
#include <vector>

namespace cellrad::app {

// CLI exit codes (README): 0 success, 1 solver or output failure, 2 bad input or usage.
inline constexpr int kExitOk = 0, kExitFailure = 1, kExitBadInput = 2;

struct Command {
  CLI::App* sub = nullptr;
  std::function<int()> run;
};

Command add_solve(CLI::App& app);
Command add_check(CLI::App& app);
Command add_bench(CLI::App& app);
Command add_viewfactors(CLI::App& app);
Command add_render(CLI::App& app);
Command add_sweep(CLI::App& app);

/// Every subcommand, registered on `app` (main and the CLI fuzz target build the same CLI).
std::vector<Command> add_commands(CLI::App& app);

/// The command line as typed: main stores it before parsing; outputs record it (provenance).
void set_command_line(int argc, char** argv);
[[nodiscard]] const std::string& command_line();

/// Prints "cellrad: error: file:line: message" and returns the exit code for the error's kind.
int fail(const Error& e);

/// The file extension decides the format: `path`'s extension (any case) must be one of
/// `accepted` (".vtp", ...), else a BadInput Error naming the option and the accepted ones.
/// For the outputs whose format an extension names (.vtp, .csv, .npy); reports are JSON
/// whatever their name. Called after prepare_outputs, whose refusals say more.
[[nodiscard]] Status check_extension(const std::filesystem::path& path, const std::string& option,
                                     std::initializer_list<const char*> accepted);

/// Before any work: every output passes exporting::check_output_targets (not an input, a device,
/// a link or another output; its folder writable), and a folder that does not exist yet is
/// created now, with a note on stderr (so one that cannot be created is refused before the solve).
[[nodiscard]] Status prepare_outputs(std::span<const exporting::OutputTarget> outputs,
                                     std::span<const std::string> inputs);

/// Prints prepare()'s notes (a very large mesh, ...) on stderr as warnings.
void warn_notes(const std::vector<std::string>& notes);

/// The triage's policies, as `check` and `solve` take them: --policy kind=action (repeatable)
/// and --fix-orientation.
struct TriageArgs {
  std::vector<std::string> policies;
  bool fix_orientation = false;
  /// The options they make, or the Error of a bad kind or action.
  [[nodiscard]] Expected<meshing::TriageOptions> options() const;
};
void add_triage_options(CLI::App& sub, TriageArgs& a, const std::string& prefix = "");

/// The triage's findings counted by kind and action into `by_kind` (the report's "findings"),
/// and the summary line: "flipped_normal 1 (warn), ...; details: cellrad check", or "none".
[[nodiscard]] std::string findings_summary(const std::vector<meshing::Finding>& findings,
                                           const meshing::TriageOptions& triage, nlohmann::json& by_kind);

/// A CLI check that the number is finite and in [lo, hi] (hi excluded when `hi_open`): NaN, inf
/// and values that would silently overflow later (a budget in MiB cast to bytes) are refused.
[[nodiscard]] CLI::Validator finite_in(double lo, double hi, bool hi_open = false);

/// --units mm|cm|m|in and --scale S (solve, check, viewfactors): the factor applied to every
/// coordinate once at read time, and how it is reported.
struct UnitArgs {
  std::string units = "m";
  double scale = 1;
  bool confine = false;  // --confine: the files a scene names stay inside its folder
  /// The read options' scale and divisor (mm: 1 / 1000, exact for whole millimetres).
  void apply(double& scale_out, double& divisor_out) const;
  /// metres per input unit, as reported (`scale_m_per_unit`).
  [[nodiscard]] double metres_per_unit() const;
};
void add_unit_options(CLI::App& sub, UnitArgs& a);

/// Prints each of the readers' warnings and the units warning (unless the units were given)
/// as "cellrad: warning: ..."; returns them all, for the report.
std::vector<std::string> print_input_warnings(const meshing::InputScene& scene, const UnitArgs& units);

/// Options shared by every command that prepares a scene (patch size, partition).
struct SceneArgs {
  std::string scene;
  UnitArgs units;
  double patch_size = -1;
  std::string partitions = "1";
  std::string grid;
  int threads = 0;
};
void add_scene_options(CLI::App& sub, SceneArgs& a);

/// Options of the blocked solver and the row cache, shared by `solve` and `bench partitions`.
struct BlockedArgs {
  std::string visibility = "masks";
  std::string mask_kind = "polygon";
  int mask_res = 8;
  bool mask_no_refine = false;
  double cache_mb = -1;
  bool no_ray_reuse = false;
  /// "portal masks 8x8", "exact visibility", ...: for summaries.
  [[nodiscard]] std::string describe() const;
};
void add_blocked_options(CLI::App& sub, BlockedArgs& a);
[[nodiscard]] solver::BlockedOptions blocked_options(const BlockedArgs& a, double tolerance, std::int64_t max_shots);

}  // namespace cellrad::app
