// `tailsafe verify RUN --init BOX --horizon H`: complete checking of a trained policy's closed
// loop on its task's analytic model (verify/closed_loop.h), with the run's CBF shield in the loop
// when it was trained or evaluated behind one, and the simulator beside it.
//
// The policy is the run's final checkpoint: on-policy Gaussian policies (ppo, ppo-lag, ppo-pid,
// cpo, dppo-lag), their mode through the frozen observation normaliser. The task must have an
// analytic model whose state the observation is a function of (envs::Env::loop_model and
// ObservationBox): cartpole-safe and point-circle (the model's state), pendulum (with
// env.cost_angle_limit > 0), drone-landing (the state followed by the four rotor thrusts of the
// motor lag, 16 entries) and safe-navigation (x, y, vx, vy and the time t, the obstacles moving
// as in the episode drawn from the run's seed, whose phases the replays share). The property:
// every model trajectory from the box BOX (loop-model-state units, "lo:hi" or a value per entry,
// comma-separated) stays in the task's safe set (SafetyDescription's linear barriers, zero on the
// loop model's extra entries; safe-navigation's moving discs through the loop model's
// BarrierBox: the cost-free region) over H control steps, checked between the sample times too.
// The CBF shield's interval form needs linear barriers on the model's own state: a run behind
// cbf on drone-landing or safe-navigation is verified with --no-shield only.
//
// Written to --out (default RUN/verify): verify.json (outcome verified / falsified / unknown, the
// verified fraction of the box, the tube per step, the counterexample with its replay in the
// ODE simulator, the replays' agreement with the model, the time, the safe set and the verified
// episode's seed) and tube.png (the tube of each barrier's state entry against time over the
// safe band, on safe-navigation the robot's position; the replays and the counterexample).
//
// The simulator beside the model: `replays` episodes from uniform states of the box, policy and
// shield as deployed, in the ODE task; for each the largest one-step deviation of the ODE state
// from the model (RK4 from the ODE's state with the applied action over one control step), and
// whether the ODE trajectory stayed in the tube.
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_VERIFY_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_VERIFY_H_

#include <filesystem>
#include <string>

#include "verify/closed_loop.h"

namespace tailsafe::experiments {

struct VerifyRequest {
  std::filesystem::path run;
  std::string init;  // the box of initial model states
  int horizon = 0;
  std::string method = "crown";
  int split = 1;
  std::filesystem::path out;  // default run / "verify"
  double time_budget_s = 60;
  int max_boxes = 20000;
  int replays = 100;
  bool shield = true;  // the run's CBF shield in the loop (false: the policy alone)
  bool quiet = false;
};

struct VerifyReport {
  verify::CheckResult check;
  std::string env, algo, shield;
  int replays = 0, replays_inside = 0, replays_unsafe = 0;
  Eigen::VectorXd model_deviation;            // per state entry, the largest one-step deviation
  int counterexample_replay_cost_steps = -1;  // steps with cost in the replay (-1: none run)
  std::filesystem::path json, plot;
};

// Throws UsageError for a bad run, box, method or task (one line naming it).
VerifyReport VerifyRun(const VerifyRequest& request);

// "lo:hi" or "v" per entry, comma-separated; UsageError naming --init otherwise.
verify::IntervalBox ParseBox(const std::string& text, int dim);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_VERIFY_H_
