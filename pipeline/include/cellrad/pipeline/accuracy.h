#pragma once
// `solve --target-error E`: the cheapest setting the sweeps (`cellrad sweep`, docs/accuracy.md)
// found within E, from rules measured on the data scenes, with the error it is expected to reach.
#include <cellrad/solver/progressive.h>

#include <span>
#include <string>

namespace cellrad::pipeline {

/// One rung of the measured ladder: a setting and the worst group power error it reached against
/// the exact-shadow reference (diagonal / 40, tolerance 1e-7) on every scene swept.
struct AccuracyRule {
  double patch_divisions = 40;   // patch size = bounding-box diagonal / this
  double tolerance = 1e-3;       // unshot / emitted power
  solver::Shadows shadows = solver::Shadows::Ray;
  double expected_error = 0;     // worst group power error measured (max over the scenes), 1
  const char* measured = "";     // where: "cornell_box 1.9e-2, room_model ..."
};

/// The rules, cheapest first (each costs more time than the one before it on every scene swept).
[[nodiscard]] std::span<const AccuracyRule> accuracy_rules();

struct AccuracyChoice {
  AccuracyRule rule;
  bool met = true;     // false: no rule's expected error is within the target; the finest is used
  std::string why;     // one sentence for the user
};

/// The first (cheapest) rule whose expected error is at most `target_error`, or the most accurate
/// rule with met = false.
[[nodiscard]] AccuracyChoice choose_accuracy(double target_error);

}  // namespace cellrad::pipeline
