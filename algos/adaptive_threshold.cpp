#include "algos/adaptive_threshold.h"

namespace tailsafe::algos {

std::vector<std::pair<const char*, ThresholdOptions::Schedule>> OptionChoices(
    ThresholdOptions::Schedule) {
  return {{"fixed", ThresholdOptions::Schedule::kFixed},
          {"adaptive", ThresholdOptions::Schedule::kAdaptive}};
}

core::Status ThresholdOptions::Validate() const {
  if (!(initial >= 0) || !std::isfinite(initial))
    return core::InvalidArgument("threshold.initial must be finite and >= 0");
  if (!(alpha > 0) || !std::isfinite(alpha))
    return core::InvalidArgument("threshold.alpha must be finite and positive");
  if (!(deadline > 0 && deadline <= 1))
    return core::InvalidArgument("threshold.deadline must lie in (0, 1]");
  return core::Status::Ok();
}

AdaptiveThreshold::AdaptiveThreshold(const ThresholdOptions& options, double limit)
    : options_(options), limit_(limit) {
  const double d0 = options.initial > 0 ? options.initial : 4 * limit;
  value_ = options.schedule == ThresholdOptions::Schedule::kFixed ? limit : std::max(limit, d0);
}

double AdaptiveThreshold::Update(double mean_return, double std_return, double progress) {
  if (options_.schedule == ThresholdOptions::Schedule::kFixed) return value_;
  if (!started_) {
    started_ = true;
    base_ = mean_return;
    spread_ = std::max({std_return, 1e-3 * std::abs(mean_return), 1e-8});
  }
  gap_ = std::max(0.0, mean_return - base_) / spread_;
  const double d0 = options_.initial > 0 ? options_.initial : 4 * limit_;
  const double cap =
      d0 + (limit_ - d0) * std::min(1.0, std::max(0.0, progress) / options_.deadline);
  value_ = std::max(limit_, std::min({value_, d0 * std::exp(-options_.alpha * gap_), cap}));
  return value_;
}

}  // namespace tailsafe::algos
