#pragma once
// Internal: exact visibility in the blocked schedule: every copy's ray is cast through the whole
// scene, as the standard solver casts it. The reference the masks are measured against; a cell
// then reads all geometry, which the paper's method avoids.
#include <cellrad/core/expected.h>

#include <memory>

#include "cell_visibility.h"

namespace cellrad::solver::detail {

class ExactVisibility {
 public:
  using Exits = std::vector<std::uint32_t>;  // cells the light enters next
  struct Wave {};

  /// Builds the scene-wide ray caster (only when there is more than one cell: else no copies).
  [[nodiscard]] static Expected<ExactVisibility> make(const CellContext& ctx);

  /// Every other non-empty cell: global rays need no waves.
  [[nodiscard]] Exits origin_exits(std::uint32_t l, const ShooterGeometry& g, SolveStats& stats) const;
  [[nodiscard]] std::vector<std::uint32_t> start(const Exits& e, Wave&) const { return e; }
  [[nodiscard]] const RayCaster& caster(std::uint32_t) const { return *global_; }
  /// The pair's whole segment, cast in pair_ray's direction.
  [[nodiscard]] auto plan(std::uint32_t, const Wave&) const {
    return [](const Vec3& from, const Vec3& to, bool reverse, Vec3& org, Vec3& dir, double& tn, double& tf) {
      org = reverse ? to : from;
      dir = reverse ? from - to : to - from;
      tn = 0.0;
      tf = 1.0;
      return true;
    };
  }
  [[nodiscard]] Exits copy_exits(std::uint32_t, const ShooterGeometry&, const Wave&, SolveStats&) const { return {}; }
  [[nodiscard]] CopyEnd add(const Exits&, Wave&) const { return CopyEnd::Untracked; }
  [[nodiscard]] std::vector<std::uint32_t> advance(Wave&) const { return {}; }

 private:
  explicit ExactVisibility(const CellContext& ctx) : ctx_(ctx) {}
  CellContext ctx_;
  std::shared_ptr<const RayCaster> global_;
};

static_assert(CellVisibilityStrategy<ExactVisibility>);

}  // namespace cellrad::solver::detail
