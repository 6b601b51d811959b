#pragma once
// A ParaView data collection (.pvd): the snapshots of one solve as a time series, so ParaView
// plays the convergence (its time steps are the shot counts). Written atomically.
#include <cellrad/core/expected.h>

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>

namespace cellrad::exporting {

struct PvdEntry {
  std::int64_t timestep = 0;  // the shot count the snapshot was taken at
  std::string file;           // relative to the .pvd's folder
};

/// `<VTKFile type="Collection">` listing `entries` in the order given (file names XML-escaped).
[[nodiscard]] Status write_pvd(const std::filesystem::path& path, std::span<const PvdEntry> entries);

}  // namespace cellrad::exporting
