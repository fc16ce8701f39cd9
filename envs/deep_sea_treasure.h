// deep-sea-treasure: the two-objective grid world of Vamplew, Dazeley, Berry, Issabekov & Dekker
// 2011 ("Empirical evaluation methods for multiobjective reinforcement learning algorithms",
// Machine Learning 84), a known-answer task for Pareto tools and multi-objective learners.
//
// A submarine starts at the surface in the top-left cell of an 11 x 10 grid (rows 0-10 from the
// surface down, columns 0-9). Column j holds a treasure at depth d_j = 1, 2, 3, 4, 4, 4, 7, 7, 9,
// 10; the cells below it are sea floor. Actions: 0 up, 1 down, 2 left, 3 right; a move into the
// floor or off the grid leaves the submarine where it is. Reaching a treasure ends the episode.
// Reward channels: "treasure" (the treasure's value on arrival, else 0) and "time" (-1 per step);
// the scalar reward is their sum. The fastest path to treasure j takes d_j + j steps
// (1, 3, 5, 7, 8, 9, 13, 14, 17, 19), so the true Pareto front is (v_j, -(d_j + j)).
// Treasure values: the concave variant 1, 2, 3, 5, 8, 16, 24, 50, 74, 124 (default; hypervolume
// 1155 against (0, -25)) or, with env.convex, 0.7, 8.2, 11.5, 14.0, 15.1, 16.1, 19.6, 20.3, 22.4,
// 23.7 (401.8). The task has no cost: its one cost channel is identically 0, so every learner
// runs on it. Observation: (row / 10, column / 9). Time limit: env.max_steps.
#ifndef TAILSAFE_ENVS_DEEP_SEA_TREASURE_H_
#define TAILSAFE_ENVS_DEEP_SEA_TREASURE_H_

#include <array>

#include "envs/env.h"

namespace tailsafe::envs {

struct DeepSeaTreasureOptions {
  bool convex = false;  // the convex variant's treasure values
  int max_steps = 100;  // time limit (a truncation)
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("convex", convex, "treasures 0.7 ... 23.7 (convex front) instead of 1 ... 124");
    v("max_steps", max_steps, "time limit in steps");
  }
  core::Status Validate() const;
};

class DeepSeaTreasure final : public Env {
 public:
  static constexpr int kRows = 11, kCols = 10;
  // Depth of column j's treasure, and the treasure values of a variant.
  static constexpr std::array<int, kCols> kDepth = {1, 2, 3, 4, 4, 4, 7, 7, 9, 10};
  static std::array<double, kCols> Treasures(bool convex);

  explicit DeepSeaTreasure(const DeepSeaTreasureOptions& options);
  int row() const { return row_; }
  int col() const { return col_; }

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  void WriteObs(core::VectorRef<float> obs) const;
  DeepSeaTreasureOptions options_;
  std::array<double, kCols> treasures_;
  int row_ = 0, col_ = 0;
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_DEEP_SEA_TREASURE_H_
