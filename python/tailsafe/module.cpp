// The Python extension `tailsafe._tailsafe`: the tasks, the vector env, training, trained
// policies and the risk measures, over the same library the CLI uses. python/tailsafe/__init__.py
// wraps it into the public API (Safety-Gymnasium's reset/step tuples, spaces, dict configs).
//
// Arrays: observations are float32 as the tasks compute them; actions are read in place from a
// C-contiguous float32 array (any other array is converted once). The vector env's outputs are
// fresh arrays, or with copy=False views of its own buffers, overwritten by the next step
// (Gymnasium's vector-env `copy` flag). Errors: bad options and actions raise ValueError with the
// CLI's one-line message; a diverged training run raises RuntimeError.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/rng.h"
#include "envs/vector_env.h"
#include "experiments/runner/config.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/registry.h"
#include "experiments/runner/run.h"
#include "risk/risk_measure.h"

namespace py = pybind11;

namespace tailsafe::experiments {
namespace {

using Options = std::map<std::string, std::string>;
using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

void Check(const core::Status& s) {
  if (!s.ok()) throw UsageError(s.message());
}

// env.* options from keyword names ("mass" -> env.mass; dotted keys as given).
Config EnvConfig(const Options& options) {
  Config config;
  for (const auto& [key, value] : options)
    config.Set(key.rfind("env.", 0) == 0 ? key : "env." + key, value);
  return config;
}

std::unique_ptr<envs::Env> MakeChecked(const std::string& name, const Options& options) {
  Config config = EnvConfig(options);
  std::unique_ptr<envs::Env> env = MakeEnv(name, config);
  config.CheckAllUsed();
  return env;
}

py::array_t<float> CopyOut(const float* data, std::vector<py::ssize_t> shape) {
  py::array_t<float> a(shape);
  std::memcpy(a.mutable_data(), data, sizeof(float) * a.size());
  return a;
}

py::dict SpecDict(const envs::EnvSpec& s) {
  py::dict d;
  d["name"] = s.name;
  d["obs_dim"] = s.obs_dim;
  d["act_dim"] = s.act_dim;
  d["num_actions"] = s.num_actions;
  d["act_low"] = CopyOut(s.act_low.data(), {s.act_low.size()});
  d["act_high"] = CopyOut(s.act_high.data(), {s.act_high.size()});
  d["cost_names"] = s.cost_names;
  d["reward_names"] = s.reward_names;
  d["max_episode_steps"] = s.max_episode_steps;
  d["dt"] = s.dt;
  d["has_success"] = s.has_success;
  d["has_collisions"] = s.has_collisions;
  return d;
}

// An action from Python: an integer for a discrete task, else act_dim numbers.
void ReadAction(const envs::EnvSpec& spec, const py::handle& a, core::Vector<float>& out) {
  const FloatArray arr = FloatArray::ensure(a);
  if (!arr) throw UsageError("step: the action is not an array of numbers");
  if (arr.size() != spec.act_dim)
    throw UsageError("step: the action has " + std::to_string(arr.size()) + " entries, " +
                     spec.name + " takes " + std::to_string(spec.act_dim));
  std::memcpy(out.data(), arr.data(), sizeof(float) * spec.act_dim);
}

// One task.
class PyEnv {
 public:
  PyEnv(const std::string& name, const Options& options) : env_(MakeChecked(name, options)) {
    const envs::EnvSpec& s = env_->spec();
    obs_.resize(s.obs_dim);
    action_.resize(s.act_dim);
    out_.Resize(s);
  }
  py::dict spec() const { return SpecDict(env_->spec()); }
  void seed(std::uint64_t seed) { env_->Seed(seed); }
  py::array_t<float> reset() {
    env_->Reset(obs_);
    return CopyOut(obs_.data(), {obs_.size()});
  }
  // (obs, reward, costs per channel, terminated, truncated, success, collision, unstable)
  py::tuple step(const py::handle& action) {
    const envs::EnvSpec& s = env_->spec();
    ReadAction(s, action, action_);
    Check(env_->Step(action_, out_));
    return py::make_tuple(CopyOut(out_.obs.data(), {s.obs_dim}), out_.reward,
                          CopyOut(out_.costs.data(), {s.num_costs}), out_.terminated,
                          out_.truncated, out_.success, out_.collision, out_.unstable);
  }
  int episode_step() const { return env_->episode_step(); }

 private:
  std::unique_ptr<envs::Env> env_;
  core::Vector<float> obs_, action_;
  envs::StepOutput out_;
};

// N copies stepped together with auto-reset (envs/vector_env.h); env i is seeded with
// Rng(seed).Split(i), as in training.
class PyVectorEnv {
 public:
  PyVectorEnv(const std::string& name, int num_envs, int threads, bool copy, const Options& opts)
      : copy_(copy) {
    if (num_envs < 1) throw UsageError("make_vec: num_envs must be at least 1");
    if (threads < 1) throw UsageError("make_vec: threads must be at least 1");
    std::vector<std::unique_ptr<envs::Env>> list;
    for (int i = 0; i < num_envs; ++i) list.push_back(MakeChecked(name, opts));
    vec_ = std::make_unique<envs::VectorEnv>(std::move(list), threads);
    const envs::EnvSpec& s = vec_->spec();
    obs_.resize(s.obs_dim, num_envs);
    out_.Resize(s, num_envs);
  }
  py::dict spec() const { return SpecDict(vec_->spec()); }
  int num_envs() const { return vec_->num_envs(); }
  void seed(std::uint64_t seed) { vec_->Seed(seed); }
  py::array_t<float> reset(py::object self) {
    vec_->Reset(obs_);
    return Matrix(obs_, self);
  }
  // (obs, rewards, costs (N x channels), terminated, truncated, final_obs)
  py::tuple step(const py::handle& actions, py::object self) {
    const envs::EnvSpec& s = vec_->spec();
    const FloatArray a = FloatArray::ensure(actions);
    const int n = vec_->num_envs();
    if (!a || a.size() != static_cast<py::ssize_t>(s.act_dim) * n)
      throw UsageError("step: actions must have shape (" + std::to_string(n) + ", " +
                       std::to_string(s.act_dim) + ")");
    // Row-major (N, act_dim) is the column-major (act_dim x N) matrix the envs read: no copy.
    const Eigen::Map<const core::Matrix<float>> m(a.data(), s.act_dim, n);
    Check(vec_->Step(m, out_));
    py::array_t<bool> term(n), trunc(n);
    for (int i = 0; i < n; ++i) {
      term.mutable_at(i) = out_.terminated[i] != 0;
      trunc.mutable_at(i) = out_.truncated[i] != 0;
    }
    return py::make_tuple(Matrix(out_.obs, self), Row(out_.rewards, self), Matrix(out_.costs, self),
                          term, trunc, Matrix(out_.final_obs, self));
  }

 private:
  // A (cols x rows) column-major matrix as a row-major (N, rows) array: a copy, or a view that
  // keeps this object alive.
  py::array_t<float> Matrix(const core::Matrix<float>& m, py::object self) const {
    const std::vector<py::ssize_t> shape = {m.cols(), m.rows()};
    if (copy_) return CopyOut(m.data(), shape);
    return py::array_t<float>(shape, m.data(), self);
  }
  py::array_t<float> Row(const core::RowVector<float>& r, py::object self) const {
    if (copy_) return CopyOut(r.data(), {r.size()});
    return py::array_t<float>({r.size()}, r.data(), self);
  }
  bool copy_;
  std::unique_ptr<envs::VectorEnv> vec_;
  core::Matrix<float> obs_;
  envs::VectorStepOutput out_;
};

// A trained policy loaded from a run directory.
class PyPolicy {
 public:
  explicit PyPolicy(const std::string& dir) {
    const std::string config_path = dir + "/config.ini", checkpoint = dir + "/checkpoint.bin";
    if (!std::filesystem::exists(config_path) || !std::filesystem::exists(checkpoint))
      throw UsageError("load: '" + dir +
                       "' holds no config.ini and checkpoint.bin (not a finished run?)");
    config_.LoadIni(config_path);
    env_name_ = config_.GetString("train.env", "");
    algo_ = config_.GetString("train.algo", "");
    const std::unique_ptr<AlgoSetup> setup = ReadAlgo(algo_, config_);
    const std::unique_ptr<envs::Env> env = MakeEnv(env_name_, config_);
    spec_ = env->spec();
    policy_ = setup->MakePolicy(spec_);
    Check(policy_->Load(checkpoint));
    samples_ = setup->samples_actions();
    obs_.resize(spec_.obs_dim);
    action_.resize(spec_.act_dim);
    for (const auto& [key, value] : config_.given())
      if (key.rfind("env.", 0) == 0) env_options_[key] = value;
  }
  const std::string& env_name() const { return env_name_; }
  const std::string& algo() const { return algo_; }
  const Options& env_options() const { return env_options_; }
  py::dict spec() const { return SpecDict(spec_); }
  // The deterministic action (the mode), or a sample of the stochastic policy from the sampling
  // stream (seed()).
  void seed(std::uint64_t seed) { rng_ = core::Rng(seed); }
  py::array_t<float> act(const py::handle& obs, bool deterministic) {
    const FloatArray o = FloatArray::ensure(obs);
    if (!o || o.size() != spec_.obs_dim)
      throw UsageError("act: the observation must have " + std::to_string(spec_.obs_dim) +
                       " entries (" + env_name_ + ")");
    std::memcpy(obs_.data(), o.data(), sizeof(float) * spec_.obs_dim);
    if (!deterministic) {
      if (!samples_) throw UsageError("act: " + algo_ + " has no sampled policy");
      policy_->SampleAction(obs_, rng_, action_);
    } else {
      policy_->Act(obs_, action_);
    }
    return CopyOut(action_.data(), {spec_.act_dim});
  }
  // The cost critic's quantile atoms at obs (empty without a quantile cost critic).
  std::vector<double> cost_quantiles(const py::handle& obs) {
    const FloatArray o = FloatArray::ensure(obs);
    if (!o || o.size() != spec_.obs_dim)
      throw UsageError("cost_quantiles: the observation must have " +
                       std::to_string(spec_.obs_dim) + " entries");
    std::memcpy(obs_.data(), o.data(), sizeof(float) * spec_.obs_dim);
    return policy_->CostAtoms(obs_);
  }

 private:
  Config config_;
  std::string env_name_, algo_;
  envs::EnvSpec spec_;
  std::unique_ptr<algos::DeployedPolicy> policy_;
  bool samples_ = false;
  core::Vector<float> obs_, action_;
  core::Rng rng_{0};
  Options env_options_;
};

// Trains one run (TrainRequest): returns its directory.
std::string Train(const Options& config, const std::string& out, const std::string& run_dir,
                  bool quiet) {
  TrainRequest request;
  for (const auto& [key, value] : config) request.config.Set(key, value);
  request.out = out;
  request.run_dir = run_dir;
  request.quiet = quiet;
  py::gil_scoped_release release;
  return RunTraining(request).dir.string();
}

risk::RiskOptions ReadRisk(const std::string& kind, double alpha, const std::string& tail,
                           double beta, double eta) {
  risk::RiskOptions o;
  const core::Result<risk::RiskKind> k = risk::ParseRiskKind(kind);
  if (!k.ok()) throw UsageError("risk: " + k.status().message());
  o.kind = k.value();
  if (tail != "upper" && tail != "lower")
    throw UsageError("risk: tail must be 'upper' (costs) or 'lower' (returns), got '" + tail + "'");
  o.tail = tail == "upper" ? risk::Tail::kUpper : risk::Tail::kLower;
  o.alpha = alpha, o.beta = beta, o.eta = eta;
  Check(o.Validate());
  return o;
}

double RiskOfSamples(const DoubleArray& samples, const std::string& kind, double alpha,
                     const std::string& tail, double beta, double eta) {
  const risk::RiskMeasure m(ReadRisk(kind, alpha, tail, beta, eta));
  const Eigen::Map<const core::Vector<double>> x(samples.data(), samples.size());
  core::Vector<double> grad(samples.size());
  const core::Result<double> r = m.OfSamples(x, grad);
  if (!r.ok()) throw UsageError("risk: " + r.status().message());
  return r.value();
}

double RiskOfAtoms(const DoubleArray& atoms, const std::string& kind, double alpha,
                   const std::string& tail, double beta, double eta) {
  const risk::RiskMeasure m(ReadRisk(kind, alpha, tail, beta, eta));
  const Eigen::Map<const core::Vector<double>> x(atoms.data(), atoms.size());
  const core::Result<double> r = m.OfAtoms(x);
  if (!r.ok()) throw UsageError("risk: " + r.status().message());
  return r.value();
}

py::dict CostTail(const std::vector<double>& costs, double alpha, double limit) {
  const core::Result<risk::TailStats> r = risk::CostTailStats(costs, alpha, limit);
  if (!r.ok()) throw UsageError("cost_tail_stats: " + r.status().message());
  py::dict d;
  d["mean"] = r.value().mean;
  d["var"] = r.value().var;
  d["cvar"] = r.value().cvar;
  d["exceed"] = r.value().exceed;
  return d;
}

}  // namespace
}  // namespace tailsafe::experiments

PYBIND11_MODULE(_tailsafe, m) {
  using namespace tailsafe::experiments;  // NOLINT(build/namespaces): the bindings' names
  namespace core = tailsafe::core;
  m.doc() = "tailsafe's C++ core (use the tailsafe package, not this module)";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const UsageError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const RunDiverged& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    }
  });
  py::class_<PyEnv>(m, "Env")
      .def(py::init<const std::string&, const Options&>())
      .def_property_readonly("spec", &PyEnv::spec)
      .def("seed", &PyEnv::seed)
      .def("reset", &PyEnv::reset)
      .def("step", &PyEnv::step)
      .def_property_readonly("episode_step", &PyEnv::episode_step);
  py::class_<PyVectorEnv>(m, "VectorEnv")
      .def(py::init<const std::string&, int, int, bool, const Options&>())
      .def_property_readonly("spec", &PyVectorEnv::spec)
      .def_property_readonly("num_envs", &PyVectorEnv::num_envs)
      .def("seed", &PyVectorEnv::seed)
      .def("reset", [](py::object self) { return self.cast<PyVectorEnv&>().reset(self); })
      .def("step", [](py::object self, const py::handle& a) {
        return self.cast<PyVectorEnv&>().step(a, self);
      });
  py::class_<PyPolicy>(m, "Policy")
      .def(py::init<const std::string&>())
      .def_property_readonly("env_name", &PyPolicy::env_name)
      .def_property_readonly("algo", &PyPolicy::algo)
      .def_property_readonly("env_options", &PyPolicy::env_options)
      .def_property_readonly("spec", &PyPolicy::spec)
      .def("seed", &PyPolicy::seed)
      .def("act", &PyPolicy::act, py::arg("obs"), py::arg("deterministic") = true)
      .def("cost_quantiles", &PyPolicy::cost_quantiles);
  m.def("train", &Train);
  m.def("risk_of_samples", &RiskOfSamples);
  m.def("risk_of_atoms", &RiskOfAtoms);
  m.def("cost_tail_stats", &CostTail);
  m.def("envs", [] {
    std::vector<std::pair<std::string, std::string>> out;
    for (const EnvEntry& e : EnvRegistry()) out.emplace_back(e.name, e.summary);
    return out;
  });
  m.def("algos", [] {
    std::vector<std::pair<std::string, std::string>> out;
    for (const AlgoEntry& a : AlgoRegistry()) out.emplace_back(a.name, a.summary);
    return out;
  });
  m.def("split_seed",
        [](std::uint64_t seed, std::uint64_t index) { return core::Rng(seed).Split(index).key(); });
}
