#pragma once
// OUT.pvpython.py beside a solve's OUT.vtp: opens it in ParaView with the colouring that shows
// the scene (the tone-mapped `color` point array as is, Map Scalars off, lighting off) and the
// camera `cellrad render` would use. `pvpython OUT.pvpython.py` shows it; `--png F.png [--size
// WxH]` saves a picture instead; `--luminance` colours by `luminance` on a log scale;
// `paraview --script=OUT.pvpython.py` opens it in the GUI.
#include <cellrad/core/expected.h>
#include <cellrad/export/render.h>

#include <filesystem>

namespace cellrad::exporting {

/// OUT.pvpython.py for OUT.vtp.
[[nodiscard]] std::filesystem::path paraview_script_path(const std::filesystem::path& vtp);

/// Writes the script (atomically). It opens `vtp` by its name beside the script, so the two
/// can be moved together, else by the absolute path it had when written.
[[nodiscard]] Status write_paraview_script(const std::filesystem::path& script, const std::filesystem::path& vtp,
                                           const Camera& camera);

}  // namespace cellrad::exporting
