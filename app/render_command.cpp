#include "commands.h"

#include <cellrad/export/atomic_file.h>
#include <cellrad/export/render.h>

#include <cstdio>
#include <filesystem>
#include <memory>

namespace fs = std::filesystem;

namespace cellrad::app {
namespace {

struct RenderArgs {
  std::string vtp, png, camera = "auto", size = "1024x768", color = "color";
  bool log = false;
};

int run(const RenderArgs& a) {
  exporting::RenderOptions o{.color = a.color, .log_scale = a.log};
  int w = 0, h = 0;
  char x = 0, rest = 0;
  if (std::sscanf(a.size.c_str(), "%d%c%d%c", &w, &x, &h, &rest) != 3 || x != 'x' || w < 1 || h < 1 ||
      w > exporting::kMaxSide || h > exporting::kMaxSide || static_cast<long long>(w) * h > exporting::kMaxPixels)
    return fail(bad_input("", 0, "--size must be WxH, each in [1, 8192] and W x H at most 4096 x 4096, got '" +
                                     a.size + "'"));
  o.width = w;
  o.height = h;
  o.camera = a.camera == "outside" ? exporting::CameraMode::Outside
             : a.camera == "opening" ? exporting::CameraMode::Opening
             : a.camera == "inside"  ? exporting::CameraMode::Inside
                                     : exporting::CameraMode::Auto;
  const fs::path png(a.png);
  if (png.extension() != ".png") return fail(bad_input(png.string(), 0, "-o must end in .png"));
  const exporting::OutputTarget outs[] = {{png, "-o"}};
  const std::string inputs[] = {a.vtp};
  if (auto st = exporting::check_output_targets(outs, inputs); !st) return fail(st.error());
  if (auto st = exporting::render_png(a.vtp, png, o); !st) return fail(st.error());
  return kExitOk;
}

}  // namespace

Command add_render(CLI::App& app) {
  auto args = std::make_shared<RenderArgs>();
  auto* sub = app.add_subcommand("render", "draw a .vtp (e.g. solve's output) to a PNG, without a display");
  sub->add_option("vtp", args->vtp, "VTK XML PolyData input")->required();
  sub->add_option("-o,--output", args->png, "PNG output")->required();
  sub->add_option("--camera", args->camera,
                  "auto: inside a closed room (from an upper corner), through the open side of a room open on one "
                  "side, else outside (3/4 view from above); or one of those: inside, opening, outside")
      ->default_val("auto")->check(CLI::IsMember({"auto", "inside", "opening", "outside"}));
  sub->add_option("--size", args->size, "image size WxH in pixels")->default_val("1024x768");
  sub->add_option("--color", args->color,
                  "color: the tone-mapped 'color' array as is; or an array name (luminance, radiosity, irradiance, "
                  "...) through a colour map over its area-weighted 2nd..98th percentile")
      ->default_val("color");
  sub->add_flag("--log", args->log, "colour map on a log10 scale, at most 2 decades (with --color ARRAY)");
  return {sub, [args] { return run(*args); }};
}

}  // namespace cellrad::app
