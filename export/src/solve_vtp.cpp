// `solve`'s .vtp: the patches with their radiometric arrays, names, display colours, smoothed
// point data and the run's provenance.
#include <cellrad/export/paraview_script.h>
#include <cellrad/export/poly_data.h>
#include <cellrad/export/render.h>
#include <cellrad/export/tone_map.h>
#include <cellrad/export/vtk_writer.h>

#include <array>
#include <cmath>
#include <numbers>
#include <string>

namespace cellrad::exporting {
namespace {

using Bands = std::array<std::vector<double>, 3>;

/// The first n values of each band, handed to the writer as they are (no interleaved copy).
DataArray rgb_array(const char* name, const Bands& v, std::size_t n) {
  return {name, 3, BandSpans{{std::span(v[0]).first(n), std::span(v[1]).first(n), std::span(v[2]).first(n)}}};
}

DataArray scalar(const char* name, double v) { return {name, 1, std::vector<double>{v}}; }

/// Shared points of the smoothed mesh. Around each frozen point the cells are grouped: a cell
/// joins the first group of its material all of whose cells' normals are within the crease angle
/// of its own (complete linkage, so no two cells of a group differ by the angle or more, however
/// finely a curve is tessellated), else starts a group. Each group is one output point.
struct SharedPoints {
  std::vector<PointId> corner_id;  // per frozen corner: its output point
  std::vector<std::uint32_t> source;    // per output point: the frozen point it sits on
};

SharedPoints share_points(const partition::FrozenScene& s, const std::vector<std::uint32_t>& material,
                          double crease_deg) {
  const std::size_t n = s.size(), np = s.px.size();
  const double cos_crease = std::cos(crease_deg * std::numbers::pi / 180.0);
  // Corners by frozen point (CSR), each list in patch order.
  std::vector<std::uint32_t> start(np + 1, 0), patch_of(s.corner_point.size());
  for (std::size_t i = 0; i < n; ++i)
    for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) {
      ++start[s.corner_point[c] + 1];
      patch_of[c] = static_cast<std::uint32_t>(i);
    }
  for (std::size_t p = 0; p < np; ++p) start[p + 1] += start[p];
  std::vector<std::uint32_t> fill(start.begin(), start.end() - 1), corners(s.corner_point.size());
  for (std::size_t i = 0; i < n; ++i)
    for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) corners[fill[s.corner_point[c]]++] = c;

  SharedPoints out;
  out.corner_id.resize(s.corner_point.size());
  std::vector<std::vector<std::uint32_t>> groups;  // patches of each group around one point
  for (std::size_t p = 0; p < np; ++p) {
    groups.clear();
    const auto first_id = static_cast<PointId>(out.source.size());
    for (auto k = start[p]; k < start[p + 1]; ++k) {
      const auto c = corners[k];
      const auto i = patch_of[c];
      std::size_t g = 0;
      for (; g < groups.size(); ++g) {
        if (material[groups[g].front()] != material[i]) continue;
        bool near = true;
        for (auto j : groups[g])
          near = near && s.nx[i] * s.nx[j] + s.ny[i] * s.ny[j] + s.nz[i] * s.nz[j] > cos_crease;
        if (near) break;
      }
      if (g == groups.size()) {
        groups.emplace_back();
        out.source.push_back(static_cast<std::uint32_t>(p));
      }
      groups[g].push_back(i);
      out.corner_id[c] = first_id + static_cast<PointId>(g);
    }
  }
  return out;
}

StringArray units() {
  return {"units",
          {"coordinates: m", "area: m^2",
           "radiosity, emission, unshot: W/m^2 per band (R, G, B), radiant exitance",
           "irradiance: W/m^2 per band, incident flux density (radiosity = emission + reflectance * irradiance)",
           "absorbed: W/m^2 per band, absorbed flux density = (1 - reflectance) * irradiance; times area: W",
           "luminance: W/m^2, Rec.709 weights 0.2126 R + 0.7152 G + 0.0722 B of radiosity",
           "reflectance: 1 per band", "color: sRGB 8-bit, tone-mapped radiosity (see color_tone_map)",
           "energy_*_W: W, averaged over the bands"}};
}

}  // namespace

Status write_vtp(const std::filesystem::path& path, const meshing::InputScene& in, const partition::FrozenScene& s,
                 const solver::Solution& sol, const SolveVtpOptions& opt) {
  const std::size_t n = s.size();
  auto bad = [&](const std::string& why) { return Error{ErrorKind::SolverFailure, why, path.string(), 0}; };
  for (int b = 0; b < 3; ++b)
    if (sol.radiosity[b].size() != n || sol.irradiance[b].size() != n || sol.unshot[b].size() != n)
      return bad("solution does not match the scene");
  for (int b = 0; b < 3; ++b)
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(sol.radiosity[b][i]) || !std::isfinite(sol.irradiance[b][i]) ||
          !std::isfinite(sol.unshot[b][i]))
        return bad("refusing to write a non-finite radiosity, irradiance or unshot radiosity");
  if (!(opt.crease_angle_deg >= 0 && opt.crease_angle_deg <= 180)) return bad("crease angle outside [0, 180] degrees");
  std::vector<std::uint32_t> material(n), group(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto f = s.source_face[i];
    if (f >= in.face_count() || in.face_material[f] >= in.materials.size() || in.face_group[f] >= in.groups.size())
      return bad("patch " + std::to_string(i) + " names no input face, material or group");
    material[i] = in.face_material[f];
    group[i] = in.face_group[f];
  }

  // Per cell. Arrays are built interleaved (x0 y0 z0 x1 ...) where nothing else needs them, and
  // write_polydata hands them to VTK as they are: at 10^6 patches every full copy is 24 MB an array.
  std::vector<double> absorbed(3 * n);
  for (std::size_t i = 0; i < n; ++i)
    for (int b = 0; b < 3; ++b)
      absorbed[3 * i + static_cast<std::size_t>(b)] = (1.0 - s.reflectance[b][i]) * sol.irradiance[b][i];
  std::vector<double> lum(n), area(s.area.begin(), s.area.begin() + static_cast<std::ptrdiff_t>(n));
  std::vector<std::uint8_t> emits(n), color(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    lum[i] = luminance(sol.radiosity[0][i], sol.radiosity[1][i], sol.radiosity[2][i]);
    emits[i] = s.emission[0][i] > 0 || s.emission[1][i] > 0 || s.emission[2][i] > 0;
  }
  const ToneMap tone = tone_map_for(lum, area, emits);
  auto put_color = [&](std::size_t i, const std::array<double, 3>& rgb) {
    const auto c = tone(rgb);
    for (int b = 0; b < 3; ++b) color[3 * i + static_cast<std::size_t>(b)] = c[static_cast<std::size_t>(b)];
  };
  for (std::size_t i = 0; i < n; ++i) put_color(i, {sol.radiosity[0][i], sol.radiosity[1][i], sol.radiosity[2][i]});
  std::vector<std::int32_t> face(n), cell(n), mat_id(n), group_id(n);
  for (std::size_t i = 0; i < n; ++i) {
    face[i] = static_cast<std::int32_t>(s.source_face[i]);
    mat_id[i] = static_cast<std::int32_t>(material[i]);
    group_id[i] = static_cast<std::int32_t>(group[i]);
  }
  // The per-patch names: the scene's tables and one index per patch (checked above).
  StringArray mat_name{"material", {}, {}}, group_name{"group", in.groups, std::move(group)};
  for (const auto& m : in.materials) mat_name.values.push_back(m.name);
  for (std::size_t l = 0; l < s.cells.size(); ++l)
    for (auto i = s.cells[l].begin; i < s.cells[l].end; ++i) cell[i] = static_cast<std::int32_t>(l);

  // Points, and the point data: area-weighted means over the cells sharing each point.
  auto shared = share_points(s, material, opt.crease_angle_deg);
  mat_name.index = std::move(material);
  const std::size_t np = shared.source.size();
  PolyMesh mesh;
  mesh.points.reserve(3 * np);
  for (const auto p : shared.source)
    mesh.points.insert(mesh.points.end(), {s.px[p] + s.origin.x, s.py[p] + s.origin.y, s.pz[p] + s.origin.z});
  mesh.corners = std::move(shared.corner_id);
  mesh.offsets.assign(s.corner_offset.begin(), s.corner_offset.begin() + static_cast<std::ptrdiff_t>(n + 1));
  std::vector<double> pr(3 * np, 0.0), ph(3 * np, 0.0), plum(np);  // interleaved R G B per point
  std::vector<std::uint8_t> pcolor(3 * np);
  {
    std::vector<double> w(np, 0.0);
    for (std::size_t i = 0; i < n; ++i)
      for (auto c = s.corner_offset[i]; c < s.corner_offset[i + 1]; ++c) {
        const auto p = static_cast<std::size_t>(mesh.corners[c]);
        w[p] += s.area[i];
        for (std::size_t b = 0; b < 3; ++b) {
          pr[3 * p + b] += s.area[i] * sol.radiosity[b][i];
          ph[3 * p + b] += s.area[i] * sol.irradiance[b][i];
        }
      }
    for (std::size_t p = 0; p < np; ++p) {
      for (std::size_t b = 0; b < 3; ++b) {
        pr[3 * p + b] = w[p] > 0 ? pr[3 * p + b] / w[p] : 0.0;
        ph[3 * p + b] = w[p] > 0 ? ph[3 * p + b] / w[p] : 0.0;
      }
      plum[p] = luminance(pr[3 * p], pr[3 * p + 1], pr[3 * p + 2]);
      const auto c = tone({pr[3 * p], pr[3 * p + 1], pr[3 * p + 2]});
      for (std::size_t b = 0; b < 3; ++b) pcolor[3 * p + b] = c[b];
    }
  }

  mesh.cell_arrays = {{"luminance", 1, std::move(lum)},
                      rgb_array("radiosity", sol.radiosity, n),
                      rgb_array("irradiance", sol.irradiance, n),
                      {"absorbed", 3, std::move(absorbed)},
                      rgb_array("unshot", sol.unshot, n),
                      rgb_array("emission", s.emission, n),
                      rgb_array("reflectance", s.reflectance, n),
                      {"color", 3, std::move(color)},
                      {"area", 1, std::move(area)},
                      {"material_id", 1, std::move(mat_id)},
                      {"group_id", 1, std::move(group_id)},
                      {"source_face", 1, std::move(face)},
                      {"subscene", 1, std::move(cell)}};
  mesh.cell_strings = {std::move(mat_name), std::move(group_name)};
  mesh.point_arrays = {{"luminance", 1, std::move(plum)}, {"radiosity", 3, std::move(pr)},
                       {"irradiance", 3, std::move(ph)}, {"color", 3, std::move(pcolor)}};

  // Field data: what the numbers mean and how they were made.
  StringArray materials{"material_names", {}}, groups{"group_names", {}}, settings{"settings", {}};
  for (const auto& m : in.materials) materials.values.push_back(m.name);
  groups.values = in.groups;
  for (const auto& [k, v] : opt.provenance.settings) settings.values.push_back(k + "=" + v);
  mesh.field_strings = {units(),
                        {"cellrad_version", {opt.provenance.version}},
                        {"command_line", {opt.provenance.command_line}},
                        std::move(settings),
                        std::move(materials),
                        std::move(groups),
                        {"color_tone_map", {tone.describe()}}};
  const auto& e = sol.energy;
  mesh.field_arrays = {{"shots", 1, std::vector<double>{static_cast<double>(sol.shots)}},
                       {"converged", 1, std::vector<std::int32_t>{sol.converged ? 1 : 0}},
                       scalar("unshot_fraction", sol.unshot_fraction),
                       {"bands", 1, std::vector<std::int32_t>{sol.bands}},
                       scalar("energy_emitted_W", e.emitted),
                       scalar("energy_absorbed_W", e.absorbed),
                       scalar("energy_escaped_W", e.escaped),
                       scalar("energy_unshot_W", e.unshot),
                       scalar("energy_in_flight_W", e.in_flight),
                       scalar("energy_imbalance_W", e.imbalance()),
                       scalar("color_exposure", tone.exposure),
                       scalar("crease_angle_deg", opt.crease_angle_deg)};
  if (auto st = write_polydata(path, mesh); !st) return st;
  if (opt.paraview_script.empty()) return {};
  return write_paraview_script(opt.paraview_script, path, auto_camera(mesh));
}

}  // namespace cellrad::exporting
