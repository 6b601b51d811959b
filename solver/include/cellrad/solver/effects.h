#pragma once
// Effect analysis before a solve: which effects the scene calls for (occlusion, interreflection,
// colour bands, near field, unreachable light), decided from the frozen scene alone, and the
// shooting options that leave the others out. Every skip gives the radiosity the full simulation
// gives (tests: skipped against forced, to 1e-12); it only saves work.
#include <cellrad/core/expected.h>
#include <cellrad/partition/frozen_scene.h>
#include <cellrad/solver/progressive.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace cellrad::solver {

struct EffectOptions {
  bool force = false;  // simulate every effect whatever the scene (`--force-effects`): the
                       // analysis still runs and reports, but nothing is skipped
};

/// One effect: whether the solve simulates it, why, and what deciding it took.
struct Effect {
  std::string name;    // "occlusion", "interreflection", "spectral_bands", "near_field", "unreachable_light"
  bool on = true;      // simulated (false: skipped, or for unreachable_light: no patch left out)
  bool skippable = false;  // apply_effects leaves it out when off (occlusion, interreflection,
                           // unreachable_light); the others are fixed before the solve
  std::string reason;  // one sentence, from the scene
  std::vector<std::pair<std::string, std::uint64_t>> work;  // counters, e.g. {"patches_tested", N}
};

struct EffectAnalysis {
  bool occlusion = true;        // false: no patch has scene points strictly behind its plane (a
                                // convex enclosure), so no patch can lie between two others
  bool interreflection = true;  // false: every ρ is 0: only emitters shoot, each once (exact)
  int bands = 3;                // the scene's bands (1: every material grey)
  std::vector<std::uint8_t> reachable;  // per patch: 1 unless provably no emitter's light can
                                        // reach it, directly or by reflection (empty: all 1)
  std::uint64_t unreachable_patches = 0;
  double unreachable_area_m2 = 0;
  bool forced = false;          // EffectOptions::force: found and reported, nothing left out
  std::vector<Effect> effects;  // in the order above, for printing and the report
  double seconds = 0;           // wall time of the analysis
};

/// Decides each effect (solver/src/effects.cpp says how). Errors: an empty scene.
[[nodiscard]] Expected<EffectAnalysis> analyse_effects(const partition::FrozenScene& scene,
                                                       const EffectOptions& options = {});

/// Leaves the effects `analysis` found unneeded out of `shooting` (the standard solver's options):
/// occlusion off, the tolerance 0 when nothing reflects (every emitter shoots once: exact), the
/// unreachable patches out of the row builds. With options.force nothing changes. The analysis
/// must outlive the solve (shooting keeps a pointer to its `reachable`).
void apply_effects(const EffectAnalysis& analysis, ShootingOptions& shooting);

}  // namespace cellrad::solver
