#pragma once
// A reference-grade solve of one mesh (issue 14, round 5): the exact-shadow coupling with the
// receiver's irradiance averaged over several points of the patch instead of taken at its centroid
// (the area-averaged factor, so a shot's power is conserved per receiver patch to the cubature),
// and the dense solution of B = E + diag(ρ) M B to a fixed point. N² doubles twice: for references
// and tests (the Cornell box to ~10 k patches), not for solves.
#include <cellrad/core/expected.h>
#include <cellrad/core/vec3.h>
#include <cellrad/partition/frozen_scene.h>

#include <array>
#include <cstdint>
#include <vector>

namespace cellrad::pipeline {

/// Per patch, the receiver cubature of `order` (n, clamped to 1..64): points on the patch and weights summing to 1.
/// Quadrilateral: the n × n Gauss-Legendre points of its bilinear map, weighted by the area element
/// there; triangle: the collapsed (Duffy) n × n rule; n-gon (> 4 corners): that rule on each
/// triangle of the fan from its centroid. For n ≥ 2 every rule integrates a linear function over a
/// planar patch exactly (Σ w_k x_k = the area centroid); n = 1 is not the centroid rule.
struct ReceiverPoints {
  std::vector<std::uint32_t> offset;  // size N + 1, into point and weight
  std::vector<Vec3> point;            // recentred, m
  std::vector<double> weight;         // 1, sums to 1 per patch
  [[nodiscard]] std::size_t max_points() const;
};
[[nodiscard]] ReceiverPoints receiver_points(const partition::FrozenScene& scene, int order = 2);

/// The exact-shadow coupling of solver::exact_shadow_coupling with each receiver's entry the
/// weighted mean of the exact occluded point factor at its receiver_points (entry [j·N + i]: the
/// mean over patch j of F(x → i)·V(x, i)), at receiver_points(scene, order): order² passes of
/// exact_shadow_coupling (n-gons n times more). Errors: as exact_shadow_coupling's.
[[nodiscard]] Expected<std::vector<double>> area_averaged_coupling(const partition::FrozenScene& scene, int order = 2);

/// B = E + diag(ρ) M B per band, by Jacobi iteration from B = E until no patch's B changes by
/// more than `tolerance` × the largest B (the iteration contracts by the largest ρ·Σ_i M_ji < 1).
struct DenseSolution {
  std::array<std::vector<double>, 3> radiosity, irradiance;  // W/m², H = M B
  int iterations = 0;
  bool converged = false;
};
[[nodiscard]] DenseSolution solve_dense(const partition::FrozenScene& scene, const std::vector<double>& coupling,
                                        double tolerance = 1e-13, int max_iterations = 10000);

}  // namespace cellrad::pipeline
