// The rules of `solve --target-error`, from the sweeps of docs/accuracy.md (worst group power
// error against the exact-shadow reference at diagonal / 40, tolerance 1e-7; max over the scenes).
#include <cellrad/pipeline/accuracy.h>

#include <array>
#include <cstdio>

namespace cellrad::pipeline {
namespace {

// Measured by `cellrad sweep` on the data scenes (docs/accuracy.md): cornell_box (--threads 2),
// room_model (--tolerances 1e-2,1e-3), bunny_room and largeroom_model (--divisions 10,20,40
// --tolerances 1e-3); the expected error is the largest over the scenes measured. Settings on the
// room's Pareto front, each slower than the one before. The diag/40 rules are on the reference's
// own mesh, so their numbers hold the visibility and tolerance error only, not the discretisation
// error below diagonal / 40 (docs/accuracy.md says how large that may be).
constexpr std::array<AccuracyRule, 4> kRules{{
    {10, 1e-3, solver::Shadows::Ray, 1.45e-1,
     "cornell_box 1.92e-2, room_model 1.15e-1, bunny_room 2.20e-2, largeroom_model 1.45e-1"},
    {20, 1e-3, solver::Shadows::Ray, 1.44e-1,
     "cornell_box 1.19e-2, room_model 5.54e-2, bunny_room 3.85e-3, largeroom_model 1.44e-1"},
    {40, 1e-3, solver::Shadows::Ray, 1.65e-2,
     "cornell_box 8.16e-4, room_model 1.65e-2, bunny_room 1.73e-3, largeroom_model 1.44e-2"},
    {40, 1e-3, solver::Shadows::Exact, 3.46e-3,
     "cornell_box 1.54e-3, room_model 3.46e-3, bunny_room 2.21e-3; largeroom_model not measured"},
}};

std::string sci(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2g", x);
  return b;
}

std::string describe(const AccuracyRule& r) {
  return "patch size diagonal / " + sci(r.patch_divisions) + ", tolerance " + sci(r.tolerance) + ", shadows " +
         (r.shadows == solver::Shadows::Exact ? "exact" : "ray");
}

}  // namespace

std::span<const AccuracyRule> accuracy_rules() { return kRules; }

AccuracyChoice choose_accuracy(double target_error) {
  for (const auto& r : kRules)
    if (r.expected_error <= target_error)
      return {r, true,
              describe(r) + ": the cheapest setting whose worst group power error was within " + sci(target_error) +
                  " on every scene swept (" + r.measured + "; docs/accuracy.md)"};
  const AccuracyRule* best = &kRules[0];
  for (const auto& r : kRules)
    if (r.expected_error < best->expected_error) best = &r;
  return {*best, false,
          describe(*best) + ": no swept setting reached " + sci(target_error) + " on every scene; this one came closest (" +
              best->measured + "), so expect about " + sci(best->expected_error)};
}

}  // namespace cellrad::pipeline
