#pragma once
// The export module's named constants: each with its unit and the reason for its value.

namespace cellrad::exporting::tol {

/// Default crease angle of the point-data smoothing, degrees: cells sharing a point are averaged
/// there only when their normals differ by less than this (and they have one material). 30° keeps
/// a tessellated sphere or cylinder of 12+ segments smooth and every box corner (90°) sharp, the
/// usual auto-smooth default of modelling tools.
inline constexpr double kCreaseAngleDeg = 30.0;

/// Floor under the luminance in the tone map's log-average, relative to the largest non-emitting
/// luminance (unit 1): unlit patches (L = 0) would make the geometric mean 0; 1e-4 is 4 decades
/// below the brightest wall, darker than an 8-bit sRGB display can show once exposed.
inline constexpr double kToneMapLogFloorRel = 1e-4;

/// `render`'s near clipping plane, relative to the bounding-box diagonal (unit 1). The inside
/// camera sits 8 % of the room from each wall and must see the walls beside it; 1e-4 of the scene
/// clips nothing visible while 1/z (double) keeps far more depth resolution than 16k pixels need.
inline constexpr double kRenderNearRel = 1e-4;

}  // namespace cellrad::exporting::tol
