#pragma once
// Shared by the suites above meshing: load + mesh + freeze a scene (Boost.Test assertions).
#include <cellrad/testing/files.h>

#include <cellrad/meshing/mesher.h>
#include <cellrad/meshing/obj_reader.h>
#include <cellrad/partition/freeze.h>

#include <boost/test/unit_test.hpp>

namespace cellrad::testing {

/// The scene as read and as frozen (the writers need the input's names).
struct Loaded {
  meshing::InputScene input;
  partition::FrozenScene scene;
};

inline Loaded load(const std::filesystem::path& path, double patch_size) {
  auto in = meshing::read_obj(path, {.require_emitter = false});
  BOOST_REQUIRE_MESSAGE(in.ok(), (in.ok() ? std::string() : in.error().to_string()));
  auto m = meshing::mesh_scene(*in, {.patch_size = patch_size});
  BOOST_REQUIRE(m.ok());
  auto f = partition::freeze(*in, m->patches);
  BOOST_REQUIRE(f.ok());
  return {std::move(*in), std::move(f->scene)};
}

inline partition::FrozenScene frozen(const std::filesystem::path& path, double patch_size) {
  return load(path, patch_size).scene;
}

}  // namespace cellrad::testing
