#pragma once
// Internal: the one table of CPU paths for the solver's SIMD kernels (the point-to-polygon form
// factor and the receiver classifications). Each path is the same source (point_kernel.h,
// facing_kernel.h) compiled in its own translation unit and namespace with its own -m flags;
// which one runs is chosen once, at the first call of active():
//   CELLRAD_CPU_PATH unset or empty   the widest path this CPU has (avx512, else avx2, else sse2)
//   CELLRAD_CPU_PATH=scalar|sse2|avx2|avx512   that path (1, 2, 4, 8 lanes), if this CPU has it
// A named path the CPU lacks, or an unknown name, is refused with a message on stderr and the
// default is used instead (selection() tells a test that this happened, so it can skip).
// Every path gives the same bits: the kernels run the same IEEE operations in the same order in
// every lane, and no multiply-add is fused anywhere (-ffp-contract=off on cellrad_flags).
#include <cellrad/solver/cpu_path.h>
#include <cellrad/solver/form_factor.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace cellrad::solver::detail {
struct PatchPlanes;
}

namespace cellrad::solver::kernel {

enum class Path : std::uint8_t { scalar, sse2, avx2, avx512 };
inline constexpr Path kAllPaths[] = {Path::scalar, Path::sse2, Path::avx2, Path::avx512};

/// One compiled path: its name, its lane count and its entry points.
struct Entry {
  Path path;
  const char* name;
  std::size_t lanes;
  /// F for receivers that see the whole polygon on or in front of their tangent plane (no
  /// clipping), plain sum over the edges: the solver's rows.
  void (*form_factors)(const PolygonView& poly, const PointsView& receivers, double* F);
  /// The same F and Σ_k |term_k| / (2π) (the scale of its rounding error) into F_abs; the edge sum
  /// is compensated (Neumaier) above kPlainSumCorners corners: the view-factor cubature.
  void (*form_factors_bounded)(const PolygonView& poly, const PointsView& receivers, double* F, double* F_abs);
  /// detail::classify_receivers (facing.h).
  void (*classify_receivers)(const PointsView& receivers, const Vec3& ci, const Vec3& ni, const PolygonView& poly,
                             double eps, std::uint8_t* out);
  /// detail::classify_patch_pairs (facing.h).
  void (*classify_patch_pairs)(const detail::PatchPlanes& patches, std::size_t shooter, double eps,
                               std::uint8_t* out);
};

/// Up to this many corners a plain edge sum is as accurate as its terms; beyond, the bounded
/// kernel compensates it.
inline constexpr std::size_t kPlainSumCorners = 8;

[[nodiscard]] const char* path_name(Path path);
/// Whether this CPU (and OS) can run the path: scalar and sse2 always on x86-64.
[[nodiscard]] bool cpu_supports(Path path);
/// The compiled entry of a path, whether or not the CPU has it (call it only if cpu_supports).
[[nodiscard]] const Entry& entry(Path path);

/// What start-up chose and why.
struct Selection {
  Path path = Path::sse2;
  std::string requested;  // CELLRAD_CPU_PATH as given ("" when unset)
  bool refused = false;   // a path was requested and could not be honoured (unknown or missing)
};
[[nodiscard]] const Selection& selection();
/// The entry every solver kernel call goes through.
[[nodiscard]] const Entry& active();
// active_path(): the active entry's name (cellrad/solver/cpu_path.h).

}  // namespace cellrad::solver::kernel
