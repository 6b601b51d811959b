// Differential test: on well-formed files, cellrad's OFF/PLY/STL readers and OpenMesh's agree on
// every vertex (to float, which is what OpenMesh keeps) and every face. OpenMesh is the reference
// for well-formed input only: it reads coordinates as float and accepts malformed files (see
// docs/robustness.md), which is why cellrad parses these formats itself.
#include <cellrad/testing/files.h>

#include <cellrad/meshing/mesh_readers.h>

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <boost/test/unit_test.hpp>

#include <array>
#include <cstring>
#include <fstream>

using namespace cellrad;

namespace {

/// Collects OpenMesh's vertices and faces as they are read, without building a half-edge mesh
/// (which would drop non-manifold faces).
struct Soup : OpenMesh::IO::BaseImporter {
  using VH = OpenMesh::VertexHandle;
  std::vector<std::array<double, 3>> v;
  std::vector<std::vector<int>> f;
  VH add_vertex(const OpenMesh::Vec3f& p) override { v.push_back({p[0], p[1], p[2]}); return VH(int(v.size()) - 1); }
  VH add_vertex(const OpenMesh::Vec3d& p) override { v.push_back({p[0], p[1], p[2]}); return VH(int(v.size()) - 1); }
  VH add_vertex() override { v.push_back({0, 0, 0}); return VH(int(v.size()) - 1); }
  void set_point(VH h, const OpenMesh::Vec3f& p) override { v[h.idx()] = {p[0], p[1], p[2]}; }
  OpenMesh::FaceHandle add_face(const VHandles& h) override {
    std::vector<int> r;
    for (auto x : h) r.push_back(x.idx());
    f.push_back(r);
    return OpenMesh::FaceHandle(int(f.size()) - 1);
  }
  OpenMesh::HalfedgeHandle add_edge(VH, VH) override { return OpenMesh::HalfedgeHandle(); }
  OpenMesh::FaceHandle add_face(OpenMesh::HalfedgeHandle) override { return OpenMesh::FaceHandle(); }
  void add_face_texcoords(OpenMesh::FaceHandle, VH, const std::vector<OpenMesh::Vec2f>&) override {}
  void add_face_texcoords(OpenMesh::FaceHandle, VH, const std::vector<OpenMesh::Vec3f>&) override {}
  void set_face_texindex(OpenMesh::FaceHandle, int) override {}
  void set_halfedge(VH, OpenMesh::HalfedgeHandle) override {}
  void set_normal(VH, const OpenMesh::Vec3f&) override {}
  void set_normal(VH, const OpenMesh::Vec3d&) override {}
  void set_color(VH, const OpenMesh::Vec3uc&) override {}
  void set_color(VH, const OpenMesh::Vec4uc&) override {}
  void set_color(VH, const OpenMesh::Vec3f&) override {}
  void set_color(VH, const OpenMesh::Vec4f&) override {}
  void set_texcoord(VH, const OpenMesh::Vec2f&) override {}
  void set_status(VH, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_next(OpenMesh::HalfedgeHandle, OpenMesh::HalfedgeHandle) override {}
  void set_face(OpenMesh::HalfedgeHandle, OpenMesh::FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(OpenMesh::HalfedgeHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(VH, const OpenMesh::Vec3f&) override {}
  void set_texcoord(OpenMesh::HalfedgeHandle, const OpenMesh::Vec3f&) override {}
  void set_status(OpenMesh::HalfedgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec3f&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec4f&) override {}
  void set_status(OpenMesh::EdgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_normal(OpenMesh::FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_normal(OpenMesh::FaceHandle, const OpenMesh::Vec3d&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec4f&) override {}
  void set_status(OpenMesh::FaceHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}
  size_t n_vertices() const override { return v.size(); }
  size_t n_faces() const override { return f.size(); }
  size_t n_edges() const override { return 0; }
};

template <class T>
std::string raw(T x) {
  std::string s(sizeof(T), '\0');
  std::memcpy(s.data(), &x, sizeof(T));
  return s;
}

}  // namespace

BOOST_AUTO_TEST_CASE(readers_agree_with_openmesh_on_well_formed_files) {
  omerr().disable();
  omlog().disable();
  namespace t = cellrad::testing;
  // An L-shaped hexagon and a triangle, with coordinates that are floats (exact in both readers).
  const std::string off = "OFF\n7 2 0\n0 0 0\n2 0 0\n2 1 0\n1 1 0\n1 2 0\n0 2 0\n0.5 0.25 3.125\n6 0 1 2 3 4 5\n3 0 1 6\n";
  std::string ply = "ply\nformat ascii 1.0\nelement vertex 7\nproperty float x\nproperty float y\nproperty float z\n"
                    "element face 2\nproperty list uchar int vertex_indices\nend_header\n";
  ply += off.substr(off.find("0 0 0\n"));
  std::string bin = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                    "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  for (float c : {0.f, 0.f, 0.f, 1.5f, 0.f, 0.f, 0.f, 2.25f, -1.f}) bin += raw(c);
  bin += raw(std::uint8_t{3});
  for (std::int32_t i : {0, 1, 2}) bin += raw(i);
  const std::string stl = "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0.5\nendloop\nendfacet\n"
                          "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 1 0.5\nvertex 0 1 0\nendloop\nendfacet\nendsolid s\n";
  std::string stlb(80, ' ');
  stlb += raw(std::uint32_t{2});
  for (const auto& tri : {std::array<float, 9>{0, 0, 0, 1, 0, 0, 1, 1, 0.5f}, std::array<float, 9>{0, 0, 0, 1, 1, 0.5f, 0, 1, 0}}) {
    for (int k = 0; k < 3; ++k) stlb += raw(0.f);
    for (float c : tri) stlb += raw(c);
    stlb += raw(std::uint16_t{0});
  }
  const std::pair<std::string, std::string> files[] = {
      {"om.off", off}, {"om.ply", ply}, {"omb.ply", bin}, {"om.stl", stl}, {"omb.stl", stlb}};
  for (const auto& [name, text] : files) {
    std::ofstream(t::scratch() / name, std::ios::binary) << text;
    const auto path = t::scratch() / name;
    BOOST_TEST_INFO(name);
    const std::string ext = path.extension().string();
    auto mine = ext == ".off" ? meshing::read_off(path) : ext == ".ply" ? meshing::read_ply(path) : meshing::read_stl(path);
    BOOST_REQUIRE_MESSAGE(mine.ok(), (mine.ok() ? "" : mine.error().to_string()));
    Soup theirs;
    OpenMesh::IO::Options opt;
    BOOST_REQUIRE(OpenMesh::IO::IOManager().read(path.string(), theirs, opt));
    BOOST_REQUIRE(theirs.f.size() == mine->face_count());
    for (std::size_t f = 0; f < mine->face_count(); ++f) {
      BOOST_REQUIRE(theirs.f[f].size() == mine->face_size(f));
      for (std::size_t k = 0; k < mine->face_size(f); ++k) {
        // Compare positions, not indices: the STL readers share corners in their own ways.
        const Vec3 a = mine->face_vertex(f, k);
        const auto& b = theirs.v[theirs.f[f][k]];
        BOOST_TEST(static_cast<float>(a.x) == b[0]);
        BOOST_TEST(static_cast<float>(a.y) == b[1]);
        BOOST_TEST(static_cast<float>(a.z) == b[2]);
      }
    }
  }
}
