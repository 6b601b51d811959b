#include "clip.h"

#include <algorithm>

namespace cellrad::solver::detail {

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
