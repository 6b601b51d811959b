#pragma once
// `cellrad render`: a .vtp to a PNG without a display. Debian 12's VTK 9.1 renders only through
// X11 (vtkXOpenGLRenderWindow; built without EGL and OSMesa), so a machine without a display
// (CI) cannot use VTK's renderer: this is a small software z-buffer rasterizer instead (convex
// polygons, near-plane clipping, perspective-correct colours, 3x3 supersampling up to 4 Mpixel), PNG through
// vtkPNGWriter. Deterministic: the same file and options give the same bytes.
#include <cellrad/core/expected.h>
#include <cellrad/export/poly_data.h>

#include <array>
#include <filesystem>
#include <string>

namespace cellrad::exporting {

/// Where a picture is taken from (input coordinates, m; y is up, as in cellrad's scenes).
struct Camera {
  std::array<double, 3> position{}, focal{}, up{0, 1, 0};
  double view_angle_deg = 40;  // vertical field of view
};

enum class CameraMode {
  Auto,     // Inside for a closed room, Opening for a room open on one side, else Outside
  Outside,  // a 3/4 view from above and outside, framing the bounding box
  Opening,  // through the one open side of the bounding box, framing it (the Cornell view)
  Inside,   // from an upper corner inside the room, looking at its centre, wide angle
};

/// The camera of `mode` for the polygons of `mesh`. Auto looks along the six axes from the
/// bounding-box centre: the first polygon each ray meets facing the centre counts as a wall.
/// Six walls: Inside; five: Opening (through the missing one); fewer: Outside.
[[nodiscard]] Camera auto_camera(const PolyMesh& mesh, CameraMode mode = CameraMode::Auto);

/// The largest image: 8192 pixels a side, 4096 x 4096 pixels in all.
inline constexpr int kMaxSide = 8192;
inline constexpr long long kMaxPixels = 4096LL * 4096;

struct RenderOptions {
  int width = 1024, height = 768;  // pixels
  CameraMode camera = CameraMode::Auto;
  /// "color": the tone-mapped uint8 `color` array as is (point data when present: smooth);
  /// any other array name: that array through a colour map (3 components: their Rec.709
  /// luminance) between its 2nd and 98th percentile over the cells, weighted by the cell array
  /// `area` when there is one, so neither a lamp nor many small dark patches set the range.
  std::string color = "color";
  bool log_scale = false;  // colour map on log10, at most 2 decades below the top (values
                           // below, and <= 0, take the lowest colour)
};

/// Renders `vtp` to `png` (atomically). A file that does not read, has no polygons or no array
/// `options.color` is a BadInput Error naming the file.
[[nodiscard]] Status render_png(const std::filesystem::path& vtp, const std::filesystem::path& png,
                                const RenderOptions& options);

}  // namespace cellrad::exporting
