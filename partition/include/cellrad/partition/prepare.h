#pragma once
// The front half of every cellrad run: read, split into convex pieces, clip into cells, mesh
// each piece into patches, freeze. Each stage's cost is measured.
#include <cellrad/meshing/expected.h>
#include <cellrad/meshing/mesher.h>
#include <cellrad/meshing/obj_reader.h>
#include <cellrad/partition/clip.h>
#include <cellrad/partition/freeze.h>
#include <cellrad/partition/grid.h>

#include <filesystem>
#include <optional>
#include <string>

namespace cellrad::partition {

struct PrepareOptions {
  double patch_size = -1;  // m; 0 keeps pieces whole; < 0: bounding-box diagonal / 40
  int partitions = 1;      // P >= 1 cells, or 0 for auto (from the L2 size)
  std::string grid;        // "PXxPYxPZ": overrides `partitions` when set
  bool require_emitter = true;
  meshing::TriageOptions triage;  // the policy per finding kind (cellrad check's --policy)
};

struct PreparedScene {
  meshing::InputScene input;
  FrozenScene scene;
  meshing::MeshStats mesh;
  std::vector<meshing::Finding> findings;  // the triage's, sorted by face, then kind
  ClipStats clip;
  FreezeStats freeze;
  std::optional<AutoPartition> auto_choice;  // set when partitions = auto
  double load_s = 0, mesh_s = 0, partition_s = 0;
};

[[nodiscard]] Expected<PreparedScene> prepare(const std::filesystem::path& path,
                                              const PrepareOptions& options);

/// Bytes of solver data per patch for a frozen scene (frozen arrays + B and ΔB), used by auto.
[[nodiscard]] std::size_t solver_bytes_per_patch(double mean_corners);

}  // namespace cellrad::partition
