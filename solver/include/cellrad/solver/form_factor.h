#pragma once
// The analytic differential-area-to-convex-polygon form factor (Cohen & Wallace 1993, the
// paper's Geometry() term), with the polygon clipped to the half-space in front of the element.
#include <cellrad/core/vec3.h>

#include <cstddef>

namespace cellrad::solver {

/// Polygon corners as separate coordinate arrays (the frozen layout), `count` of them,
/// counter-clockwise about the polygon's own front normal.
struct PolygonView {
  const double* x;
  const double* y;
  const double* z;
  std::size_t count;
};

/// F from a differential area at `p` with unit normal `n` to the polygon:
///   F = -1/(2π) Σ_k γ_k n·(R_k × R_{k+1}) / |R_k × R_{k+1}|,  R_k = v_k − p,
///   γ_k = atan2(|R_k × R_{k+1}|, R_k·R_{k+1}) (the angle R_k and R_{k+1} subtend),
/// where the minus sign is the convention of a polygon seen from its front. The part of the
/// polygon behind the element's tangent plane is clipped away first (a corner exactly on the
/// plane is kept). An edge whose line passes through `p` contributes 0. The result is >= 0; a
/// polygon seen from behind gives 0.
[[nodiscard]] double point_to_polygon(const Vec3& p, const Vec3& n, const PolygonView& poly);

/// Receivers as structure-of-arrays points and unit normals, `count` of them.
struct PointsView {
  const double *x, *y, *z, *nx, *ny, *nz;
  std::size_t count;
};

/// point_to_polygon for receivers already known to see every corner of the polygon on or in
/// front of their tangent plane and at least one strictly in front (no clipping), several at a
/// time through the CPU path chosen at start-up (solver/src/kernel/dispatch.h: scalar, SSE2, AVX2
/// or AVX-512, forced with CELLRAD_CPU_PATH). A polynomial atan and no fused multiply-adds: every
/// path gives the same bits, and agreement with the scalar path (std::atan2) to 1e-9 relative is
/// tested. Results depend neither on the CPU path nor on the thread count.
void point_to_polygon_unclipped(const PolygonView& poly, const PointsView& receivers, double* out);

/// Area-weighted centroid of the part of the polygon in front of the plane through `p` with
/// normal `n` (the aim point of a visibility ray when the polygon straddles that plane).
/// Returns false if nothing is in front.
[[nodiscard]] bool clipped_centroid(const Vec3& p, const Vec3& n, const PolygonView& poly, Vec3& out);

}  // namespace cellrad::solver
