// The recent finished episodes of a training run (return, length, cost per channel), from which
// the constraint estimates J_c,k, the risk estimates and the mean episode length that the dual
// updates and CPO's c = (J_c - d) / L use are taken. It holds the last max(W, E) episodes, E the
// number that ended in the current epoch: a window of at least W (OmniSafe's Metrics/EpCost
// window, window_lens 100, spans 5 of its 20-episode epochs), and never less than the fresh
// data, so that a task with many short episodes per epoch (a bandit: 2048) is estimated from all
// of them. An epoch in which no episode ended leaves it as it was, so the caller can tell that
// there is no new error.
#ifndef TAILSAFE_ALGOS_EPISODE_WINDOW_H_
#define TAILSAFE_ALGOS_EPISODE_WINDOW_H_

#include <algorithm>
#include <cmath>
#include <deque>
#include <vector>

#include "core/check.h"
#include "core/types.h"

namespace tailsafe::algos {

// The window size of a tail estimate at level alpha: at least `window` episodes and at least
// 10 / alpha, so that VaR_alpha and CVaR_alpha rest on ten episodes of the tail (100 at 0.1).
inline int TailWindow(int window, double alpha) {
  return std::max({1, window, static_cast<int>(std::ceil(10.0 / alpha - 1e-9))});
}

class EpisodeWindow {
 public:
  EpisodeWindow(int min_size, int num_costs) : min_size_(min_size), costs_(num_costs) {
    TS_CHECK_LE(1, min_size);
  }
  // Starts a new epoch: the episodes pushed from now on are this epoch's.
  void BeginEpoch() { epoch_count_ = 0; }
  // One finished episode; costs: (K) its undiscounted cost per channel.
  void Push(double episode_return, int length, const core::Vector<double>& costs) {
    TS_CHECK_EQ(static_cast<std::size_t>(costs.size()), costs_.size());
    for (std::size_t k = 0; k < costs_.size(); ++k) costs_[k].push_back(costs(k));
    returns_.push_back(episode_return);
    lengths_.push_back(length);
    ++epoch_count_;
    while (size() > std::max(min_size_, epoch_count_)) {
      for (std::deque<double>& c : costs_) c.pop_front();
      returns_.pop_front();
      lengths_.pop_front();
    }
  }
  int size() const { return static_cast<int>(returns_.size()); }
  int min_size() const { return min_size_; }
  bool empty() const { return returns_.empty(); }
  int epoch_count() const { return epoch_count_; }  // episodes pushed since BeginEpoch
  // Episode costs of channel k, oldest first.
  const std::deque<double>& costs(int k) const { return costs_[k]; }
  // Means over the window (0 when empty).
  double MeanCost(int k) const { return Mean(costs_[k]); }
  double MeanLength() const { return Mean(lengths_); }
  double MeanReturn() const { return Mean(returns_); }
  // Population standard deviation of the returns (0 when empty).
  double StdReturn() const {
    const double m = MeanReturn();
    double s = 0;
    for (double r : returns_) s += (r - m) * (r - m);
    return returns_.empty() ? 0.0 : std::sqrt(s / static_cast<double>(returns_.size()));
  }

  // The whole mutable state, for resumable runs (core/state.h).
  template <typename Archive>
  void State(Archive& a) {
    a(epoch_count_, costs_, returns_, lengths_);
  }

 private:
  template <typename T>
  static double Mean(const std::deque<T>& v) {
    double s = 0;
    for (const T& x : v) s += x;
    return v.empty() ? 0.0 : s / static_cast<double>(v.size());
  }
  int min_size_, epoch_count_ = 0;
  std::vector<std::deque<double>> costs_;  // per channel
  std::deque<double> returns_;
  std::deque<int> lengths_;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_EPISODE_WINDOW_H_
