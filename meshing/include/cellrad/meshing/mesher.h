#pragma once
// Meshing of input polygons into convex planar patches (CGAL inside, doubles outside).
#include <cellrad/core/expected.h>
#include <cellrad/meshing/scene.h>
#include <cellrad/meshing/triage.h>

#include <cstdint>
#include <optional>
#include <vector>

namespace cellrad::meshing {

struct MeshOptions {
  /// Longest patch edge, in metres. 0 keeps each input face as one patch (non-convex faces are
  /// still split into convex pieces). Negative: use the default, bounding-box diagonal / 40.
  double patch_size = -1.0;
};

/// Convex planar polygons, each counter-clockwise about its front normal, as flat arrays.
/// Vertices are shared by index between polygons that meet there.
struct PolygonSoup {
  std::vector<Vec3> vertices;
  std::vector<std::uint32_t> offsets{0};
  std::vector<std::uint32_t> indices;
  std::vector<std::uint32_t> source_face;  // input face each patch came from
  /// Soups made by mesh_pieces: the index of the input piece each patch was meshed from, so a
  /// caller can carry its own per-piece data (the partition's cell) through the meshing.
  std::vector<std::uint32_t> piece;
  [[nodiscard]] std::size_t size() const { return offsets.size() - 1; }
  [[nodiscard]] std::size_t polygon_size(std::size_t i) const { return offsets[i + 1] - offsets[i]; }
};
using PatchSoup = PolygonSoup;

struct MeshStats {
  double patch_size_m = 0;                  // the resolved patch size
  std::size_t convex_pieces = 0;            // convex planar pieces before patch meshing
  // The triage's findings of the kinds the spine counted, by the action taken:
  std::size_t dropped_degenerate = 0;       // zero_area and needle faces skipped
  std::size_t dropped_self_intersecting = 0; // self_intersecting faces skipped
  std::size_t non_planar_triangulated = 0;  // non_planar faces repaired (split into triangles)
  std::size_t non_convex_split = 0;         // non_convex faces repaired (split into convex pieces)
};

struct MeshResult {
  PatchSoup patches;
  MeshStats stats;
  std::vector<Finding> findings;  // every finding of the triage, sorted by face, then kind
};

/// The triage and step 1 together: findings for every kind, and the convex pieces that the
/// policies leave. `error` is set when a finding's policy is `error` (the first one, by face),
/// when the scene has zero extent, or when no face survives; `mesh` is then incomplete but its
/// findings are all there (for `cellrad check`).
struct TriageResult {
  MeshResult mesh;
  std::optional<Error> error;
};
[[nodiscard]] TriageResult triage(const InputScene& scene, const TriageOptions& options = {});

/// Step 1: every face as convex planar pieces. Convex planar faces stay whole; with the default
/// policies non-convex faces are split by a CGAL constrained Delaunay triangulation, non-planar
/// ones into triangles, duplicate vertices merged and repeated ones removed; zero-area, needle
/// and self-intersecting faces are dropped and counted; T-junctions, coplanar overlaps and
/// flipped normals are reported. Combinatorial decisions use CGAL's exact predicates on the
/// input doubles. Fails if no face survives or a finding's policy is `error`.
/// Runs the triage (triage.h) first with `options`: findings are in the result.
[[nodiscard]] Expected<MeshResult> convex_pieces(const InputScene& scene, const TriageOptions& options = {});

/// How many patches mesh_pieces(pieces, L) makes, before making them: exact for triangles and
/// quads (the same divisions), an estimate for larger convex pieces; finite or +inf, never an
/// overflow, for any L (so a tiny --patch-size is refused with its estimate, not attempted).
[[nodiscard]] double estimate_patch_count(const PolygonSoup& pieces, double patch_size_m);

/// Step 2: every convex piece meshed into patches with longest edge <= `patch_size_m` (> 0;
/// 0 keeps the pieces): triangles by uniform subdivision, convex quads by a bilinear grid, other
/// convex polygons by CGAL's Delaunay mesher. Points on an edge shared by two pieces are computed
/// once, so neighbouring patches share them bit for bit. `stats` is carried through; `piece` of
/// the result names each patch's input piece.
[[nodiscard]] MeshResult mesh_pieces(const PolygonSoup& pieces, double patch_size_m, MeshStats stats = {});

/// The default patch size: bounding-box diagonal / 40, m.
[[nodiscard]] double default_patch_size(const InputScene& scene);

/// Both steps (no partition in between). Fails if no face survives.
[[nodiscard]] Expected<MeshResult> mesh_scene(const InputScene& scene, const MeshOptions& options,
                                              const TriageOptions& triage = {});

}  // namespace cellrad::meshing
