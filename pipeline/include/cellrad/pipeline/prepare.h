#pragma once
// The front half of every cellrad run, in one forward pass: read (meshing) -> convex pieces
// (meshing) -> clip into cells (partition) -> mesh each piece into patches (meshing) -> freeze
// (partition). Meshing knows nothing of cells and partition reads no files: this module carries
// each piece's cell through the meshing. Each stage's cost is measured.
#include <cellrad/core/expected.h>
#include <cellrad/meshing/mesher.h>
#include <cellrad/meshing/obj_reader.h>
#include <cellrad/meshing/scene_reader.h>
#include <cellrad/partition/clip.h>
#include <cellrad/partition/freeze.h>
#include <cellrad/partition/grid.h>
#include <cellrad/solver/blocked.h>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace cellrad::pipeline {

/// Patch counts prepare() refuses or warns about before it meshes. Unit: patches. Reason: patch
/// indices are 32-bit (2^31 leaves room for the clip's extra pieces); the solve is O(N^2) in time
/// and its rows O(N^2) in memory, so past 10^6 patches a run takes hours: say so before it starts.
inline constexpr double kMaxPatches = 2147483648.0;
inline constexpr double kLargePatchCount = 1e6;

/// `--partitions auto`'s second step: the first kAutoProbeShots shots of the blocked solver on the
/// L2 rule's grid; blocked is kept when empty masks stop at least kAutoStoppedFraction of the copies
/// processed, else the scene is cut again into one cell (the standard solver). Units: shots; 1.
/// Reason: a copy stopped by an empty mask is the work blocking saves (walls between cells); on
/// single rooms almost none stop (cornell_box, room_model, largeroom_model: 0–7 %), on the
/// buildings of scripts/make_building.py most do once cells are rooms. 200 shots cost a few
/// seconds at 10^5 patches (the solve they decide takes minutes) and cover every lamp of a
/// 72-room building; the first shots are the brightest, so they see where most light goes.
inline constexpr std::int64_t kAutoProbeShots = 200;
inline constexpr double kAutoStoppedFraction = 0.5;

/// What the probe of `--partitions auto` saw (set when the L2 rule asked for more than one cell).
struct AutoProbe {
  int partitions = 1;                    // the L2 rule's P, probed
  std::int64_t shots = 0;
  std::uint64_t copies_processed = 0, copies_stopped = 0;
  bool blocked = false;                  // kept P cells (else one cell, the standard solver)
  double seconds = 0;
};

struct PrepareOptions {
  double patch_size = -1;  // m; 0 keeps pieces whole; < 0: bounding-box diagonal / 40
  double patch_divisions = 0;  // > 0, with patch_size < 0: the patch size is the diagonal / this
  int partitions = 1;      // P >= 1 cells, or 0 for auto (from the L2 size)
  std::string grid;        // "PXxPYxPZ": overrides `partitions` when set
  bool require_emitter = true;
  double scale = 1, scale_divisor = 1;  // coordinates × scale / divisor at read time (ReadOptions)
  bool confine = false;                 // ReadOptions::confine
  meshing::TriageOptions triage;  // the policy per finding kind (cellrad check's --policy)
  solver::BlockedOptions probe;   // auto's probe: the run's blocked options (mask kind, resolution,
                                  // cache); its tolerance, shot cap and monitor are the probe's own
};

struct PreparedScene {
  meshing::InputScene input;
  partition::FrozenScene scene;
  meshing::MeshStats mesh;
  std::vector<meshing::Finding> findings;  // the triage's, sorted by face, then kind
  partition::ClipStats clip;
  partition::FreezeStats freeze;
  std::optional<partition::AutoPartition> auto_choice;  // set when partitions = auto (its
                                                        // partitions and reasoning: the final choice)
  std::optional<AutoProbe> auto_probe;                  // auto with P > 1: the probe's counts
  double estimated_patches = 0;        // before meshing (meshing::estimate_patch_count)
  std::vector<std::string> notes;      // warnings for the user (a very large mesh), printed by the app
  double load_s = 0, mesh_s = 0, partition_s = 0;
};

/// The decision on a mesh's size, from its estimated patch count: refused (with the estimate and
/// what to do) when it exceeds kMaxPatches or its patch data exceeds `memory_bytes`; a note when
/// it exceeds kLargePatchCount.
[[nodiscard]] Expected<std::vector<std::string>> size_check(double patches, double patch_size_m, double memory_bytes);

[[nodiscard]] Expected<PreparedScene> prepare(const std::filesystem::path& path,
                                              const PrepareOptions& options);

}  // namespace cellrad::pipeline
