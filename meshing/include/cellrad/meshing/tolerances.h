#pragma once
#include <cstddef>
// The triage's and the mesher's tolerances, each with its unit and its reason (shared ones:
// core/tolerances.h).

namespace cellrad::tol {

/// A vertex farther than this fraction of the face's own diameter from the face's best-fit plane
/// makes the face non-planar; it is then triangulated instead of meshed as one plane polygon.
/// Unit: 1 (relative to the face diameter, m). Reason: CAD exports round coordinates to ~1e-7
/// relative; 1e-6 accepts that noise and rejects genuinely twisted quads.
inline constexpr double kPlanarityRel = 1e-6;

/// Two vertices closer than this fraction of diag are one vertex (merged by the triage), and a
/// vertex this close to the interior of another face's edge is a T-junction. Unit: 1 (relative
/// to diag, m). Reason: copies of one point that went through different arithmetic (a CAD
/// export printing 9-10 digits, a transform, a scene offset far from the origin: the double
/// rounding of a scene 1e6·diag away is 2.2e-10·diag) differ by ~1e-10·diag; 1e-9·diag catches
/// that, and stays 10 times below the narrowest sliver cellrad keeps and meshes (1e-8·diag wide,
/// the aspect-1e-8 hard case). Coarser near-duplicates (float exports, ~1e-7 of the coordinate)
/// stay apart; they show up as T-junctions only if they fall within this distance.
inline constexpr double kMergeRel = 1e-9;

/// An MTL `Kd` of 1 or more (a surface reflecting all the light it receives, refused by the
/// solver: a closed scene of them never converges) is clamped to this, with a warning naming the
/// file and line. Unit: 1 (reflectance). Reason: the whitest real diffuse materials (PTFE
/// reference targets) reflect ~0.99; CAD exports write `Kd 1` for "white". At 0.99 a closed room
/// still reaches the default tolerance 1e-3 within ln(1e-3)/ln(0.99) ≈ 690 bounces.
inline constexpr double kMaxReflectance = 0.99;

/// A scene whose face bounding box is more than this across draws a units warning (its
/// coordinates are read as metres). Unit: m. Reason: cellrad solves rooms and buildings; a 3 m
/// room written in millimetres is 3000 "m" across, while a real scene over 1 km is rare enough
/// that a warning (not an error) costs nothing.
inline constexpr double kSceneSizeSuspect_m = 1000;

/// A face whose area is below this fraction of the square of its own bounding-box diagonal is a
/// needle (sliver). It is reported and kept by default (policy `needle=skip` drops it). Unit: 1
/// (area / size², shape only, so it is scale-free). Reason: an equilateral triangle has 0.43
/// and a square 0.5; 1e-6 is a 1 mm × 1 km strip. Below that a face carries negligible area for
/// its length and its patches are needles (centroid form factors, CDT refinement ill-shaped).
inline constexpr double kNeedleAspect = 1e-6;

/// The most vertices a self-intersecting face may have for the triage to split it by winding
/// number; a larger one is skipped with the reason. Unit: vertices. Reason: the split meshes the
/// arrangement of the boundary's own crossings, up to n²/2 of them: measured on one face of
/// random coplanar vertices, 1000 took 1.9 s and 5000 grew past 700 MB and 90 s. CAD faces that
/// cross themselves (a bow-tie, a mis-ordered outline) have tens of vertices.
inline constexpr std::size_t kMaxWindingRepairVertices = 1000;

}  // namespace cellrad::tol

// Input limits: values a reader refuses (with file and line) because the solver's arithmetic
// would overflow on them, not because they are physically impossible.
namespace cellrad::limits {

/// Largest coordinate magnitude a scene may have. Unit: m. Reason: the solver forms squared and
/// fourth powers of distances (form factors) and squared areas (triage); with |x| <= 1e15 the
/// largest, (2e15)^4 = 1.6e61, is far inside a double's range, and 1e15 m (6700 au) is beyond
/// any scene a radiosity tool meets. Above it a scene used to fail later as "zero extent".
inline constexpr double kMaxCoordinateAbs = 1e15;

/// Largest emission (per band) a material may have. Unit: W/m². Reason: total power is
/// emission x area summed over up to 2^31 patches of up to (2e15 m)^2 each: 1e30 keeps it below
/// 1e71 W, finite with room for the energy ledger's sums (the sun's surface emits 6.3e7 W/m²).
/// A larger value used to overflow to infinity: 0 shots, "converged", energies null.
inline constexpr double kMaxEmission = 1e30;

/// Largest JSON scene file. Unit: byte. Reason: a scene file lists meshes, materials and
/// transforms (a few hundred bytes each); geometry belongs in the mesh files. A JSON document
/// is held as a tree of ~10-20x its size, and freeing a partly built tree after an allocation
/// failure allocates again (the library's destructor uses a heap stack), which terminates the
/// process; 64 MiB bounds that tree to about 1 GiB.
inline constexpr unsigned long long kMaxSceneFileBytes = 64ull << 20;

}  // namespace cellrad::limits
