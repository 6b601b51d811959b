#pragma once
// Radiosity (W/m², three bands) as display colours: Rec.709 luminance weights, then Reinhard's
// global operator (Reinhard et al. 2002, "Photographic tone reproduction"), hue kept, sRGB-encoded.
//   exposure  a = key / L_avg, L_avg the area-weighted geometric mean luminance of the
//             non-emitting patches (emitters would set the exposure by the lamp: the walls of
//             the Cornell box are ~70x darker than its light)
//   L_d = aL / (1 + aL);  rgb_d = rgb · L_d / L, clamped to [0, 1];  then the sRGB curve.
// Emitters come out near white; a patch at the log-average reads 0.15 linear (sRGB ~108/255).
#include <array>
#include <cstdint>
#include <span>
#include <string>

namespace cellrad::exporting {

/// The scene "key" of the photographic operator: the display value (before L/(1+L)) of a patch
/// at the log-average luminance. 0.18 is the photographer's middle grey, Reinhard's default.
inline constexpr double kToneMapKey = 0.18;

/// Rec.709 / sRGB luminance of a linear RGB triple (weights sum to 1: a grey band reads as itself).
[[nodiscard]] inline double luminance(double r, double g, double b) {
  return 0.2126 * r + 0.7152 * g + 0.0722 * b;
}

struct ToneMap {
  double exposure = 1;  // a, 1/(W/m²): multiplies the luminance before L/(1+L)
  /// The 8-bit sRGB colour of radiosity `rgb` (W/m²).
  [[nodiscard]] std::array<std::uint8_t, 3> operator()(const std::array<double, 3>& rgb) const;
  /// One line naming the operator and its parameters, for the file's field data.
  [[nodiscard]] std::string describe() const;
};

/// The tone map of a scene: `lum[i]` and `area[i]` per patch, `emits[i]` true for emitters
/// (left out of the average). With no lit non-emitter the exposure is 1.
[[nodiscard]] ToneMap tone_map_for(std::span<const double> lum, std::span<const double> area,
                                   std::span<const std::uint8_t> emits);

}  // namespace cellrad::exporting
