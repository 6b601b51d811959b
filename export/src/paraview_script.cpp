#include <cellrad/export/atomic_file.h>
#include <cellrad/export/paraview_script.h>

#include <cstdio>
#include <string>

namespace cellrad::exporting {
namespace {

/// A Python string literal of `s` (repr-style escaping of backslash and quote).
std::string py_string(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\\' || c == '\'') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out + "'";
}

std::string py_vec(const std::array<double, 3>& v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "[%.9g, %.9g, %.9g]", v[0], v[1], v[2]);
  return buf;
}

std::string py_num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", x);
  return buf;
}

}  // namespace

std::filesystem::path paraview_script_path(const std::filesystem::path& vtp) {
  auto p = vtp;
  p.replace_extension(".pvpython.py");
  return p;
}

Status write_paraview_script(const std::filesystem::path& script, const std::filesystem::path& vtp,
                             const Camera& cam) {
  std::error_code ec;
  const auto absolute = std::filesystem::absolute(vtp, ec);
  std::string s;
  s += "# Written by cellrad solve: opens " + vtp.filename().string() + " in ParaView, coloured so the scene shows.\n";
  s += R"(#   pvpython THIS.py                      an interactive window
#   pvpython THIS.py --png F.png [--size 1024x768]   a picture, then exit
#   pvpython THIS.py --luminance           colour by `luminance` (W/m^2) on a log scale instead
#   paraview --script=THIS.py              the ParaView GUI
# Default colouring: the point array `color`, cellrad's tone-mapped radiosity (field data
# `color_tone_map`), shown as is (Map Scalars off) with lighting off: the radiosity is the light.
import os
import sys

from paraview.simple import *  # noqa: F401,F403

NAME = )" + py_string(vtp.filename().string()) + "\nWRITTEN_AT = " + py_string(absolute.string()) + R"(

def find_file():
    try:
        here = os.path.dirname(os.path.abspath(__file__))
        beside = os.path.join(here, NAME)
        if os.path.exists(beside):
            return beside
    except NameError:  # paraview --script may run it without __file__
        pass
    return WRITTEN_AT

args = sys.argv[1:]
reader = XMLPolyDataReader(registrationName=NAME, FileName=[find_file()])
view = GetActiveViewOrCreate('RenderView')
display = Show(reader, view)
display.Representation = 'Surface'
display.Ambient = 1.0
display.Diffuse = 0.0
if '--luminance' in args:
    ColorBy(display, ('POINTS', 'luminance'))
    lut = GetColorTransferFunction('luminance')
    lut.ApplyPreset('Inferno (matplotlib)', True)
    # The range: from 1/30 to 30x the log-average luminance of the lit walls (key / exposure).
    exposure = reader.FieldData['color_exposure'].GetRange()[0]
    mid = 0.18 / exposure
    lut.AutomaticRescaleRangeMode = 'Never'
    lut.RescaleTransferFunction(mid / 30.0, mid * 30.0)
    lut.UseLogScale = 1
    display.SetScalarBarVisibility(view, True)
else:
    ColorBy(display, ('POINTS', 'color'))
    display.MapScalars = 0
view.OrientationAxesVisibility = 0
view.CameraPosition = )" + py_vec(cam.position) + R"(
view.CameraFocalPoint = )" + py_vec(cam.focal) + R"(
view.CameraViewUp = )" + py_vec(cam.up) + R"(
view.CameraViewAngle = )" + py_num(cam.view_angle_deg) + R"(
Render(view)
if '--png' in args:
    size = [1024, 768]
    if '--size' in args:
        size = [int(x) for x in args[args.index('--size') + 1].split('x')]
    SaveScreenshot(args[args.index('--png') + 1], view, ImageResolution=size)
elif __name__ == '__main__' and not hasattr(sys, 'ps1') and 'paraview' not in os.path.basename(sys.executable):
    Interact(view)
)";
  return write_text_atomically(script, s);
}

}  // namespace cellrad::exporting
