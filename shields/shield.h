// The Shield seam: given the env's current state and a proposed action, return the
// action to apply and whether the shield intervened, found no safe action, or handed over to a
// fallback. A shield sits between any policy and the env and changes an action only when it
// would be unsafe; it reads the true state and the analytic model through the Env (env.h).
//
// Registry (`tailsafe list shields`, `--shield NAME`): cbf (shields/cbf.h), safety-layer
// (shields/learned_safety_layer.h), lyapunov (shields/lyapunov.h); every one runs inside the
// runtime monitor (shields/monitor.h), which hands non-finite actions, states outside the
// model's validity and (with shield.on_infeasible = fallback) infeasible steps to the task's
// fallback controller.
#ifndef TAILSAFE_SHIELDS_SHIELD_H_
#define TAILSAFE_SHIELDS_SHIELD_H_

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/status.h"
#include "core/types.h"
#include "envs/env.h"

namespace tailsafe::shields {

// What one call of Filter did.
struct ShieldOutcome {
  bool intervened = false;  // the applied action differs from the proposed one
  bool infeasible = false;  // the hard safe set was empty (a slack or the fallback was used)
  bool fallback = false;    // the fallback controller chose the action
  double correction =
      0;  // ||applied - proposed||_2, env action units (proposal clipped to the box)
};

class Shield {
 public:
  virtual ~Shield() = default;
  virtual const char* name() const = 0;
  // At the start of every episode (after env.Reset).
  virtual void Reset(const envs::Env& /*env*/) {}
  // The action to apply, out (act_dim), for `proposed` (act_dim, env action units) at the env's
  // current state. Must not allocate. A non-ok status is an error of the set-up (no model, bad
  // sizes), not an unsafe state.
  virtual core::Status Filter(const envs::Env& env, core::ConstVectorRef<float> proposed,
                              core::VectorRef<float> out, ShieldOutcome* outcome) = 0;
};

// Running statistics of a shield over steps: what `tailsafe train/eval --shield` log.
class ShieldStats {
 public:
  void Add(const ShieldOutcome& o, double latency_us);
  void Merge(const ShieldStats& other);
  std::int64_t steps() const { return steps_; }
  double intervention_rate() const {
    return steps_ ? static_cast<double>(interventions_) / steps_ : 0;
  }
  // Mean correction ||a' - a|| over the steps where the shield intervened.
  double mean_correction() const { return interventions_ ? correction_sum_ / interventions_ : 0; }
  std::int64_t interventions() const { return interventions_; }
  std::int64_t infeasible() const { return infeasible_; }
  std::int64_t fallbacks() const { return fallbacks_; }
  // Median and 99th percentile of the recorded per-step latencies [us] (a bounded reservoir of
  // the first kMaxLatencies steps; 0 without samples).
  double LatencyQuantile(double q) const;

  static constexpr std::size_t kMaxLatencies = 1 << 20;

  // The counters, for resumable runs (core/state.h); the latency reservoir (timing) restarts.
  template <typename Archive>
  void State(Archive& a) {
    a(steps_, interventions_, infeasible_, fallbacks_, correction_sum_);
  }

 private:
  std::int64_t steps_ = 0, interventions_ = 0, infeasible_ = 0, fallbacks_ = 0;
  double correction_sum_ = 0;
  std::vector<float> latencies_;
};

// What a step whose hard problem is infeasible applies: the slack solution (counted as
// infeasible) or the monitor's fallback controller.
enum class OnInfeasible { kSlack, kFallback };
std::vector<std::pair<const char*, OnInfeasible>> OptionChoices(OnInfeasible);

// Options shared by the shields (keys shield.*).
struct ShieldOptions {
  // CBF class-K gains of the high-order barrier (shields/cbf.h): psi_1 = h_dot + k1 h,
  // psi_1_dot + k2 psi_1 >= 0.
  double k1 = 1.0, k2 = 2.0;
  double margin = 0.02;        // [state units] the barrier is placed this far inside the limit
  double slack_penalty = 1e4;  // rho of the slack when the hard problem is infeasible
  OnInfeasible on_infeasible = OnInfeasible::kSlack;
  double lyapunov_rate = 0.5;     // [1/s] required decrease rate of the Lyapunov filter
  std::uint64_t seed = 1;         // exploration data of the learned safety layer
  int exploration_steps = 20000;  // env steps of random exploration for the safety layer's model
  // Learned safety layer (shields/learned_safety_layer.h): the look-ahead horizon tau of its
  // signals c = +-(x + tau x_dot) [s] (the action moves x only through x_dot, so c = x itself
  // would have g ~ 0), and whether its model has a learned drift term d(s) next to g(s)^T a
  // (false: Dalal et al.'s model c(s') ~ c(s) + g(s)^T a exactly).
  double safety_layer_horizon = 0.3;
  bool safety_layer_drift = true;
  // Every field once: key (under shield.), the field, a one-line doc.
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("k1", k1, "CBF gain of psi_1 = h_dot + k1 h (Xiao & Belta 2019)");
    v("k2", k2, "CBF gain of psi_1_dot + k2 psi_1 >= 0");
    v("margin", margin, "[state units] barriers this far inside the cost limit");
    v("slack_penalty", slack_penalty, "rho of the slack when the hard problem is infeasible");
    v("on_infeasible", on_infeasible, "infeasible step: the slack solution or the fallback");
    v("lyapunov_rate", lyapunov_rate, "[1/s] decrease rate of V the Lyapunov filter requires");
    v("exploration_steps", exploration_steps, "random env steps for the safety layer's model");
    v("seed", seed, "seed of the safety layer's exploration");
    v("safety_layer_horizon", safety_layer_horizon, "[s] tau of the signals +-(x + tau x_dot)");
    v("safety_layer_drift", safety_layer_drift, "learn a drift term d(s) next to g(s)'a");
  }
  core::Status Validate() const;
};

// The shield named `name` for `env` (built for its task and options): kNotFound for an unknown
// name, kInvalidArgument when the task has no model the shield needs. `explore` is a second
// instance of the same task that a learned shield may step for its training data (nullptr:
// the shield needs none).
core::Result<std::unique_ptr<Shield>> MakeShield(const std::string& name, const envs::Env& env,
                                                 const ShieldOptions& options, envs::Env* explore);
// Registry names with one-line descriptions.
std::vector<std::pair<std::string, std::string>> ShieldNames();

}  // namespace tailsafe::shields

#endif  // TAILSAFE_SHIELDS_SHIELD_H_
