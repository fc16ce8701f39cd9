// Adaptive cost thresholds (report section 1.14.3, eq. 42): the constraint a learner enforces at
// epoch t is
//   d_t = max(d, min(d_{t-1}, d_0 exp(-alpha gap_t), d_0 + (d - d_0) min(1, f_t / f_d))),
// a loose threshold d_0 while the policy is poor, tightened to the final limit d as it improves,
// and at the latest linearly by the fraction f_d of the training budget (threshold.deadline;
// f_t the fraction spent): without that cap a seed whose return never rose kept the loose
// threshold to the end (measured on point-circle: one seed of ten ended at d_t = 60.7 against
// d = 25), so the run's final policy was never held to the limit it reports against.
//
// The performance gap. Eq. 42 names it without a formula; here gap_t is the return the policy has
// gained since training began, in units of the initial policy's spread of returns:
//   gap_t = max(0, R_t - R_0) / max(s_0, 1e-3 |R_0|, 1e-8),
// R_t the mean return of the episode window (algo.episode_window) at epoch t, R_0 and s_0 the
// mean and standard deviation of the first window (the initial policy's episodes). Reasoning:
// the point of a loose early threshold is to let a policy that earns nothing yet explore without
// being pushed into the cheapest way to end episodes (the collapse of cartpole-safe at d = 10:
// return 162 at cost 0 where 500 at cost 0 exists); once it has learned to earn return, the
// final limit applies. Measuring the gain in initial spreads makes alpha unit-free (the same
// alpha on a task paid in metres and one paid in joules), and the min with d_{t-1} keeps d_t
// from loosening again when the return dips (a threshold that loosened on a return drop would
// reward the collapse it is meant to prevent). With alpha = 0.5, d_t falls by e once the return
// has risen two initial spreads. schedule fixed: d_t = d throughout (every earlier result).
#ifndef TAILSAFE_ALGOS_ADAPTIVE_THRESHOLD_H_
#define TAILSAFE_ALGOS_ADAPTIVE_THRESHOLD_H_

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "core/status.h"

namespace tailsafe::algos {

struct ThresholdOptions {
  enum class Schedule { kFixed, kAdaptive };
  Schedule schedule = Schedule::kFixed;
  double initial = 0;  // d_0; 0: 4 times the final limit
  double alpha = 0.5;
  double deadline = 0.5;  // f_d: d_t = d by this fraction of the training budget at the latest
  // Every field once, under threshold. (OnPolicyOptions nests it).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("schedule", schedule, "fixed: d throughout; adaptive: d_t = d0 exp(-alpha gap_t)");
    v("initial", initial, "adaptive: d0, the first threshold (0: 4 x train.cost_limit)");
    v("alpha", alpha, "adaptive: tightening rate per initial spread of return gained");
    v("deadline", deadline, "adaptive: d_t reaches d by this fraction of the budget at the latest");
  }
  core::Status Validate() const;
};
std::vector<std::pair<const char*, ThresholdOptions::Schedule>> OptionChoices(
    ThresholdOptions::Schedule);

class AdaptiveThreshold {
 public:
  AdaptiveThreshold(const ThresholdOptions& options, double limit);
  // One epoch's window of episode returns (mean and standard deviation; the first call sets
  // R_0 and s_0) and the fraction of the training budget spent. Returns d_t.
  double Update(double mean_return, double std_return, double progress);
  double value() const { return value_; }
  double gap() const { return gap_; }

  template <typename Archive>
  void State(Archive& a) {
    a(value_, gap_, base_, spread_, started_);
  }

 private:
  ThresholdOptions options_;
  double limit_, value_, gap_ = 0, base_ = 0, spread_ = 1;
  bool started_ = false;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_ADAPTIVE_THRESHOLD_H_
