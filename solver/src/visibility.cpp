#include <cellrad/solver/visibility.h>

#include <embree3/rtcore.h>

#include <limits>

namespace cellrad::solver {

namespace {

/// One Embree device for the process, shared by every RayCaster (the whole scene's and each
/// cell's). A device owns thread pools and per-thread state; one per cell made
/// `--partitions 1024` fail with "cannot create a device". Devices are thread-safe.
RTCDevice shared_device() {
  static RTCDevice device = rtcNewDevice(nullptr);  // kept for the process's life
  if (device) rtcRetainDevice(device);
  return device;
}

}  // namespace

struct RayCaster::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  // Embree sees coordinates divided by the scene's diagonal (and recentred by the freeze): the
  // floats it traverses are then the same for a scene and its scaled copies, so visibility is
  // scale-invariant by construction, whatever Embree's traversal mode does with magnitudes.
  double inv_scale = 1.0;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

RayCaster::RayCaster(RayCaster&&) noexcept = default;
RayCaster& RayCaster::operator=(RayCaster&&) noexcept = default;
RayCaster::~RayCaster() = default;

Expected<RayCaster> RayCaster::build(const partition::FrozenScene& s) {
  return build(s, 0, static_cast<std::uint32_t>(s.size()));
}

Expected<RayCaster> RayCaster::build(const partition::FrozenScene& s, std::uint32_t begin, std::uint32_t end) {
  RayCaster rc;
  rc.impl_ = std::make_unique<Impl>();
  auto& im = *rc.impl_;
  im.inv_scale = s.diagonal > 0 ? 1.0 / s.diagonal : 1.0;
  const double k = im.inv_scale;
  im.device = shared_device();
  if (!im.device) return Error{ErrorKind::SolverFailure, "Embree: cannot create a device", "", 0};
  im.scene = rtcNewScene(im.device);
  rtcSetSceneBuildQuality(im.scene, RTC_BUILD_QUALITY_HIGH);

  std::size_t tris = 0;
  for (std::size_t i = begin; i < end; ++i) tris += s.corners(i) - 2;
  const std::uint32_t c0 = s.corner_offset[begin], c1 = s.corner_offset[end];
  if (tris == 0) {  // an empty cell: an empty scene answers every ray with "unoccluded"
    rtcCommitScene(im.scene);
    return rc;
  }
  RTCGeometry geom = rtcNewGeometry(im.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0,
                                                        RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                        c1 - c0));
  auto* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0,
                                                             RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
                                                             tris));
  if (!v || !idx) {
    rtcReleaseGeometry(geom);
    return Error{ErrorKind::SolverFailure, "Embree: cannot allocate geometry buffers", "", 0};
  }
  for (std::size_t c = c0; c < c1; ++c) {
    v[3 * (c - c0)] = static_cast<float>(s.vx[c] * k);
    v[3 * (c - c0) + 1] = static_cast<float>(s.vy[c] * k);
    v[3 * (c - c0) + 2] = static_cast<float>(s.vz[c] * k);
  }
  std::size_t t = 0;
  for (std::size_t i = begin; i < end; ++i) {
    const unsigned b = s.corner_offset[i] - c0;
    for (unsigned k = 1; k + 1 < s.corners(i); ++k) {
      idx[3 * t] = b;
      idx[3 * t + 1] = b + k;
      idx[3 * t + 2] = b + k + 1;
      ++t;
    }
  }
  rtcCommitGeometry(geom);
  rtcAttachGeometry(im.scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(im.scene);
  if (rtcGetDeviceError(im.device) != RTC_ERROR_NONE)
    return Error{ErrorKind::SolverFailure, "Embree: scene build failed", "", 0};
  return rc;
}

bool RayCaster::unoccluded(const Vec3& from, const Vec3& to) const {
  return unoccluded(from, to - from, 0.0, 1.0);  // endpoints are already offset off their patches
}

bool RayCaster::unoccluded(const Vec3& org, const Vec3& dir, double tnear, double tfar) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay ray{};
  const double k = impl_->inv_scale;
  ray.org_x = static_cast<float>(org.x * k);
  ray.org_y = static_cast<float>(org.y * k);
  ray.org_z = static_cast<float>(org.z * k);
  ray.dir_x = static_cast<float>(dir.x * k);
  ray.dir_y = static_cast<float>(dir.y * k);
  ray.dir_z = static_cast<float>(dir.z * k);
  ray.tnear = static_cast<float>(tnear);
  ray.tfar = static_cast<float>(tfar);
  ray.mask = ~0u;
  ray.flags = 0;
  ray.time = 0.0f;
  rtcOccluded1(impl_->scene, &ctx, &ray);
  return ray.tfar >= 0.0f;  // Embree sets tfar to -inf on a hit
}

}  // namespace cellrad::solver

namespace cellrad::solver {

namespace {

/// Packets of kPacket rays in Embree's incoherent mode; ray(k, org, dir, tnear, tfar) gives ray k
/// in scene units (scaled here like the single-ray path). Embree's stream interface
/// (rtcOccluded1M) was measured 1.5x faster on shooter rows but decided grazing rays differently
/// from single rays: per-face radiosity moved by 2e-5 when the scene was only translated
/// (hard-case suite), so it is not used.
template <class Ray>
void cast_packets(RTCScene scene, double sc, std::size_t count, bool* out, Ray&& ray) {
  constexpr std::size_t kPacket = 16;
  for (std::size_t base = 0; base < count; base += kPacket) {
    const std::size_t m = std::min(kPacket, count - base);
    alignas(64) int valid[kPacket];
    alignas(64) RTCRay16 r;
    for (std::size_t k = 0; k < kPacket; ++k) {
      const std::size_t q = base + (k < m ? k : 0);
      valid[k] = k < m ? -1 : 0;
      Vec3 org, dir;
      double tnear = 0, tfar = 1;
      ray(q, org, dir, tnear, tfar);
      r.org_x[k] = static_cast<float>(org.x * sc);
      r.org_y[k] = static_cast<float>(org.y * sc);
      r.org_z[k] = static_cast<float>(org.z * sc);
      r.dir_x[k] = static_cast<float>(dir.x * sc);
      r.dir_y[k] = static_cast<float>(dir.y * sc);
      r.dir_z[k] = static_cast<float>(dir.z * sc);
      r.tnear[k] = static_cast<float>(tnear);
      r.tfar[k] = static_cast<float>(tfar);
      r.time[k] = 0.0f;
      r.mask[k] = ~0u;
      r.id[k] = static_cast<unsigned>(k);
      r.flags[k] = 0;
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    // Not RTC_INTERSECT_CONTEXT_FLAG_COHERENT: its packet traversal decided some grazing rays
    // differently when the scene was scaled by 1e-6 or 1e6 (per-face radiosity off by 6e-3);
    // the incoherent mode keeps the single-ray answers (tested by the hard-case suite).
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    rtcOccluded16(valid, scene, &ctx, &r);
    for (std::size_t k = 0; k < m; ++k) out[base + k] = r.tfar[k] >= 0.0f;
  }
}

}  // namespace

void RayCaster::unoccluded_many(const Vec3* from, const Vec3* to, std::size_t count, bool* out) const {
  cast_packets(impl_->scene, impl_->inv_scale, count, out,
               [&](std::size_t q, Vec3& org, Vec3& dir, double&, double&) {
                 org = from[q];
                 dir = to[q] - from[q];
               });
}

void RayCaster::unoccluded_many(const Vec3* org, const Vec3* dir, const double* tnear, const double* tfar,
                                std::size_t count, bool* out) const {
  cast_packets(impl_->scene, impl_->inv_scale, count, out,
               [&](std::size_t q, Vec3& o, Vec3& d, double& tn, double& tf) {
                 o = org[q];
                 d = dir[q];
                 tn = tnear[q];
                 tf = tfar[q];
               });
}

}  // namespace cellrad::solver
