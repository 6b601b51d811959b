// The software rasterizer behind `cellrad render` (render.h), and the automatic camera.
#include <cellrad/core/vec3.h>
#include <cellrad/export/atomic_file.h>
#include <cellrad/export/render.h>
#include <cellrad/export/tolerances.h>
#include <cellrad/export/tone_map.h>

#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGWriter.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>
#include <vtkUnsignedCharArray.h>
#include <vtkXMLPolyDataReader.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <vector>

namespace cellrad::exporting {
namespace {

constexpr double kLogDecades = 2;  // --log: the colour map spans at most 100:1
// Samples per pixel: 3 x 3 up to kSupersampleMaxPixels (4 Mpixel: 36 M samples, ~1.2 GB of
// colour and depth), 1 above, so the largest image (kMaxPixels) needs ~0.5 GB.
constexpr int kSupersample = 3;
constexpr long long kSupersampleMaxPixels = 4LL << 20;
constexpr std::array<double, 3> kBackground{0.12, 0.12, 0.14};  // display values in [0, 1], as written
constexpr std::array<double, 3> kBackFace{0.22, 0.22, 0.25};    // the unlit back of a polygon

Vec3 point(const PolyMesh& m, PointId k) {
  const auto i = static_cast<std::size_t>(k);
  return {m.points[3 * i], m.points[3 * i + 1], m.points[3 * i + 2]};
}
Vec3 vec(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }
std::array<double, 3> arr(const Vec3& v) { return {v.x, v.y, v.z}; }

/// Newell's normal of polygon k (unnormalised: its length is twice the area).
Vec3 newell(const PolyMesh& m, std::size_t k) {
  Vec3 n{0, 0, 0};
  const auto b = m.offsets[k], e = m.offsets[k + 1];
  for (auto c = b; c < e; ++c) {
    const Vec3 p = point(m, m.corners[static_cast<std::size_t>(c)]);
    const Vec3 q = point(m, m.corners[static_cast<std::size_t>(c + 1 < e ? c + 1 : b)]);
    n = n + Vec3{(p.y - q.y) * (p.z + q.z), (p.z - q.z) * (p.x + q.x), (p.x - q.x) * (p.y + q.y)};
  }
  return n;
}

struct Box {
  Vec3 lo, hi;
};
Box bounds(const PolyMesh& m) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  Box b{{inf, inf, inf}, {-inf, -inf, -inf}};
  for (auto c : m.corners) {
    const Vec3 p = point(m, c);
    b.lo = {std::min(b.lo.x, p.x), std::min(b.lo.y, p.y), std::min(b.lo.z, p.z)};
    b.hi = {std::max(b.hi.x, p.x), std::max(b.hi.y, p.y), std::max(b.hi.z, p.z)};
  }
  return b;
}

/// The nearest polygon the ray o + t d (t > 0) meets, by fan triangles (Möller–Trumbore): its
/// index, or nullopt.
std::optional<std::size_t> first_hit(const PolyMesh& m, const Vec3& o, const Vec3& d) {
  double best = std::numeric_limits<double>::infinity();
  std::optional<std::size_t> hit;
  for (std::size_t k = 0; k < m.polygon_count(); ++k) {
    const auto b = m.offsets[k];
    const Vec3 p0 = point(m, m.corners[static_cast<std::size_t>(b)]);
    for (auto c = b + 1; c + 1 < m.offsets[k + 1]; ++c) {
      const Vec3 e1 = point(m, m.corners[static_cast<std::size_t>(c)]) - p0;
      const Vec3 e2 = point(m, m.corners[static_cast<std::size_t>(c + 1)]) - p0;
      const Vec3 pv = cross(d, e2);
      const double det = dot(e1, pv);
      if (det == 0) continue;  // parallel to the triangle (a tiny det only makes u or v out of range)
      const Vec3 tv = o - p0;
      const double u = dot(tv, pv) / det;
      if (u < 0 || u > 1) continue;
      const Vec3 qv = cross(tv, e1);
      const double v = dot(d, qv) / det;
      if (v < 0 || u + v > 1) continue;
      const double t = dot(e2, qv) / det;
      if (t > 0 && t < best) {
        best = t;
        hit = k;
      }
    }
  }
  return hit;
}

/// A corner in camera space (x right, y up, z forward) with its colour.
struct Vertex {
  double x, y, z;
  std::array<double, 3> c;
};

class Raster {
 public:
  Raster(int w, int h, const Camera& cam, double near)
      : w_(w), h_(h), near_(near), rgb_(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), kBackground),
        inv_z_(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), 0.0) {
    pos_ = vec(cam.position);
    fwd_ = normalize(vec(cam.focal) - pos_);
    right_ = normalize(cross(fwd_, vec(cam.up)));
    up_ = cross(right_, fwd_);
    focal_px_ = 0.5 * h / std::tan(0.5 * cam.view_angle_deg * std::numbers::pi / 180.0);
  }

  [[nodiscard]] Vertex to_camera(const Vec3& p, const std::array<double, 3>& c) const {
    const Vec3 d = p - pos_;
    return {dot(d, right_), dot(d, up_), dot(d, fwd_), c};
  }
  [[nodiscard]] bool faces_camera(const Vec3& p, const Vec3& n) const { return dot(n, pos_ - p) > 0; }

  /// Clips the convex polygon to z >= near (Sutherland–Hodgman) and fills it.
  void polygon(const std::vector<Vertex>& in) {
    std::vector<Vertex> v;
    for (std::size_t k = 0; k < in.size(); ++k) {
      const Vertex& a = in[k];
      const Vertex& b = in[(k + 1) % in.size()];
      if (a.z >= near_) v.push_back(a);
      if ((a.z >= near_) != (b.z >= near_)) {
        const double t = (near_ - a.z) / (b.z - a.z);
        Vertex m{a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), near_, {}};
        for (int i = 0; i < 3; ++i) m.c[i] = a.c[i] + t * (b.c[i] - a.c[i]);
        v.push_back(m);
      }
    }
    for (std::size_t k = 1; k + 1 < v.size(); ++k) triangle(v[0], v[k], v[k + 1]);
  }

  [[nodiscard]] const std::vector<std::array<double, 3>>& pixels() const { return rgb_; }

 private:
  void triangle(const Vertex& a, const Vertex& b, const Vertex& c) {
    struct S {
      double x, y, iz;
      std::array<double, 3> cz;  // colour / z: interpolates linearly on screen
    };
    auto project = [&](const Vertex& v) {
      const double iz = 1.0 / v.z;
      return S{0.5 * w_ + v.x * iz * focal_px_, 0.5 * h_ - v.y * iz * focal_px_, iz,
               {v.c[0] * iz, v.c[1] * iz, v.c[2] * iz}};
    };
    const S p[3] = {project(a), project(b), project(c)};
    const double area = (p[1].x - p[0].x) * (p[2].y - p[0].y) - (p[2].x - p[0].x) * (p[1].y - p[0].y);
    if (!(std::fabs(area) > 0)) return;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({p[0].x, p[1].x, p[2].x}))));
    const int x1 = std::min(w_ - 1, static_cast<int>(std::ceil(std::max({p[0].x, p[1].x, p[2].x}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({p[0].y, p[1].y, p[2].y}))));
    const int y1 = std::min(h_ - 1, static_cast<int>(std::ceil(std::max({p[0].y, p[1].y, p[2].y}))));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        // Barycentrics by edge functions; a pixel centre on an edge belongs to both sides.
        const double l0 = ((p[1].x - px) * (p[2].y - py) - (p[2].x - px) * (p[1].y - py)) / area;
        const double l1 = ((p[2].x - px) * (p[0].y - py) - (p[0].x - px) * (p[2].y - py)) / area;
        const double l2 = 1.0 - l0 - l1;
        if (l0 < 0 || l1 < 0 || l2 < 0) continue;
        const double iz = l0 * p[0].iz + l1 * p[1].iz + l2 * p[2].iz;
        const std::size_t k = static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(x);
        if (iz <= inv_z_[k]) continue;
        inv_z_[k] = iz;
        for (int i = 0; i < 3; ++i) rgb_[k][i] = (l0 * p[0].cz[i] + l1 * p[1].cz[i] + l2 * p[2].cz[i]) / iz;
      }
  }

  int w_, h_;
  double near_, focal_px_ = 1;
  Vec3 pos_, fwd_, right_, up_;
  std::vector<std::array<double, 3>> rgb_;
  std::vector<double> inv_z_;
};

/// A perceptually ordered colour map (viridis, 6 control points, linear between them), t in [0, 1].
std::array<double, 3> colormap(double t) {
  static constexpr std::array<std::array<double, 3>, 6> k{{{0.267, 0.005, 0.329}, {0.254, 0.265, 0.530},
                                                          {0.164, 0.471, 0.558}, {0.135, 0.659, 0.518},
                                                          {0.478, 0.821, 0.318}, {0.993, 0.906, 0.144}}};
  t = std::clamp(t, 0.0, 1.0) * 5.0;
  const auto i = std::min<std::size_t>(4, static_cast<std::size_t>(t));
  const double f = t - static_cast<double>(i);
  return {k[i][0] + f * (k[i + 1][0] - k[i][0]), k[i][1] + f * (k[i + 1][1] - k[i][1]),
          k[i][2] + f * (k[i + 1][2] - k[i][2])};
}

/// One scalar per tuple of `a`: the value, or the Rec.709 luminance of the first three components;
/// on log10 when `log` (values <= 0 give -inf: the lowest colour). Non-finite values read as 0.
std::vector<double> scalars(vtkDataArray* a, bool log) {
  const int nc = a->GetNumberOfComponents();
  std::vector<double> s(static_cast<std::size_t>(a->GetNumberOfTuples()));
  for (vtkIdType i = 0; i < a->GetNumberOfTuples(); ++i) {
    double v = nc >= 3 ? luminance(a->GetComponent(i, 0), a->GetComponent(i, 1), a->GetComponent(i, 2))
                       : a->GetComponent(i, 0);
    if (!std::isfinite(v)) v = 0;
    s[static_cast<std::size_t>(i)] = log ? (v > 0 ? std::log10(v) : -std::numeric_limits<double>::infinity()) : v;
  }
  return s;
}

/// Display colours (0..1, as shown) per point or per cell of `pd`, by `opt.color`.
struct Colors {
  std::vector<std::array<double, 3>> value;
  bool per_point = false;
};

Expected<Colors> colors(vtkPolyData* pd, const RenderOptions& opt, const std::filesystem::path& path) {
  vtkDataArray* a = pd->GetPointData()->GetArray(opt.color.c_str());
  Colors out;
  out.per_point = a != nullptr;
  if (!a) a = pd->GetCellData()->GetArray(opt.color.c_str());
  if (!a) {
    std::string names;
    for (auto* d : {static_cast<vtkFieldData*>(pd->GetPointData()), static_cast<vtkFieldData*>(pd->GetCellData())})
      for (int k = 0; k < d->GetNumberOfArrays(); ++k)
        if (d->GetArray(k) && names.find(std::string(" ") + d->GetArrayName(k) + ",") == std::string::npos)
          names += std::string(" ") + d->GetArrayName(k) + ",";
    if (!names.empty()) names.pop_back();
    return bad_input(path.string(), 0,
                     "no point or cell array '" + opt.color + "' to colour by; --color takes one of:" +
                         (names.empty() ? std::string(" (none: the file has no numeric array)") : names));
  }
  const vtkIdType n = a->GetNumberOfTuples();
  const int nc = a->GetNumberOfComponents();
  out.value.resize(static_cast<std::size_t>(n));
  if (opt.color == "color") {
    if (nc != 3) return bad_input(path.string(), 0, "array 'color' does not have 3 components");
    for (vtkIdType i = 0; i < n; ++i)
      for (int b = 0; b < 3; ++b) out.value[static_cast<std::size_t>(i)][b] = a->GetComponent(i, b) / 255.0;
    return out;
  }
  const auto s = scalars(a, opt.log_scale);
  // The range from the cells, weighted by their area when the file has one: the surfaces the
  // picture shows, not the many small patches of furniture or a lamp.
  vtkDataArray* cells = pd->GetCellData()->GetArray(opt.color.c_str());
  vtkDataArray* area = pd->GetCellData()->GetArray("area");
  std::vector<std::pair<double, double>> weighted;  // value, weight
  if (cells) {
    const auto cs = scalars(cells, opt.log_scale);
    const bool by_area = area && area->GetNumberOfTuples() == cells->GetNumberOfTuples();
    for (std::size_t i = 0; i < cs.size(); ++i)
      if (std::isfinite(cs[i]))
        weighted.emplace_back(cs[i], by_area ? std::max(area->GetComponent(static_cast<vtkIdType>(i), 0), 0.0) : 1.0);
  }
  if (weighted.empty())
    for (double v : s)
      if (std::isfinite(v)) weighted.emplace_back(v, 1.0);
  if (weighted.empty()) return bad_input(path.string(), 0, "array '" + opt.color + "' has no value to colour by");
  std::sort(weighted.begin(), weighted.end());
  double total = 0;
  for (const auto& [v, w] : weighted) total += w;
  auto percentile = [&](double q) {
    double sum = 0;
    for (const auto& [v, w] : weighted)
      if ((sum += w) >= q * total) return v;
    return weighted.back().first;
  };
  const double hi = percentile(0.98);
  // On log10, at most kLogDecades below the top: unlit corners (1e-6 of the walls) would
  // otherwise squeeze every lit surface into the top colour.
  const double lo = opt.log_scale ? std::max(percentile(0.02), hi - kLogDecades) : percentile(0.02);
  for (std::size_t i = 0; i < s.size(); ++i)
    out.value[i] = colormap(hi > lo ? (s[i] - lo) / (hi - lo) : 0.5);
  return out;
}

}  // namespace

Camera auto_camera(const PolyMesh& m, CameraMode mode) {
  const Box b = bounds(m);
  const Vec3 c = (b.lo + b.hi) * 0.5, e = b.hi - b.lo;
  const double r = std::max(0.5 * length(e), 1e-9);
  const std::array<double, 3> half{0.5 * e.x, 0.5 * e.y, 0.5 * e.z};
  int walls = 0, open_axis = -1;
  double open_sign = 0;
  for (int axis = 0; axis < 3; ++axis)
    for (double sign : {-1.0, 1.0}) {
      std::array<double, 3> d{0, 0, 0};
      d[axis] = sign;
      const auto hit = first_hit(m, c, vec(d));
      if (hit && dot(newell(m, *hit), vec(d)) < 0) {
        ++walls;
      } else {
        open_axis = axis;
        open_sign = sign;
      }
    }
  if (mode == CameraMode::Auto)
    mode = walls == 6 ? CameraMode::Inside : walls == 5 ? CameraMode::Opening : CameraMode::Outside;
  if (mode == CameraMode::Opening && open_axis < 0) mode = CameraMode::Outside;

  Camera cam;
  cam.focal = arr(c);
  if (mode == CameraMode::Inside) {
    // An upper corner, 8 % of the room in from each wall, looking at the centre.
    cam.position = {c.x + 0.42 * e.x, c.y + 0.30 * e.y, c.z + 0.42 * e.z};
    cam.view_angle_deg = 75;
  } else if (mode == CameraMode::Opening) {
    // On the axis through the open side, far enough for the opening to fill the view.
    cam.view_angle_deg = 40;
    double across = 0;
    for (int a = 0; a < 3; ++a)
      if (a != open_axis) across = std::max(across, half[static_cast<std::size_t>(a)]);
    const double dist = half[static_cast<std::size_t>(open_axis)] +
                        1.05 * across / std::tan(0.5 * cam.view_angle_deg * std::numbers::pi / 180.0);
    cam.position = arr(c);
    cam.position[static_cast<std::size_t>(open_axis)] += open_sign * dist;
    if (open_axis == 1) cam.up = {0, 0, -open_sign};  // looking down (or up) through the roof
  } else {
    // From above, front and right, the bounding sphere filling the view.
    cam.view_angle_deg = 30;
    const Vec3 dir = normalize(Vec3{0.8, 0.6, 1.4});
    const double dist = 1.05 * r / std::sin(0.5 * cam.view_angle_deg * std::numbers::pi / 180.0);
    cam.position = arr(c + dir * dist);
  }
  return cam;
}

Status render_png(const std::filesystem::path& vtp, const std::filesystem::path& png, const RenderOptions& opt) {
  if (opt.width < 1 || opt.height < 1 || opt.width > kMaxSide || opt.height > kMaxSide ||
      static_cast<long long>(opt.width) * opt.height > kMaxPixels)
    return bad_input(png.string(), 0, "image size must be 1..8192 pixels each way and at most 4096 x 4096 in all");
  const int ss = static_cast<long long>(opt.width) * opt.height <= kSupersampleMaxPixels ? kSupersample : 1;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(vtp, ec)) return bad_input(vtp.string(), 0, "no such file");
  vtkNew<vtkXMLPolyDataReader> reader;
  if (!reader->CanReadFile(vtp.c_str())) return bad_input(vtp.string(), 0, "not a VTK XML PolyData (.vtp) file");
  reader->SetFileName(vtp.c_str());
  reader->Update();
  vtkPolyData* pd = reader->GetOutput();
  if (reader->GetErrorCode() != 0 || !pd || !pd->GetPolys() || pd->GetNumberOfPolys() == 0)
    return bad_input(vtp.string(), 0, "no polygons could be read");
  auto col = colors(pd, opt, vtp);
  if (!col) return col.error();

  PolyMesh m;
  for (vtkIdType i = 0; i < pd->GetNumberOfPoints(); ++i) {
    double p[3];
    pd->GetPoint(i, p);
    m.points.insert(m.points.end(), {p[0], p[1], p[2]});
  }
  {
    vtkCellArray* polys = pd->GetPolys();
    vtkNew<vtkIdList> ids;
    polys->InitTraversal();
    while (polys->GetNextCell(ids)) m.add_polygon(std::vector<vtkIdType>(ids->begin(), ids->end()));
  }
  // Polygons come after any vertices and lines in VTK's cell numbering.
  const std::size_t cell0 = static_cast<std::size_t>(pd->GetNumberOfVerts() + pd->GetNumberOfLines());
  for (double v : m.points)
    if (!std::isfinite(v)) return bad_input(vtp.string(), 0, "a point coordinate is not finite");

  const Camera cam = auto_camera(m, opt.camera);
  const Box box = bounds(m);
  const int W = opt.width * ss, H = opt.height * ss;
  Raster raster(W, H, cam, tol::kRenderNearRel * std::max(length(box.hi - box.lo), 1e-9));
  std::vector<Vertex> poly;
  for (std::size_t k = 0; k < m.polygon_count(); ++k) {
    poly.clear();
    const Vec3 p0 = point(m, m.corners[static_cast<std::size_t>(m.offsets[k])]);
    const bool front = raster.faces_camera(p0, newell(m, k));
    for (auto c = m.offsets[k]; c < m.offsets[k + 1]; ++c) {
      const auto id = m.corners[static_cast<std::size_t>(c)];
      const auto& colour = !front           ? kBackFace
                           : col->per_point ? col->value[static_cast<std::size_t>(id)]
                                            : col->value[cell0 + k];
      poly.push_back(raster.to_camera(point(m, id), colour));
    }
    raster.polygon(poly);
  }

  // Box filter down to the requested size, into 8 bits (colours are display values already).
  vtkNew<vtkImageData> image;
  image->SetDimensions(opt.width, opt.height, 1);
  image->AllocateScalars(VTK_UNSIGNED_CHAR, 3);
  auto* out = static_cast<unsigned char*>(image->GetScalarPointer());
  const auto& px = raster.pixels();
  for (int y = 0; y < opt.height; ++y)
    for (int x = 0; x < opt.width; ++x) {
      std::array<double, 3> sum{0, 0, 0};
      for (int sy = 0; sy < ss; ++sy)
        for (int sx = 0; sx < ss; ++sx) {
          const auto& p = px[static_cast<std::size_t>(y * ss + sy) * static_cast<std::size_t>(W) +
                             static_cast<std::size_t>(x * ss + sx)];
          for (int i = 0; i < 3; ++i) sum[i] += p[i];
        }
      // VTK images start at the bottom row.
      unsigned char* o = out + 3 * (static_cast<std::size_t>(opt.height - 1 - y) * static_cast<std::size_t>(opt.width) +
                                    static_cast<std::size_t>(x));
      for (int i = 0; i < 3; ++i)
        o[i] = static_cast<unsigned char>(
            std::lround(255.0 * std::clamp(sum[i] / (ss * ss), 0.0, 1.0)));
    }
  vtkNew<vtkPNGWriter> writer;
  writer->WriteToMemoryOn();
  writer->SetInputData(image);
  writer->Write();
  vtkUnsignedCharArray* bytes = writer->GetResult();
  if (!bytes || bytes->GetNumberOfValues() == 0) return Error{ErrorKind::Io, "PNG encoding failed", png.string(), 0};
  return write_bytes_atomically(
      png, std::string_view(reinterpret_cast<const char*>(bytes->GetPointer(0)),
                            static_cast<std::size_t>(bytes->GetNumberOfValues())));
}

}  // namespace cellrad::exporting
