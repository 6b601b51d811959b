#pragma once
// Triage of input geometry: what is wrong with a scene's faces, and what is done about it.
// It runs inside convex_pieces (mesher.h), so before every solve, and alone in `cellrad check`.
// Every geometric decision uses CGAL's exact predicates on the input doubles; the tolerances it
// compares against are in tolerances.h. docs/robustness.md describes every kind and policy.
#include <cellrad/core/expected.h>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace cellrad::meshing {

/// What a finding is about, in the order the triage looks for them.
enum class FindingKind : std::uint8_t {
  DuplicateVertex,   // two vertices closer than kMergeRel·diag
  RepeatedVertex,    // a face lists the same vertex twice in a row
  ZeroArea,          // face area <= kDegenerateAreaRel·diag², or fewer than 3 distinct vertices
  Needle,            // area / (face bounding-box diagonal)² < kNeedleAspect
  SelfIntersecting,  // the boundary crosses itself (bow-tie) in the face's projection
  NonPlanar,         // a vertex farther than kPlanarityRel·(face size) from the face's plane
  NonConvex,         // a reflex corner
  TJunction,         // a vertex within kMergeRel·diag of the interior of another face's edge
  CoplanarOverlap,   // two faces in one plane, facing the same way, whose interiors overlap
  FlippedNormal,     // a face whose front is opposite to the rest of its closed shell
};
inline constexpr int kFindingKinds = 10;

/// What is done about a finding.
enum class Policy : std::uint8_t {
  Repair,  // fix it and warn
  Skip,    // leave the face out and warn
  Warn,    // keep the input as it is and warn
  Error,   // refuse the scene (exit code 2)
};

[[nodiscard]] std::string_view name(FindingKind k);
[[nodiscard]] std::string_view name(Policy p);
/// The action a finding reports: "repaired", "skipped", "warned", "error".
[[nodiscard]] std::string_view action_name(Policy p);
[[nodiscard]] std::optional<FindingKind> finding_kind(std::string_view name);
[[nodiscard]] std::optional<Policy> policy(std::string_view name);
/// Not every policy means something for every kind (a zero-area face cannot be repaired).
[[nodiscard]] bool allowed(FindingKind k, Policy p);
[[nodiscard]] Policy default_policy(FindingKind k);
/// What `repair` does for a kind, one line (for help texts and the docs).
[[nodiscard]] std::string_view repair_meaning(FindingKind k);

struct TriageOptions {
  std::array<Policy, kFindingKinds> policy = [] {
    std::array<Policy, kFindingKinds> p{};
    for (int k = 0; k < kFindingKinds; ++k) p[k] = default_policy(static_cast<FindingKind>(k));
    return p;
  }();
  [[nodiscard]] Policy operator[](FindingKind k) const { return policy[static_cast<int>(k)]; }
  /// Applies "kind=policy" (as on the command line); a bad kind, policy or pair is an Error.
  Status set(std::string_view spec);
};

struct Finding {
  FindingKind kind = FindingKind::ZeroArea;
  std::uint32_t face = 0;  // input face index (0-based, file order)
  Policy action = Policy::Warn;
  std::string detail;
};

}  // namespace cellrad::meshing
