#include <cellrad/core/compensated_sum.h>
#include <cellrad/export/tolerances.h>
#include <cellrad/export/tone_map.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace cellrad::exporting {
namespace {

/// The sRGB transfer curve (IEC 61966-2-1) of a linear value in [0, 1], as 0..255.
std::uint8_t srgb8(double v) {
  v = std::clamp(v, 0.0, 1.0);
  const double e = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
  return static_cast<std::uint8_t>(std::lround(255.0 * e));
}

}  // namespace

std::array<std::uint8_t, 3> ToneMap::operator()(const std::array<double, 3>& rgb) const {
  const double L = luminance(rgb[0], rgb[1], rgb[2]);
  if (!(L > 0)) return {0, 0, 0};
  const double aL = exposure * L;
  const double scale = aL / (1.0 + aL) / L;
  return {srgb8(rgb[0] * scale), srgb8(rgb[1] * scale), srgb8(rgb[2] * scale)};
}

std::string ToneMap::describe() const {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "Reinhard global L/(1+L) on Rec.709 luminance, exposure %.6g m^2/W (key %.2f over the "
                "area-weighted log-average luminance of non-emitting patches), hue kept, sRGB 8-bit",
                exposure, kToneMapKey);
  return buf;
}

ToneMap tone_map_for(std::span<const double> lum, std::span<const double> area, std::span<const std::uint8_t> emits) {
  double top = 0;
  for (std::size_t i = 0; i < lum.size(); ++i)
    if (!emits[i]) top = std::max(top, lum[i]);
  if (!(top > 0)) return {};
  const double floor = tol::kToneMapLogFloorRel * top;
  CompensatedSum log_sum, area_sum;
  for (std::size_t i = 0; i < lum.size(); ++i)
    if (!emits[i]) {
      log_sum.add(area[i] * std::log(std::max(lum[i], floor)));
      area_sum.add(area[i]);
    }
  const double avg = std::exp(log_sum.value() / area_sum.value());
  return {kToneMapKey / avg};
}

}  // namespace cellrad::exporting
