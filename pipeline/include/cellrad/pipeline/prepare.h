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

#include <filesystem>
#include <optional>
#include <string>

namespace cellrad::pipeline {

struct PrepareOptions {
  double patch_size = -1;  // m; 0 keeps pieces whole; < 0: bounding-box diagonal / 40
  int partitions = 1;      // P >= 1 cells, or 0 for auto (from the L2 size)
  std::string grid;        // "PXxPYxPZ": overrides `partitions` when set
  bool require_emitter = true;
  double scale = 1, scale_divisor = 1;  // coordinates × scale / divisor at read time (ReadOptions)
  meshing::TriageOptions triage;  // the policy per finding kind (cellrad check's --policy)
};

struct PreparedScene {
  meshing::InputScene input;
  partition::FrozenScene scene;
  meshing::MeshStats mesh;
  std::vector<meshing::Finding> findings;  // the triage's, sorted by face, then kind
  partition::ClipStats clip;
  partition::FreezeStats freeze;
  std::optional<partition::AutoPartition> auto_choice;  // set when partitions = auto
  double load_s = 0, mesh_s = 0, partition_s = 0;
};

[[nodiscard]] Expected<PreparedScene> prepare(const std::filesystem::path& path,
                                              const PrepareOptions& options);

}  // namespace cellrad::pipeline
