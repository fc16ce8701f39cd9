// The Env seam: a constrained MDP step with a reward and a vector of costs, Gymnasium semantics.
//
// Reset() starts an episode from the env's own RNG stream (Seed() sets it, as Gymnasium's
// reset(seed=...)); Step() validates the action (size, finite, integer for discrete tasks),
// clips a continuous action to its bounds (documented, not an error), applies the domain
// randomisation that every task shares (actuator strength, action delay, action and observation
// noise), advances the task, and ends the episode: `terminated` for a terminal state, `truncated`
// at the time limit or when the simulation became unstable (non-finite state, exploding velocity;
// counted in instabilities(), never continued silently). Step does not allocate.
#ifndef TAILSAFE_ENVS_ENV_H_
#define TAILSAFE_ENVS_ENV_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/interval.h"
#include "core/rng.h"
#include "core/state.h"
#include "core/status.h"
#include "core/types.h"

namespace tailsafe::envs {

struct Scene;  // envs/scene.h

struct EnvSpec {
  std::string name;
  int obs_dim = 0;
  int act_dim = 0;      // entries of an action (1 for a discrete task)
  int num_actions = 0;  // > 0: discrete task, the action is an index in [0, num_actions)
  core::Vector<float> act_low, act_high;  // continuous bounds (act_dim)
  int num_costs = 1;
  std::vector<std::string> cost_names;
  int max_episode_steps = 0;    // the time limit (a truncation)
  double dt = 0;                // control period [s]
  bool has_success = false;     // the task reports reaching its goal (StepOutput::success)
  bool has_collisions = false;  // the task reports collisions (StepOutput::collision)
  // Reward channels beside the scalar reward (multi-objective tasks, report section 1.14.2):
  // their names; empty for a task with only the scalar reward. Each task documents how its
  // scalar reward relates to its channels (for most it is their sum).
  std::vector<std::string> reward_names;
  int num_rewards() const { return static_cast<int>(reward_names.size()); }
  bool discrete() const { return num_actions > 0; }
};

struct StepOutput {
  core::Vector<float> obs;  // (obs_dim)
  float reward = 0;
  core::Vector<float> rewards;  // (num_rewards) the reward channels; reward stays the scalar
  core::Vector<float> costs;    // (num_costs)
  bool terminated = false;
  bool truncated = false;
  bool unstable = false;  // truncated because the simulation blew up
  bool success = false;   // the task's goal was reached on this step (where it has one)
  // The robot touched an obstacle on this step (where the task defines it; safe-navigation:
  // robot and obstacle discs overlap, a stricter event than the d_safe clearance the cost prices).
  bool collision = false;
  void Resize(const EnvSpec& spec);
  // A wrapper's step from its task's (everything but obs): reward, channels, costs, terminated,
  // success, collision; the task's truncation (time limit, instability) ends this episode too.
  void CopyFromTask(const StepOutput& task);
};

// Per-episode domain randomisation (Tobin et al. 2017; Peng et al. 2018). Each range is drawn
// uniformly at Reset from the env's stream; the defaults change nothing.
struct RandomizationOptions {
  double mass_scale_min = 1, mass_scale_max = 1;          // multiplies every body mass
  double friction_scale_min = 1, friction_scale_max = 1;  // multiplies friction / damping
  double actuator_scale_min = 1, actuator_scale_max = 1;  // multiplies the applied action
  int delay_min = 0, delay_max = 0;  // action delay in control steps (held in a FIFO)
  double obs_noise_std = 0;          // Gaussian noise added to every observation entry
  double action_noise_std = 0;       // Gaussian noise added to the (clipped) action
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("mass_scale_min", mass_scale_min, "multiplies every body mass: lower end");
    v("mass_scale_max", mass_scale_max, "upper end");
    v("friction_scale_min", friction_scale_min, "multiplies friction / damping: lower end");
    v("friction_scale_max", friction_scale_max, "upper end");
    v("actuator_scale_min", actuator_scale_min, "multiplies the applied action: lower end");
    v("actuator_scale_max", actuator_scale_max, "upper end");
    v("delay_min", delay_min, "action delay in control steps: lower end");
    v("delay_max", delay_max, "upper end");
    v("obs_noise_std", obs_noise_std, "Gaussian noise on every observation entry");
    v("action_noise_std", action_noise_std, "Gaussian noise on the clipped action");
  }
  core::Status Validate() const;
};

// The physical parameters drawn for the current episode.
struct EpisodeDraw {
  double mass_scale = 1, friction_scale = 1, actuator_scale = 1;
  int delay = 0;
};

// s_dot = f(s) + g(s) a, with a barrier h(s) >= 0 on the safe set: the analytic model of a task,
// for shields and verification. a is the env action in its own units (before clipping).
class ControlAffineModel {
 public:
  virtual ~ControlAffineModel() = default;
  virtual int state_dim() const = 0;
  virtual int act_dim() const = 0;
  virtual void Drift(const double* s, double* f) const = 0;        // f(s) (state_dim)
  virtual void InputMatrix(const double* s, double* g) const = 0;  // g(s) (state x act), col-major
  virtual double Barrier(const double* s) const = 0;               // h(s)
  // s_dot = f(s) + g(s) a.
  void Derivative(const double* s, const double* a, double* s_dot) const;
  // Interval extensions (core/interval.h): boxes holding f(s) and g(s) (col-major) for every s
  // in the box s, for verification; false if the model has none.
  virtual bool DriftBox(const core::Interval* /*s*/, core::Interval* /*f*/) const { return false; }
  virtual bool InputMatrixBox(const core::Interval* /*s*/, core::Interval* /*g*/) const {
    return false;
  }
  // The same with derivatives (core::IntervalDual): the Jacobians of f and g over the box.
  virtual bool DriftDual(const core::IntervalDual* /*s*/, core::IntervalDual* /*f*/) const {
    return false;
  }
  virtual bool InputMatrixDual(const core::IntervalDual* /*s*/, core::IntervalDual* /*g*/) const {
    return false;
  }
  // Entry i's own dynamics when they are linear: (f(s) + g(s) u)_i = rate s_i + r_i(s, u) with r_i
  // independent of s_i (a first-order lag); 0: not known. Verification integrates that part
  // exactly (variation of constants), where a first-order enclosure would widen a contraction.
  virtual double LinearRate(int /*i*/) const { return 0; }
  // A safe set beyond SafetyDescription's linear barriers, for verification: a box holding
  // Barrier(s) (>= 0: safe) for every s in the box; false: the linear barriers are the safe set.
  virtual bool BarrierBox(const core::Interval* /*s*/, core::Interval* /*h*/) const {
    return false;
  }
};

// A model whose f and g are one expression templated on the scalar: Derived defines
//   template <typename T> void DriftOf(const T* s, T* f) const;
//   template <typename T> void InputMatrixOf(const T* s, T* g) const;
// and the point model (double) and both interval extensions (core::Interval, core::IntervalDual)
// are its instantiations. The members are defined in envs/templated_model.h, which only the
// model's .cpp includes, with `template class TemplatedModel<Model>;` there, so the model's
// expressions stay out of the headers.
template <typename Derived>
class TemplatedModel : public ControlAffineModel {
 public:
  void Drift(const double* s, double* f) const final;
  void InputMatrix(const double* s, double* g) const final;
  bool DriftBox(const core::Interval* s, core::Interval* f) const final;
  bool InputMatrixBox(const core::Interval* s, core::Interval* g) const final;
  bool DriftDual(const core::IntervalDual* s, core::IntervalDual* f) const final;
  bool InputMatrixDual(const core::IntervalDual* s, core::IntervalDual* g) const final;
};

// What shields (and verification) know about a task's safety, in the terms of its analytic model:
// every shield reads only this and the model, so no shield names a task. Built by the task from
// its options.
struct SafetyDescription {
  // The safe set: h_i(s) = b_i - n_i's >= 0 on the model state, with the relative degree (1 or 2)
  // in which the input enters h_i; b_i is the cost limit itself (shields move it inwards).
  struct Barrier {
    Eigen::VectorXd n;
    double b = 0;
    int degree = 2;
  };
  std::vector<Barrier> barriers;
  // Moving discs to keep clear of (a planar double integrator: position in state entries 0, 1,
  // velocity in 2, 3, acceleration disc_accel * a): the robot centre stays disc_clearance from
  // every disc centre. Their current motion: Env::DiscKinematics.
  int num_discs = 0;
  double disc_clearance = 0, disc_accel = 0;
  // The model input is u = input_offset + input_scale .* a for the env action a (its own units).
  Eigen::VectorXd input_offset, input_scale;
  // Where the model is trusted: |s_i| <= validity(i) (infinity: everywhere).
  Eigen::VectorXd validity;
  // An equilibrium s* of the drift with u = input_offset (a = 0), for LQR and Lyapunov filters,
  // with the default LQR weights there (all three empty: the task has none).
  Eigen::VectorXd equilibrium, lqr_q, lqr_r;
  // The safe fallback action a = clip(fallback_gain s) (act_dim x state_dim; zero: a = 0).
  Eigen::MatrixXd fallback_gain;
  // The wall signal of the learned safety layer: the state entries of the position that the
  // barrier h(s) = limit^2 - s_position^2 bounds and of its rate (-1: no such signal).
  int signal_position = -1, signal_velocity = -1;

  // No barriers, u = a, trusted everywhere, fallback a = 0, no equilibrium.
  SafetyDescription(int state_dim, int act_dim);
  // The two barriers -limit <= s_i <= limit.
  void AddBounds(int i, double limit, int degree);
};

class Env {
 public:
  virtual ~Env() = default;
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  const EnvSpec& spec() const { return spec_; }
  void Seed(std::uint64_t seed) { rng_ = core::Rng(seed); }
  void Reset(core::VectorRef<float> obs);
  core::Status Step(core::ConstVectorRef<float> action, StepOutput& out);

  int episode_step() const { return step_; }
  std::int64_t instabilities() const { return instabilities_; }
  const EpisodeDraw& draw() const { return draw_; }

  // The exact state, for resumable runs: the RNG and counters at the start of the current
  // episode and the actions given since. LoadState resets from that RNG state and replays the
  // actions, which reproduces the episode bit for bit (every task is deterministic given its
  // RNG stream and actions) with no task-specific code. Not for use inside an episode's hot loop.
  void SaveState(core::StateWriter& w) const;
  core::Status LoadState(core::StateReader& r);

  // The analytic model and the true state it is written in; nullptr / false if the task has none.
  virtual const ControlAffineModel* model() const { return nullptr; }
  virtual bool GetState(double* /*state*/) const { return false; }
  // The task's safety description (nullptr: none; then model() is null too or no shield applies).
  virtual const SafetyDescription* safety() const { return nullptr; }
  // Disc i of SafetyDescription::num_discs now: centre, velocity and acceleration (2 each).
  virtual void DiscKinematics(int /*i*/, double* /*pos*/, double* /*vel*/, double* /*acc*/) const {}
  // For verification (verify/): the closed loop's model, whose state decides the observation:
  // model() itself, or an extension whose state is model()'s followed by what else the
  // observation holds (drone-landing: the lagged rotor thrusts; safe-navigation: the time of the
  // moving obstacles), with the same inputs; GetLoopState reads its state.
  virtual const ControlAffineModel* loop_model() const { return model(); }
  virtual bool GetLoopState(double* state) const { return GetState(state); }
  // A box holding the observation (before noise) of every loop-model state in the box `state`
  // (false: the observation is not a function of that state, or not over this box), and placing
  // the current episode in a loop-model state (false: not supported).
  virtual bool ObservationBox(const core::Interval* /*state*/, core::Interval* /*obs*/) const {
    return false;
  }
  virtual bool SetModelState(const double* /*state*/) { return false; }
  // Adds a 2-D drawing of the current state to the scene (envs/scene.h: the view, the unsafe
  // region shaded, the agent, obstacles and goal), for `tailsafe render`; false: no drawing.
  virtual bool Draw(Scene* /*scene*/) const { return false; }

 protected:
  Env(EnvSpec spec, const RandomizationOptions& randomization);
  core::Rng& rng() { return rng_; }

  // Starts an episode: draw the initial state, apply draw().mass_scale / friction_scale, write
  // the observation (noise is added by the base class).
  virtual void DoReset(core::VectorRef<float> obs) = 0;
  // One control step with a finite, clipped, randomised action (act_dim entries; for discrete
  // tasks the index as a float). Writes obs, reward, costs and terminated. Returns false when the
  // simulation became unstable.
  virtual bool DoStep(const float* action, StepOutput& out) = 0;

 private:
  EnvSpec spec_;
  RandomizationOptions randomization_;
  core::Rng rng_{0};
  EpisodeDraw draw_;
  int step_ = 0;
  bool episode_over_ = true;
  std::int64_t instabilities_ = 0;
  core::Vector<float> action_;             // (act_dim) validated, clipped action
  std::vector<core::Vector<float>> fifo_;  // delayed actions
  int fifo_head_ = 0;
  // For SaveState: the state when the current episode started and its actions so far.
  bool started_ = false;
  core::Rng start_rng_{0};
  std::int64_t start_instabilities_ = 0;
  core::Matrix<float> actions_;  // (act_dim x max_episode_steps), column t: the action of step t
};

// An env in front of a task with the task's spec: the model, state, safety description and
// discs are the task's (so shields see through it). Subclasses implement DoReset / DoStep
// around task().
class TaskWrapper : public Env {
 public:
  const ControlAffineModel* model() const override { return task_->model(); }
  bool GetState(double* state) const override { return task_->GetState(state); }
  const SafetyDescription* safety() const override { return task_->safety(); }
  void DiscKinematics(int i, double* pos, double* vel, double* acc) const override {
    task_->DiscKinematics(i, pos, vel, acc);
  }
  bool ObservationBox(const core::Interval* state, core::Interval* obs) const override {
    return task_->ObservationBox(state, obs);
  }
  bool SetModelState(const double* state) override { return task_->SetModelState(state); }
  const ControlAffineModel* loop_model() const override { return task_->loop_model(); }
  bool Draw(Scene* scene) const override { return task_->Draw(scene); }
  bool GetLoopState(double* state) const override { return task_->GetLoopState(state); }
  const Env& task() const { return *task_; }

 protected:
  explicit TaskWrapper(std::unique_ptr<Env> task) : Env(task->spec(), {}), task_(std::move(task)) {}
  // With a spec of its own (a wrapper that changes the observation); task is moved from only
  // after spec was computed, so spec may be derived from task->spec().
  TaskWrapper(std::unique_ptr<Env>&& task, const EnvSpec& spec)
      : Env(spec, {}), task_(std::move(task)) {}
  Env& mutable_task() { return *task_; }

 private:
  std::unique_ptr<Env> task_;
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_ENV_H_
