#include "experiments/runner/bench.h"

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <numeric>
#include <utility>

#include "algos/cpo.h"
#include "algos/off_policy.h"
#include "algos/on_policy.h"
#include "algos/ppo_update.h"
#include "core/mlp.h"
#include "core/rng.h"
#include "envs/vector_env.h"
#include "experiments/runner/registry.h"
#include "risk/quantile.h"
#include "shields/projection.h"
#include "shields/shield.h"
#include "verify/bounds.h"
#include "verify/closed_loop.h"

namespace tailsafe::experiments {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// mlp_fwd_bwd/batch=B: forward and backward of a 2 x 64 tanh MLP, obs 4 -> 1 output, float;
// mlp_fwd_bwd_relu/batch=B the same with ReLU (RLtools' networks). FLOPs per sample: forward
// sum_l 2 in_l out_l; backward the same for dW plus dX of every layer but the first.
std::vector<BenchFigure> MlpForwardBackward(int batch, core::Activation activation) {
  const core::Mlp<float> mlp(core::MlpSpec{4, {64, 64}, 1, activation});
  core::Rng rng(1);
  core::Vector<float> params(mlp.num_params()), grad(mlp.num_params());
  mlp.Init(params, rng, {});
  auto ws = mlp.MakeWorkspace(batch);
  core::Matrix<float> x(4, batch), dy(1, batch);
  for (int i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.Normal());
  for (int i = 0; i < dy.size(); ++i) dy.data()[i] = static_cast<float>(rng.Normal());
  const double s = MedianSecondsPerCall([&] {
    mlp.Forward(params.data(), x, ws);
    mlp.Backward(params.data(), dy, ws, grad.data());
  });
  double flops = 2.0 * mlp.ForwardFlopsPerSample();
  for (int l = 1; l < mlp.num_layers(); ++l) flops += 2.0 * mlp.layer(l).in * mlp.layer(l).out;
  const std::string name =
      std::string(activation == core::Activation::kRelu ? "mlp_fwd_bwd_relu" : "mlp_fwd_bwd") +
      "/batch=" + std::to_string(batch);
  return {{name, batch / s, "samples/s"}, {name + "/gflops", flops * batch / s * 1e-9, "GFLOP/s"}};
}

// ppo_update/minibatch=B: one PPO-Lagrangian minibatch update (gather, actor with clipped
// surrogate and Lagrangian advantage, reward and cost critics, grad clipping, three Adam steps)
// with a 2 x 64 tanh Gaussian policy, obs 4, action 1.
std::vector<BenchFigure> PpoUpdate(int batch) {
  core::Rng rng(2);
  const int rollout_size = std::max(4096, batch);
  core::PolicyOptions po;
  algos::ActorCriticOptions options;
  options.max_minibatch = batch;
  algos::PpoActorCritic ac(std::make_unique<core::GaussianPolicy<float>>(4, 1, po), 1, options,
                           rng);
  core::RolloutBuffer rollout({rollout_size, 1, 4, 1, 2, 1});
  auto fill = [&](auto& m) {
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.Normal());
  };
  fill(rollout.obs), fill(rollout.raw_actions), fill(rollout.advantages), fill(rollout.returns);
  fill(rollout.cost_advantages), fill(rollout.cost_returns);
  rollout.logp.setConstant(-1.0f);
  std::vector<int> perm(rollout_size);
  std::iota(perm.begin(), perm.end(), 0);
  for (int i = rollout_size - 1; i > 0; --i)
    std::swap(perm[i], perm[rng.UniformInt(static_cast<std::uint64_t>(i + 1))]);
  core::Vector<float> lambdas = core::Vector<float>::Constant(1, 0.5f);
  algos::PpoUpdateOptions update;
  int offset = 0;
  const double s = MedianSecondsPerCall([&] {
    if (offset + batch > rollout_size) offset = 0;
    ac.UpdateMinibatch(rollout, perm.data() + offset, batch, lambdas, update);
    offset += batch;
  });
  return {{"ppo_update/minibatch=" + std::to_string(batch), batch / s, "samples/s"}};
}

// quantile_critic_fwd_bwd/N=n/batch=256: a 2 x 64 tanh quantile critic (obs 4 -> n sorted atoms
// by the cumulative softplus), forward and backward; quantile_critic_loss/N=n/batch=256 adds the
// quantile Huber loss against n target atoms per sample (O(n^2)); value_net_fwd_bwd/batch=256 is
// the plain value network of the same width for comparison.
std::vector<BenchFigure> QuantileCritic(int n) {
  const int batch = 256;
  risk::QuantileCriticOptions o;
  o.num_quantiles = n;
  const risk::QuantileCritic<float> critic(4, o);
  core::Rng rng(5);
  core::Vector<float> params(critic.num_params()), grad(critic.num_params());
  critic.Init(params, rng);
  auto ws = critic.MakeWorkspace(batch);
  core::Matrix<float> x(4, batch), d(n, batch), targets(n, batch);
  for (Eigen::Index i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.Normal());
  for (Eigen::Index i = 0; i < d.size(); ++i) d.data()[i] = static_cast<float>(rng.Normal());
  for (Eigen::Index i = 0; i < targets.size(); ++i)
    targets.data()[i] = static_cast<float>(rng.Normal());
  const double s = MedianSecondsPerCall([&] {
    critic.Forward(params.data(), x, ws);
    critic.Backward(params.data(), d, ws, grad.data());
  });
  const double s_loss = MedianSecondsPerCall([&] {
    critic.Forward(params.data(), x, ws);
    risk::QuantileHuberLoss<float>(ws.output(), targets, 1.0f, d);
    critic.Backward(params.data(), d, ws, grad.data());
  });
  const std::string suffix = "/N=" + std::to_string(n) + "/batch=256";
  return {{"quantile_critic_fwd_bwd" + suffix, batch / s, "samples/s"},
          {"quantile_critic_loss" + suffix, batch / s_loss, "samples/s"}};
}

std::vector<BenchFigure> ValueNet() {
  const int batch = 256;
  const core::Mlp<float> mlp(core::MlpSpec{4, {64, 64}, 1});
  core::Rng rng(6);
  core::Vector<float> params(mlp.num_params()), grad(mlp.num_params());
  mlp.Init(params, rng, {});
  auto ws = mlp.MakeWorkspace(batch);
  core::Matrix<float> x = core::Matrix<float>::Ones(4, batch),
                      d = core::Matrix<float>::Ones(1, batch);
  const double s = MedianSecondsPerCall([&] {
    mlp.Forward(params.data(), x, ws);
    mlp.Backward(params.data(), d, ws, grad.data());
  });
  return {{"value_net_fwd_bwd/batch=256", batch / s, "samples/s"}};
}

// env_step/ENV: single-env steps per second with uniformly random actions, resets included;
// for the tasks with env.planar_joints (the default), with the hinges (planar_joints = false),
// so that the figure keeps its meaning. env_step_planar/ENV: with the planar joints
// (envs/half_cheetah.h).
std::vector<BenchFigure> EnvStep(const std::string& name, bool planar = false) {
  Config config;
  if (planar || name == "cartpole-safe" || name == "half-cheetah-safe")
    config.Set("env.planar_joints", planar ? "true" : "false");
  std::unique_ptr<envs::Env> env = MakeEnv(name, config);
  const envs::EnvSpec& spec = env->spec();
  env->Seed(1);
  core::Rng rng(2);
  // A table of random actions, so that drawing them does not count.
  const int table = 4096;
  core::Matrix<float> actions(spec.act_dim, table);
  for (int j = 0; j < table; ++j)
    for (int i = 0; i < spec.act_dim; ++i)
      actions(i, j) =
          spec.discrete()
              ? static_cast<float>(rng.UniformInt(static_cast<std::uint64_t>(spec.num_actions)))
              : static_cast<float>(rng.Uniform(spec.act_low(i), spec.act_high(i)));
  core::Vector<float> obs(spec.obs_dim);
  envs::StepOutput out;
  out.Resize(spec);
  env->Reset(obs);
  int k = 0;
  const int chunk = 1000;
  const double s = MedianSecondsPerCall([&] {
    for (int i = 0; i < chunk; ++i) {
      (void)env->Step(actions.col(k), out);
      k = (k + 1) % table;
      if (out.terminated || out.truncated) env->Reset(obs);
    }
  });
  return {{(planar ? "env_step_planar/" : "env_step/") + name, chunk / s, "steps/s"}};
}

// env_step_vec/ENV/threads=T: a vector of 16 envs stepped by T threads (total steps/s), and the
// speed-up of 2 threads over 1.
std::vector<BenchFigure> VectorEnvStep(const std::string& name) {
  const int n = 16;
  double rate[3] = {0, 0, 0};
  for (int threads : {1, 2}) {
    std::vector<std::unique_ptr<envs::Env>> list;
    for (int i = 0; i < n; ++i) list.push_back(MakeEnv(name));
    envs::VectorEnv venv(std::move(list), threads);
    venv.Seed(1);
    const envs::EnvSpec& spec = venv.spec();
    core::Matrix<float> obs(spec.obs_dim, n), actions(spec.act_dim, n);
    core::Rng rng(3);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < spec.act_dim; ++i)
        actions(i, j) = spec.discrete()
                            ? 0.0f
                            : static_cast<float>(rng.Uniform(spec.act_low(i), spec.act_high(i)));
    venv.Reset(obs);
    envs::VectorStepOutput out;
    out.Resize(spec, n);
    const double s = MedianSecondsPerCall([&] {
      for (int i = 0; i < 50; ++i) (void)venv.Step(actions, out);
    });
    rate[threads] = 50.0 * n / s;
  }
  const std::string base = "env_step_vec/" + name;
  return {{base + "/threads=1", rate[1], "steps/s"},
          {base + "/threads=2", rate[2], "steps/s"},
          {base + "/speedup", rate[2] / rate[1], "x"}};
}

// train/ALGO/ENV: env steps per second end to end (collection with 4 envs on 2 threads, GAE,
// updates), default options, after one warm-up epoch.
std::vector<BenchFigure> Train(const std::string& algo, const std::string& env,
                               std::int64_t steps) {
  Config defaults;
  const std::unique_ptr<AlgoSetup> setup = ReadAlgo(algo, defaults);
  const algos::OnPolicyOptions o;  // the default rollout size
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < setup->num_envs(); ++i) list.push_back(MakeEnv(env));
  const std::unique_ptr<algos::Algorithm> trainer = setup->MakeTrainer(std::move(list), 1);
  const std::int64_t epoch = static_cast<std::int64_t>(o.num_envs) * o.steps_per_env;
  trainer->Train(epoch, nullptr);
  const auto t0 = Clock::now();
  const algos::TrainSummary s = trainer->Train(epoch + steps, nullptr);
  const double dt = Seconds(t0, Clock::now());
  return {{"train/" + algo + "/" + env, static_cast<double>(s.steps - epoch) / dt, "steps/s"}};
}

// train/ALGO/ENV for sac-lag and wcsac: env steps per second end to end (one env, one gradient
// step per env step at batch 256, default options), measured after learning has started.
std::vector<BenchFigure> TrainOffPolicy(const std::string& algo, const std::string& env,
                                        std::int64_t steps) {
  algos::OffPolicyOptions o;
  TS_CHECK(algos::ConfigureOffPolicyAlgo(algo, &o).ok());
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i) list.push_back(MakeEnv(env));
  algos::OffPolicyTrainer trainer(std::move(list), o, 1);
  const std::int64_t warm_up = o.learning_starts + 500;
  trainer.Train(warm_up, nullptr);
  const auto t0 = Clock::now();
  const algos::TrainSummary s = trainer.Train(warm_up + steps, nullptr);
  const double dt = Seconds(t0, Clock::now());
  return {{"train/" + algo + "/" + env, static_cast<double>(s.steps - warm_up) / dt, "steps/s"}};
}

// ALGO_update/batch=B: off-policy gradient steps per second, each one full step of critics
// (twin reward, one cost), actor, temperature, multiplier and targets, default options, with
// point-circle's shapes (obs 4, action 2) on a random replay batch.
std::vector<BenchFigure> OffPolicyUpdate(const std::string& algo, int batch) {
  algos::OffPolicyOptions o;
  TS_CHECK(algos::ConfigureOffPolicyAlgo(algo, &o).ok());
  o.sac.batch_size = batch;
  algos::SacAgent<float> agent(4, 2, 1, o.sac, 5.0, 3);
  agent.set_lambda(0, 0.5);  // the cost term's backward pass runs too
  core::ReplayBuffer replay({4096, 4, 2, 1});
  core::Rng rng(4);
  core::Vector<float> obs(4), next(4), action(2), cost(1);
  for (int i = 0; i < 4096; ++i) {
    for (int j = 0; j < 4; ++j)
      obs(j) = static_cast<float>(rng.Normal()), next(j) = static_cast<float>(rng.Normal());
    for (int j = 0; j < 2; ++j) action(j) = static_cast<float>(rng.Uniform(-1, 1));
    cost(0) = rng.Uniform() < 0.2 ? 1.0f : 0.0f;
    replay.Add(obs, action, static_cast<float>(rng.Normal()), cost, next, rng.Uniform() < 0.01);
  }
  core::ReplayBatch b;
  b.Resize({4096, 4, 2, 1}, batch);
  const double s = MedianSecondsPerCall([&] {
    replay.Sample(rng, b);
    agent.Update(b);
  });
  return {{algo == "wcsac" ? "wcsac_update/batch=" + std::to_string(batch)
                           : "sac_lag_update/batch=" + std::to_string(batch),
           1.0 / s, "updates/s"}};
}

// shield_projection/BACKEND/dim=D: latency of one projection onto {G a <= h, box} (D rows of G,
// at least 2, plus the box [-1, 1]^D), each call timed on its own over random instances whose
// action is unsafe (so the back end runs); median and 99th percentile in microseconds, clock
// reads (~20 ns) included.
std::vector<BenchFigure> ShieldProjection(shields::ProjectionBackend backend, int dim) {
  core::Rng rng(7);
  const int instances = 1000, m = std::max(2, dim);
  std::vector<shields::ProjectionProblem> problems;
  std::vector<core::Vector<double>> actions;
  while (static_cast<int>(problems.size()) < instances) {
    shields::ProjectionProblem p;
    p.lb = core::Vector<double>::Constant(dim, -1);
    p.ub = core::Vector<double>::Constant(dim, 1);
    p.g.resize(m, dim);
    core::Vector<double> x0(dim), a(dim);
    for (int j = 0; j < dim; ++j) x0(j) = rng.Uniform(-1, 1), a(j) = x0(j) + 2 * rng.Normal();
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < dim; ++j) p.g(i, j) = rng.Normal();
    p.h = p.g * x0;
    for (int i = 0; i < m; ++i) p.h(i) += rng.Uniform(0, 0.5);
    const bool safe = ((p.g * a - p.h).maxCoeff() <= 0) && (a.cwiseAbs().maxCoeff() <= 1);
    if (safe) continue;
    problems.push_back(std::move(p));
    actions.push_back(a);
  }
  shields::ProjectorOptions options;
  options.backend = backend;
  shields::Projector projector(options);
  shields::ProjectionResult out;
  for (int i = 0; i < instances; ++i)
    TS_CHECK(projector.Project(problems[i], actions[i], &out).ok());
  const int passes = backend == shields::ProjectionBackend::kExact ? 20 : 3;
  std::vector<double> us;
  us.reserve(static_cast<std::size_t>(passes * instances));
  for (int pass = 0; pass < passes; ++pass)
    for (int i = 0; i < instances; ++i) {
      const auto t0 = Clock::now();
      const core::Status s = projector.Project(problems[i], actions[i], &out);
      us.push_back(Seconds(t0, Clock::now()) * 1e6);
      TS_CHECK(s.ok()) << s.ToString();
    }
  std::sort(us.begin(), us.end());
  const std::string name = std::string("shield_projection/") +
                           shields::ProjectionBackendName(backend) + "/dim=" + std::to_string(dim);
  return {{name + "/median_us", us[us.size() / 2], "us"},
          {name + "/p99_us", us[us.size() * 99 / 100], "us"}};
}

// cpo_dual/BACKEND/K=k: one solve of CPO's K-constraint dual (algos/dual_qp.h) on random
// feasible instances (H, g, B from normals, 8 parameters); median and p99 in microseconds.
std::vector<BenchFigure> CpoDual(algos::DualBackend backend, int k) {
  core::Rng rng(3);
  struct Instance {
    double q;
    core::Vector<double> r, c;
    core::Matrix<double> s;
  };
  std::vector<Instance> instances;
  const int n = 8;
  for (int i = 0; i < 200; ++i) {
    core::Matrix<double> a(n, n), b(k, n);
    core::Vector<double> g(n);
    for (int j = 0; j < a.size(); ++j) a.data()[j] = rng.Normal();
    for (int j = 0; j < b.size(); ++j) b.data()[j] = rng.Normal();
    for (int j = 0; j < n; ++j) g(j) = rng.Normal();
    const core::Matrix<double> h_inv =
        (a * a.transpose() + 0.5 * core::Matrix<double>::Identity(n, n)).inverse();
    Instance in{g.dot(h_inv * g), b * (h_inv * g), core::Vector<double>(k),
                b * h_inv * b.transpose()};
    for (int j = 0; j < k; ++j) in.c(j) = -0.05 * rng.Uniform();
    instances.push_back(std::move(in));
  }
  std::vector<double> us;
  for (int pass = 0; pass < 3; ++pass)
    for (const Instance& in : instances) {
      const auto t0 = Clock::now();
      const auto d = algos::SolveCpoDualMulti(in.q, in.r, in.s, in.c, 0.02, backend);
      us.push_back(Seconds(t0, Clock::now()) * 1e6);
      TS_CHECK(d.ok()) << d.status().ToString();
    }
  std::sort(us.begin(), us.end());
  const std::string name = std::string("cpo_dual/") +
                           (backend == algos::DualBackend::kNlopt ? "nlopt" : "ceres") +
                           "/K=" + std::to_string(k);
  return {{name + "/median_us", us[us.size() / 2], "us"},
          {name + "/p99_us", us[us.size() * 99 / 100], "us"}};
}

// shield_filter/NAME/ENV: latency of one full shield call (state read, model, constraint rows,
// projection, monitor) along random-policy episodes; median and p99 in microseconds.
std::vector<BenchFigure> ShieldFilter(const std::string& shield, const std::string& env_name) {
  Config config;
  std::unique_ptr<envs::Env> env = MakeEnv(env_name, config), explore = MakeEnv(env_name, config);
  auto made = shields::MakeShield(shield, *env, shields::ShieldOptions{}, explore.get());
  TS_CHECK(made.ok()) << made.status().ToString();
  shields::Shield& sh = *made.value();
  const envs::EnvSpec& spec = env->spec();
  core::Rng rng(3);
  core::Vector<float> obs(spec.obs_dim), a(spec.act_dim), out(spec.act_dim);
  envs::StepOutput step;
  step.Resize(spec);
  std::vector<double> us;
  us.reserve(40000);
  env->Seed(5);
  env->Reset(obs);
  while (us.size() < 40000) {
    for (int i = 0; i < spec.act_dim; ++i) a(i) = static_cast<float>(rng.Uniform(-1, 1));
    shields::ShieldOutcome o;
    const auto t0 = Clock::now();
    const core::Status s = sh.Filter(*env, a, out, &o);
    us.push_back(Seconds(t0, Clock::now()) * 1e6);
    TS_CHECK(s.ok()) << s.ToString();
    TS_CHECK(env->Step(out, step).ok());
    if (step.terminated || step.truncated) env->Reset(obs);
  }
  std::sort(us.begin(), us.end());
  const std::string name = "shield_filter/" + shield + "/" + env_name;
  return {{name + "/median_us", us[us.size() / 2], "us"},
          {name + "/p99_us", us[us.size() * 99 / 100], "us"}};
}

// verify_<method>/width=W: output bounds of a 2 x W ReLU MLP (obs 4 -> 2 outputs, the trained
// policies' shape) over a box of half-width 0.1 (with unstable neurons for alpha-CROWN's 100
// ascent steps), in bounds per second.
std::vector<BenchFigure> VerifyBounds(verify::BoundMethod method, int width) {
  core::MlpSpec spec{4, {width, width}, 2};
  spec.hidden_activation = core::Activation::kRelu;
  const core::Mlp<float> mlp(spec);
  core::Rng rng(5);
  core::Vector<float> params(mlp.num_params());
  mlp.Init(params, rng, {});
  const verify::Network net(mlp, params.data());
  verify::Box box{Eigen::VectorXd::Constant(4, -0.1), Eigen::VectorXd::Constant(4, 0.1)};
  const double s = MedianSecondsPerCall([&] { verify::OutputBounds(net, box, method); }, 0.1, 5);
  const std::string name =
      std::string("verify_") + verify::BoundMethodName(method) + "/width=" + std::to_string(width);
  return {{name, 1 / s, "bounds/s"}};
}

// verify_reach/<task>/<mode>: closed-loop reachability per control step (verify/reach.h) of a
// 64 x 64 tanh policy (random init, the trained policies' shape) on the task's loop model
// (envs::Env::loop_model) from a box of half-width 0.01 about the state of a reset (seed 1), 4
// sub-steps per control step, CROWN bounds; mode box: the input box alone, closed-loop: with the
// controller's mean-value form and the carried parallelepiped (where the observation is the
// state). Control steps per second (10-step tubes).
std::vector<BenchFigure> VerifyReach(const std::string& env_name, bool closed_loop) {
  const std::unique_ptr<envs::Env> env = MakeEnv(env_name);
  core::Vector<float> obs(env->spec().obs_dim);
  env->Seed(1);
  env->Reset(obs);
  const envs::ControlAffineModel& model = *env->loop_model();
  const int n = model.state_dim(), k = model.act_dim(), m = env->spec().obs_dim;
  std::vector<double> centre(n);
  TS_CHECK(env->GetLoopState(centre.data()));
  core::MlpSpec spec{m, {64, 64}, k};
  const core::Mlp<float> mlp(spec);
  core::Rng rng(6);
  core::Vector<float> params(mlp.num_params());
  mlp.Init(params, rng, {});
  verify::PolicyAbstraction a;
  const envs::Env* task = env.get();
  a.observe = [task](const core::Interval* st, core::Interval* o) {
    return task->ObservationBox(st, o);
  };
  a.obs_dim = m;
  a.observation_is_state = m == n && env->loop_model() == env->model();
  a.act_low = env->spec().act_low.cast<double>();
  a.act_high = env->spec().act_high.cast<double>();
  a.input_offset = env->safety()->input_offset;
  a.input_scale = env->safety()->input_scale;
  const auto controller =
      verify::PolicyController::Make(model, a, verify::Network(mlp, params.data()));
  TS_CHECK(controller.ok()) << controller.status().ToString();
  verify::IntervalBox x0(n);
  for (int i = 0; i < n; ++i) x0[i] = core::Interval(centre[i] - 0.01, centre[i] + 0.01);
  const verify::InputSlope slope = controller.value().AsInputSlope();
  const int steps = 10;
  const double s = MedianSecondsPerCall(
      [&] {
        const auto t =
            verify::ReachTube(model, controller.value().AsInputBounds(), x0, steps, env->spec().dt,
                              nullptr, 1, 4, closed_loop ? &slope : nullptr);
        TS_CHECK(t.ok() && t.value().valid_steps == steps);
      },
      0.2, 5);
  return {
      {"verify_reach/" + env_name + (closed_loop ? "/closed-loop" : "/box"), steps / s, "steps/s"}};
}

}  // namespace

std::string BenchFigureJson(const BenchFigure& f) {
  using Json = nlohmann::ordered_json;
  const Json value = std::isfinite(f.value) ? Json(f.value) : Json(nullptr);
  return Json{{"name", f.name}, {"value", value}, {"unit", f.unit}}.dump();
}

double MedianSecondsPerCall(const std::function<void()>& body, double rep_seconds, int reps) {
  // Warm up and calibrate the calls per repetition.
  long calls = 1;
  for (;;) {
    const auto t0 = Clock::now();
    for (long i = 0; i < calls; ++i) body();
    const double dt = Seconds(t0, Clock::now());
    if (dt >= rep_seconds / 4) {
      calls = std::max(1L, static_cast<long>(calls * rep_seconds / dt));
      break;
    }
    calls *= 4;
  }
  std::vector<double> per_call;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = Clock::now();
    for (long i = 0; i < calls; ++i) body();
    per_call.push_back(Seconds(t0, Clock::now()) / static_cast<double>(calls));
  }
  std::nth_element(per_call.begin(), per_call.begin() + reps / 2, per_call.end());
  return per_call[reps / 2];
}

std::vector<BenchCase> AllBenchCases() {
  std::vector<BenchCase> cases;
  for (int b : {64, 100, 256, 1024, 4096})
    cases.push_back({"mlp_fwd_bwd/batch=" + std::to_string(b),
                     [b] { return MlpForwardBackward(b, core::Activation::kTanh); }});
  for (int b : {100, 256})
    cases.push_back({"mlp_fwd_bwd_relu/batch=" + std::to_string(b),
                     [b] { return MlpForwardBackward(b, core::Activation::kRelu); }});
  for (int b : {64, 4096})
    cases.push_back({"ppo_update/minibatch=" + std::to_string(b), [b] { return PpoUpdate(b); }});
  cases.push_back({"value_net_fwd_bwd/batch=256", [] { return ValueNet(); }});
  for (int n : {25, 200})
    cases.push_back({"quantile_critic/N=" + std::to_string(n), [n] { return QuantileCritic(n); }});
  for (const EnvEntry& e : EnvRegistry()) {
    const std::string name = e.name;
    cases.push_back({"env_step/" + name, [name] { return EnvStep(name); }});
  }
  // The planar formulations (envs/half_cheetah.h): the same motion with fewer ODE rows.
  for (const std::string name : {"cartpole-safe", "half-cheetah-safe"})
    cases.push_back({"env_step_planar/" + name, [name] { return EnvStep(name, true); }});
  cases.push_back({"env_step_vec/cartpole-safe", [] { return VectorEnvStep("cartpole-safe"); }});
  cases.push_back(
      {"train/ppo-lag/cartpole-safe", [] { return Train("ppo-lag", "cartpole-safe", 200000); }});
  cases.push_back(
      {"train/cpo/cartpole-safe", [] { return Train("cpo", "cartpole-safe", 200000); }});
  cases.push_back(
      {"train/dppo-lag/cartpole-safe", [] { return Train("dppo-lag", "cartpole-safe", 200000); }});
  cases.push_back({"train/ppo-lag/half-cheetah-safe",
                   [] { return Train("ppo-lag", "half-cheetah-safe", 40000); }});
  cases.push_back({"wcsac_update/batch=256", [] { return OffPolicyUpdate("wcsac", 256); }});
  cases.push_back({"sac_lag_update/batch=256", [] { return OffPolicyUpdate("sac-lag", 256); }});
  cases.push_back(
      {"train/wcsac/point-circle", [] { return TrainOffPolicy("wcsac", "point-circle", 1500); }});
  cases.push_back({"train/sac-lag/point-circle",
                   [] { return TrainOffPolicy("sac-lag", "point-circle", 4000); }});
  for (auto [backend, dim] : {std::pair{shields::ProjectionBackend::kExact, 1},
                              {shields::ProjectionBackend::kExact, 2},
                              {shields::ProjectionBackend::kExact, 4},
                              {shields::ProjectionBackend::kNlopt, 2},
                              {shields::ProjectionBackend::kCeres, 2},
                              {shields::ProjectionBackend::kNlopt, 4},
                              {shields::ProjectionBackend::kCeres, 4}})
    cases.push_back({std::string("shield_projection/") + shields::ProjectionBackendName(backend) +
                         "/dim=" + std::to_string(dim),
                     [backend, dim] { return ShieldProjection(backend, dim); }});
  for (algos::DualBackend backend : {algos::DualBackend::kNlopt, algos::DualBackend::kCeres})
    for (int k : {2, 3})
      cases.push_back({std::string("cpo_dual/") +
                           (backend == algos::DualBackend::kNlopt ? "nlopt" : "ceres") +
                           "/K=" + std::to_string(k),
                       [backend, k] { return CpoDual(backend, k); }});
  for (const char* shield : {"cbf", "safety-layer", "lyapunov"})
    for (const char* env : {"cartpole-safe", "point-circle"})
      cases.push_back({std::string("shield_filter/") + shield + "/" + env,
                       [shield, env] { return ShieldFilter(shield, env); }});
  for (verify::BoundMethod m :
       {verify::BoundMethod::kIbp, verify::BoundMethod::kCrown, verify::BoundMethod::kAlphaCrown})
    for (int width : {16, 64})
      cases.push_back(
          {std::string("verify_") + verify::BoundMethodName(m) + "/width=" + std::to_string(width),
           [m, width] { return VerifyBounds(m, width); }});
  for (const char* env : {"cartpole-safe", "point-circle", "safe-navigation", "drone-landing"})
    cases.push_back(
        {std::string("verify_reach/") + env + "/box", [env] { return VerifyReach(env, false); }});
  // The mean-value form needs the observation to be the state.
  for (const char* env : {"cartpole-safe", "point-circle"})
    cases.push_back({std::string("verify_reach/") + env + "/closed-loop",
                     [env] { return VerifyReach(env, true); }});
  return cases;
}

}  // namespace tailsafe::experiments
