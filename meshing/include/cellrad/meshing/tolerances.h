#pragma once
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

}  // namespace cellrad::tol
