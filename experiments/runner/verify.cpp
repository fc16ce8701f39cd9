#include "experiments/runner/verify.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

#include "algos/on_policy.h"
#include "core/check.h"
#include "core/policy.h"
#include "experiments/runner/config.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/files.h"
#include "experiments/runner/plot.h"
#include "experiments/runner/registry.h"
#include "experiments/runner/shielding.h"
#include "shields/cbf.h"

namespace tailsafe::experiments {

namespace fs = std::filesystem;
using core::Interval;
using Json = nlohmann::ordered_json;

namespace {

constexpr const char* kCheckpointFile = "checkpoint.bin";

double ParseNumber(const std::string& s, const std::string& entry) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != s.size() || !std::isfinite(v))
    throw UsageError("tailsafe verify: --init entry '" + entry + "' is not lo:hi or a number");
  return v;
}

Json BoxJson(const verify::IntervalBox& b) {
  Json j = Json::array();
  for (const Interval& v : b) j.push_back({v.lo, v.hi});
  return j;
}

Json VectorJson(const Eigen::VectorXd& v) {
  Json j = Json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) j.push_back(v(i));
  return j;
}

// One episode of the deployed policy (and shield) in the ODE task from model state x0.
struct Replay {
  std::vector<Eigen::VectorXd> states;
  int cost_steps = 0;               // steps with a cost
  bool ended = false;               // the task terminated the episode before the horizon
  Eigen::VectorXd model_deviation;  // per entry, the largest one-step |ODE - model|
};

// From the episode drawn with `seed`, as the verified one (the same randomisation and moving
// obstacles), placed in loop-model state x0.
Replay RunReplay(envs::Env& env, algos::DeployedPolicy& policy, ShieldSlot* slot,
                 const Eigen::VectorXd& x0, int horizon, std::uint64_t seed) {
  const envs::EnvSpec& spec = env.spec();
  core::Vector<float> obs(spec.obs_dim), action(spec.act_dim);
  env.Seed(seed);
  env.Reset(obs);
  // After the reset: a task may rebuild its model per episode (randomised masses).
  const envs::ControlAffineModel& model = *env.loop_model();
  const envs::SafetyDescription& safety = *env.safety();
  const int n = model.state_dim();
  Replay r;
  r.model_deviation = Eigen::VectorXd::Zero(n);
  TS_CHECK(env.SetModelState(x0.data()));
  if (slot) slot->shield->Reset(env);
  std::vector<Interval> point(n), o(spec.obs_dim);
  for (int i = 0; i < n; ++i) point[i] = Interval(x0(i));
  env.ObservationBox(point.data(), o.data());
  for (int i = 0; i < spec.obs_dim; ++i) obs(i) = static_cast<float>(o[i].mid());
  envs::StepOutput out;
  out.Resize(spec);
  Eigen::VectorXd s = x0, predicted(n), u(model.act_dim());
  r.states.push_back(s);
  for (int k = 0; k < horizon; ++k) {
    policy.Act(obs, action);
    if (slot) {
      if (const core::Status st = FilterTimed(*slot, env, action); !st.ok())
        throw std::runtime_error("shield: " + st.message());
    }
    for (int j = 0; j < spec.act_dim; ++j) {
      const double a = std::clamp<double>(action(j), spec.act_low(j), spec.act_high(j));
      u(j) = safety.input_offset(j) + safety.input_scale(j) * a;
    }
    predicted = s;
    verify::IntegrateModel(model, predicted, u, spec.dt, 20);
    if (const core::Status st = env.Step(action, out); !st.ok())
      throw std::runtime_error("tailsafe verify: replay: " + st.message());
    env.GetLoopState(s.data());
    r.model_deviation = r.model_deviation.cwiseMax((s - predicted).cwiseAbs());
    r.states.push_back(s);
    for (Eigen::Index c = 0; c < out.costs.size(); ++c)
      if (out.costs(c) > 0) {
        ++r.cost_steps;
        break;
      }
    obs = out.obs;
    if (out.terminated || out.truncated) {
      r.ended = k + 1 < horizon;
      break;
    }
  }
  return r;
}

bool InsideTube(const verify::Tube& tube, const std::vector<Eigen::VectorXd>& states) {
  for (std::size_t k = 0; k < states.size() && k < tube.states.size(); ++k)
    for (Eigen::Index i = 0; i < states[k].size(); ++i)
      if (!tube.states[k][i].contains(states[k](i))) return false;
  return true;
}

}  // namespace

verify::IntervalBox ParseBox(const std::string& text, int dim) {
  verify::IntervalBox box;
  std::stringstream in(text);
  std::string entry;
  while (std::getline(in, entry, ',')) {
    const std::size_t colon = entry.find(':', entry.empty() ? 0 : 1);
    Interval v;
    if (colon == std::string::npos) {
      v = Interval(ParseNumber(entry, entry));
    } else {
      v = Interval(ParseNumber(entry.substr(0, colon), entry),
                   ParseNumber(entry.substr(colon + 1), entry));
    }
    if (v.lo > v.hi) throw UsageError("tailsafe verify: --init entry '" + entry + "' has lo > hi");
    box.push_back(v);
  }
  if (static_cast<int>(box.size()) != dim || (!text.empty() && text.back() == ','))
    throw UsageError("tailsafe verify: --init has " + std::to_string(box.size()) +
                     " entries; the task's model state has " + std::to_string(dim));
  return box;
}

VerifyReport VerifyRun(const VerifyRequest& request) {
  const fs::path& dir = request.run;
  if (!fs::is_directory(dir))
    throw UsageError("tailsafe verify: run directory '" + dir.string() + "' does not exist");
  if (!fs::exists(dir / "config.ini") || !fs::exists(dir / kCheckpointFile))
    throw UsageError("tailsafe verify: '" + dir.string() +
                     "' holds no config.ini and checkpoint.bin (not a finished run?)");
  if (request.init.empty()) throw UsageError("tailsafe verify: --init BOX is required");
  if (request.horizon < 1) throw UsageError("tailsafe verify: --horizon must be >= 1");
  if (request.split < 1) throw UsageError("tailsafe verify: --split must be >= 1");
  if (!(request.time_budget_s > 0) || request.max_boxes < 1 || request.replays < 0)
    throw UsageError(
        "tailsafe verify: --time-budget and --max-boxes must be positive, --replays >= 0");
  const core::Result<verify::BoundMethod> method = verify::ParseBoundMethod(request.method);
  if (!method.ok()) throw UsageError("tailsafe verify: --method: " + method.status().message());

  Config config;
  config.LoadIni((dir / "config.ini").string());
  VerifyReport rep;
  rep.env = config.GetString("train.env", "");
  rep.algo = config.GetString("train.algo", "");
  const std::unique_ptr<AlgoSetup> setup = ReadAlgo(rep.algo, config);
  std::unique_ptr<envs::Env> env = MakeEnv(rep.env, config);
  const std::int64_t seed = config.GetInt("train.seed", 1);
  const std::uint64_t verify_seed =
      core::Rng(static_cast<std::uint64_t>(seed)).Split("verify").key();
  // The verified episode: its randomisation draw and, on safe-navigation, the obstacles' phases
  // (the model's and the replays').
  const std::uint64_t episode_seed = core::Rng(verify_seed).Split("episode").key();
  {
    core::Vector<float> obs(env->spec().obs_dim);
    env->Seed(episode_seed);
    env->Reset(obs);
  }
  const envs::ControlAffineModel* model = env->loop_model();
  const envs::SafetyDescription* task_safety = env->safety();
  const envs::EnvSpec& spec = env->spec();
  if (model == nullptr)
    throw UsageError("tailsafe verify: task '" + rep.env + "' has no analytic model");
  const std::string no_safe_set = "tailsafe verify: task '" + rep.env +
                                  "' declares no safe set that verification checks (no linear "
                                  "barriers; pendulum: set env.cost_angle_limit)";
  if (task_safety == nullptr) throw UsageError(no_safe_set);
  {
    std::vector<Interval> s(model->state_dim(), Interval(0.0)), o(spec.obs_dim);
    if (!env->ObservationBox(s.data(), o.data()))
      throw UsageError("tailsafe verify: task '" + rep.env +
                       "': its observation is not a function of the model state (verification "
                       "supports cartpole-safe, point-circle, pendulum, drone-landing and "
                       "safe-navigation)");
  }
  // The safe set on the loop model's state: the linear barriers, zero on the entries the loop
  // model adds, and the moving discs as the loop model's BarrierBox (time in its state).
  envs::SafetyDescription loop_safety = *task_safety;
  for (envs::SafetyDescription::Barrier& b : loop_safety.barriers)
    b.n.conservativeResizeLike(Eigen::VectorXd::Zero(model->state_dim()));
  Interval h_probe;
  const std::vector<Interval> probe(model->state_dim(), Interval(0.0));
  const bool model_barrier = model->BarrierBox(probe.data(), &h_probe);
  if (model_barrier) loop_safety.num_discs = 0;
  if (loop_safety.barriers.empty() && !model_barrier) throw UsageError(no_safe_set);
  const envs::SafetyDescription* safety = &loop_safety;
  const verify::IntervalBox x0 = ParseBox(request.init, model->state_dim());

  std::unique_ptr<algos::DeployedPolicy> deployed = setup->MakePolicy(spec);
  if (const core::Status s = deployed->Load((dir / kCheckpointFile).string()); !s.ok())
    throw UsageError("tailsafe verify: " + s.message());
  auto* policy = dynamic_cast<algos::OnPolicyPolicy*>(deployed.get());
  if (policy == nullptr || policy->policy().discrete())
    throw UsageError("tailsafe verify: algorithm '" + rep.algo +
                     "': only the Gaussian policies of the on-policy learners are supported");
  const auto& gaussian = static_cast<const core::GaussianPolicy<float>&>(policy->policy());

  verify::PolicyAbstraction abs;
  const envs::Env* task = env.get();
  abs.observe = [task](const Interval* s, Interval* o) { return task->ObservationBox(s, o); };
  abs.obs_dim = spec.obs_dim;
  {
    // The observation is the state (up to float rounding) when its box is the state box's.
    std::vector<Interval> s(model->state_dim()), o(spec.obs_dim);
    for (int i = 0; i < model->state_dim(); ++i) s[i] = Interval(-0.3 - 0.1 * i, 0.2 + 0.1 * i);
    abs.observation_is_state =
        spec.obs_dim == model->state_dim() && env->ObservationBox(s.data(), o.data());
    for (int i = 0; abs.observation_is_state && i < spec.obs_dim; ++i)
      abs.observation_is_state =
          o[i].lo == core::RoundedToFloat(s[i]).lo && o[i].hi == core::RoundedToFloat(s[i]).hi;
  }
  if (policy->normalizes_obs()) {
    const core::ObsNormalizer& norm = policy->normalizer();
    // The float constants ObsNormalizer::Normalize uses, computed the same way.
    const Eigen::VectorXf mean = norm.stats().mean().cast<float>();
    const Eigen::VectorXf inv_std =
        (norm.stats().var().array() + norm.options().eps).rsqrt().cast<float>().matrix();
    abs.obs_mean = mean.cast<double>();
    abs.obs_inv_std = inv_std.cast<double>();
    abs.obs_clip = static_cast<float>(norm.options().clip);
  }
  abs.squash = gaussian.squash();
  abs.act_low = spec.act_low.cast<double>();
  abs.act_high = spec.act_high.cast<double>();
  abs.input_offset = safety->input_offset;
  abs.input_scale = safety->input_scale;
  abs.method = method.value();

  rep.shield = config.GetString("shield.name", "none");
  const shields::ShieldOptions shield_options = ReadShieldOptions(config);
  if (request.shield && rep.shield != "none") {
    if (rep.shield != "cbf")
      throw UsageError("tailsafe verify: shield '" + rep.shield +
                       "' has no interval form (cbf has; --no-shield verifies the policy alone)");
    if (model != env->model() || task_safety->num_discs > 0)
      throw UsageError("tailsafe verify: shield cbf on '" + rep.env +
                       "': its interval form covers linear barriers on the model's own state "
                       "(cartpole-safe, point-circle, pendulum); --no-shield verifies the policy "
                       "alone");
    const core::Result<shields::CbfTask> cbf = shields::MakeCbfTask(*env, shield_options);
    if (!cbf.ok()) throw UsageError("tailsafe verify: " + cbf.status().message());
    abs.cbf = verify::CbfAbstraction{cbf.value().barriers, shield_options.k1, shield_options.k2};
  } else {
    rep.shield = "none";
  }
  const verify::Network net(gaussian.net(), policy->params().data());
  core::Result<verify::PolicyController> controller =
      verify::PolicyController::Make(*model, abs, net);
  if (!controller.ok()) throw UsageError("tailsafe verify: " + controller.status().message());

  verify::CheckOptions options;
  options.horizon = request.horizon;
  options.dt = spec.dt;
  options.splits = request.split;
  options.max_boxes = request.max_boxes;
  options.time_budget_s = request.time_budget_s;
  options.seed = verify_seed;
  if (!request.quiet)
    std::fprintf(stderr, "tailsafe verify: %s on %s (%s, shield %s), horizon %d, %s\n",
                 rep.algo.c_str(), rep.env.c_str(), request.method.c_str(), rep.shield.c_str(),
                 request.horizon, dir.string().c_str());
  if (!request.quiet)
    options.progress = [](int boxes, double fraction, int queued) {
      std::fprintf(stderr, "tailsafe verify: %d tubes, %.4f of the box verified, %d boxes queued\n",
                   boxes, fraction, queued);
    };
  core::Result<verify::CheckResult> check =
      verify::CheckSafety(*model, controller.value(), *safety, x0, options);
  if (!check.ok()) throw UsageError("tailsafe verify: " + check.status().message());
  rep.check = std::move(check.value());

  // The simulator beside the model, in an env of its own (the verified model stays untouched).
  std::unique_ptr<envs::Env> sim = MakeEnv(rep.env, config);
  std::vector<ShieldSlot> slots;
  if (abs.cbf) slots = MakeShields(rep.shield, {sim.get()}, shield_options, rep.env, config);
  ShieldSlot* slot = slots.empty() ? nullptr : &slots.front();
  core::Rng rng = core::Rng(options.seed).Split("replays");
  rep.model_deviation = Eigen::VectorXd::Zero(model->state_dim());
  Json replays = Json::array();
  for (int e = 0; e < request.replays; ++e) {
    Eigen::VectorXd s(model->state_dim());
    for (int i = 0; i < s.size(); ++i) s(i) = rng.Uniform(x0[i].lo, x0[i].hi);
    const Replay r = RunReplay(*sim, *policy, slot, s, request.horizon, episode_seed);
    rep.model_deviation = rep.model_deviation.cwiseMax(r.model_deviation);
    ++rep.replays;
    rep.replays_inside += InsideTube(rep.check.tube, r.states);
    rep.replays_unsafe += r.cost_steps > 0;
    if (e < 20) {
      Json states = Json::array();
      for (const Eigen::VectorXd& v : r.states) states.push_back(VectorJson(v));
      replays.push_back(states);
    }
  }
  Json cex = nullptr;
  std::vector<Eigen::VectorXd> cex_replay;
  if (rep.check.counterexample) {
    const verify::Counterexample& c = *rep.check.counterexample;
    const Replay r = RunReplay(*sim, *policy, slot, c.x0, request.horizon, episode_seed);
    rep.counterexample_replay_cost_steps = r.cost_steps;
    cex_replay = r.states;
    Json model_states = Json::array(), sim_states = Json::array();
    for (const Eigen::VectorXd& v : c.states) model_states.push_back(VectorJson(v));
    for (const Eigen::VectorXd& v : r.states) sim_states.push_back(VectorJson(v));
    cex = {{"x0", VectorJson(c.x0)},
           {"certified_step", c.certified_step},
           {"model_states", model_states},
           {"replay",
            {{"states", sim_states}, {"cost_steps", r.cost_steps}, {"ended_early", r.ended}}}};
  }

  const fs::path out = request.out.empty() ? dir / "verify" : request.out;
  fs::create_directories(out);
  Json tube = Json::array(), between = Json::array();
  for (const verify::IntervalBox& b : rep.check.tube.states) tube.push_back(BoxJson(b));
  Json verified_tube = Json::array();
  for (const verify::IntervalBox& b : rep.check.verified_tube.states)
    verified_tube.push_back(BoxJson(b));
  for (const verify::IntervalBox& b : rep.check.tube.between) between.push_back(BoxJson(b));
  Json barriers = Json::array();
  for (const envs::SafetyDescription::Barrier& b : safety->barriers)
    barriers.push_back({{"n", VectorJson(b.n)}, {"b", b.b}});
  const verify::CheckResult& r = rep.check;
  const Json j = {{"run", dir.string()},
                  {"env", rep.env},
                  {"algo", rep.algo},
                  {"shield", rep.shield},
                  {"method", verify::BoundMethodName(method.value())},
                  {"horizon", request.horizon},
                  {"dt", spec.dt},
                  {"split", request.split},
                  {"substeps", options.substeps},
                  {"init", BoxJson(x0)},
                  {"safe_set", barriers},
                  {"safe_set_model_barrier", model_barrier},
                  {"episode_seed", episode_seed},
                  {"outcome", verify::OutcomeName(r.outcome)},
                  {"verified_fraction", r.verified_fraction},
                  {"boxes", r.boxes},
                  {"open_boxes", static_cast<long long>(r.open.size())},
                  {"seconds", r.seconds},
                  {"budget", {{"seconds", request.time_budget_s}, {"boxes", request.max_boxes}}},
                  {"float_margin", abs.float_margin},
                  {"hull_tube_safe", r.tube.safe},
                  {"hull_tube_first_unsafe_step", r.tube.first_unsafe_step},
                  {"tube", tube},
                  {"between", between},
                  {"verified_tube", verified_tube},
                  {"counterexample", cex},
                  {"simulator",
                   {{"replays", rep.replays},
                    {"inside_hull_tube", rep.replays_inside},
                    {"with_cost", rep.replays_unsafe},
                    {"max_one_step_model_deviation", VectorJson(rep.model_deviation)},
                    {"trajectories", replays}}}};
  rep.json = out / "verify.json";
  WriteFileAtomically(rep.json, j.dump(1) + "\n");

  // The tube of each barrier's state entry against time.
  TubePlot plot;
  plot.out = out / "tube.png";
  plot.title = rep.algo + (rep.shield == "none" ? "" : " + " + rep.shield) + " on " + rep.env +
               ": " + verify::OutcomeName(r.outcome);
  plot.dt = spec.dt;
  for (const envs::SafetyDescription::Barrier& b : safety->barriers) {
    Eigen::Index entry = 0;
    b.n.cwiseAbs().maxCoeff(&entry);
    if (std::find(plot.entries.begin(), plot.entries.end(), entry) == plot.entries.end())
      plot.entries.push_back(static_cast<int>(entry));
    plot.limits.push_back(b.b / b.n(entry));
  }
  if (plot.entries.empty()) plot.entries = {0, 1};  // the moving discs: the robot's position
  // Verified: the verified boxes' tube, which stays in the safe set; else the whole box's.
  const bool verified = r.outcome == verify::CheckResult::Outcome::kVerified;
  plot.tube_label =
      verified ? "reachable tube of the verified boxes" : "reachable tube of the whole box";
  for (const verify::IntervalBox& b : verified ? r.verified_tube.states : r.tube.states) {
    std::vector<std::pair<double, double>> row;
    for (int e : plot.entries) row.emplace_back(b[e].lo, b[e].hi);
    plot.tube.push_back(row);
  }
  for (const auto& t : replays) {
    std::vector<std::vector<double>> traj;
    for (const auto& s : t) {
      std::vector<double> row;
      for (int e : plot.entries) row.push_back(s[e].get<double>());
      traj.push_back(row);
    }
    plot.trajectories.push_back(traj);
  }
  for (const Eigen::VectorXd& s : cex_replay) {
    std::vector<double> row;
    for (int e : plot.entries) row.push_back(s(e));
    plot.counterexample.push_back(row);
  }
  PlotTube(plot);
  rep.plot = plot.out;
  return rep;
}

}  // namespace tailsafe::experiments
