#pragma once
// Per input group, the absorbed power (band mean, W) of a solution's irradiance, written as the
// rows (kind,name,absorbed_W) bench/group_error.py and bench/richardson.py read.
#include <cellrad/meshing/scene.h>
#include <cellrad/partition/frozen_scene.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

namespace cellrad::bench {

inline void write_group_csv(const std::string& path, const meshing::InputScene& in, const partition::FrozenScene& s,
                            const std::array<std::vector<double>, 3>& irradiance) {
  std::vector<double> w(in.groups.size(), 0.0);
  for (std::size_t i = 0; i < s.size(); ++i)
    for (int b = 0; b < 3; ++b) w[in.face_group[s.source_face[i]]] += (1 - s.reflectance[b][i]) * irradiance[b][i] * s.area[i] / 3;
  std::ofstream f(path);
  f << "kind,name,absorbed_W\n";
  char buf[64];
  for (std::size_t g = 0; g < w.size(); ++g)
    if (w[g] > 0) {
      std::snprintf(buf, sizeof buf, "%.17g", w[g]);
      f << "group," << in.groups[g] << "," << buf << "\n";
    }
}

}  // namespace cellrad::bench
