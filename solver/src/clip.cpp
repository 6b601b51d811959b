#include "clip.h"

#include <algorithm>

namespace cellrad::solver::detail {

Clip clip_front(const Vec3* P, const double* sd, std::size_t n, double eps, Vec3* out, std::size_t& m) {
  m = 0;
  bool front = false, back = false;
  for (std::size_t k = 0; k < n; ++k) {
    front = front || sd[k] > eps;
    back = back || sd[k] < -eps;
  }
  if (!front) return Clip::nothing;
  if (!back) {
    std::copy(P, P + n, out);
    m = n;
    return Clip::whole;
  }
  auto side = [&](std::size_t k) { return sd[k] > eps ? 1 : (sd[k] < -eps ? -1 : 0); };
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t kp = k == 0 ? n - 1 : k - 1;
    const int cp = side(kp), cc = side(k);
    if (cp * cc < 0) {
      const double t = sd[kp] / (sd[kp] - sd[k]);  // in (0, 1): the edge crosses the plane
      out[m++] = P[kp] + (P[k] - P[kp]) * t;
    }
    if (cc >= 0) out[m++] = P[k];
  }
  return Clip::clipped;
}

Clip clip_to_plane(const Vec3* P, std::size_t n, const Vec3& nrm, double d, double eps, std::vector<Vec3>& out,
                   std::vector<double>& sd, double& sd_min) {
  sd.resize(n);
  sd_min = 1e300;
  for (std::size_t k = 0; k < n; ++k) {
    sd[k] = dot(nrm, P[k]) - d;
    sd_min = std::min(sd_min, sd[k]);
  }
  out.resize(2 * n);
  std::size_t m = 0;
  const Clip c = clip_front(P, sd.data(), n, eps, out.data(), m);
  out.resize(m);
  return c;
}

}  // namespace cellrad::solver::detail
