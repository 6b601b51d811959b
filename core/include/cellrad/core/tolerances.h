#pragma once
// The tolerances more than one module decides with, each with its unit and its reason. A
// module's own tolerances live in that module (meshing/tolerances.h, solver/tolerances.h).
// Combinatorial decisions (plane side, convexity, simplicity) use exact CGAL predicates and have
// no tolerance at all; what is here applies only after geometry is frozen to doubles.

namespace cellrad::tol {

/// Faces and patches whose area is below this fraction of diag² (diag = scene bounding-box
/// diagonal, m) are degenerate and dropped with a warning. Unit: 1 (relative to diag², m²).
/// Reason: 1e-14·diag² is the area of a sliver one 1e-7·diag wide and 1e-7·diag long — far
/// below anything a radiosity solution resolves, yet well above the rounding noise (~1e-16·diag²)
/// of computing a zero area from double coordinates.
inline constexpr double kDegenerateAreaRel = 1e-14;

}  // namespace cellrad::tol
