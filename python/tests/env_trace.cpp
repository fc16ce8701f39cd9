// env_trace NAME SEED STEPS [NUM_ENVS] [KEY=VALUE ...]: steps the task through the C++ library
// with uniform random actions (core::Rng(SEED).Split("trace_actions")) and prints every action,
// observation, reward, cost and flag as the bits of its float32 (hex), one line each, for
// test_tailsafe.py to replay through the binding and compare bit for bit. NUM_ENVS > 0: a
// VectorEnv of that many copies (seeded with SEED) instead of one env (seeded with SEED and
// reset after each episode).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "core/rng.h"
#include "envs/vector_env.h"
#include "experiments/runner/config.h"
#include "experiments/runner/registry.h"
#include "experiments/runner/run.h"

namespace {

using namespace tailsafe;  // NOLINT(build/namespaces): a test program

void Print(const char* tag, const float* x, long n) {
  std::printf("%s", tag);
  for (long i = 0; i < n; ++i) {
    std::uint32_t bits;
    std::memcpy(&bits, &x[i], sizeof bits);
    std::printf(" %08x", bits);
  }
  std::printf("\n");
}

int Trace(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: env_trace NAME SEED STEPS [NUM_ENVS] [KEY=VALUE ...]\n");
    return 2;
  }
  const std::string name = argv[1];
  const std::uint64_t seed = std::strtoull(argv[2], nullptr, 10);
  const int steps = std::atoi(argv[3]);
  const int num_envs = argc > 4 ? std::atoi(argv[4]) : 0;
  experiments::Config config;
  for (int i = 5; i < argc; ++i) config.Set(std::string("env.") + argv[i]);
  core::Rng actions = core::Rng(seed).Split("trace_actions");
  if (num_envs == 0) {
    auto env = experiments::MakeEnv(name, config);
    config.CheckAllUsed();
    const envs::EnvSpec& spec = env->spec();
    core::Vector<float> obs(spec.obs_dim), a(spec.act_dim);
    envs::StepOutput out;
    out.Resize(spec);
    env->Seed(seed);
    env->Reset(obs);
    Print("o", obs.data(), obs.size());
    for (int t = 0; t < steps; ++t) {
      experiments::UniformAction(spec, actions, a);
      Print("a", a.data(), a.size());
      if (!env->Step(a, out).ok()) return 1;
      Print("o", out.obs.data(), out.obs.size());
      Print("r", &out.reward, 1);
      Print("c", out.costs.data(), out.costs.size());
      std::printf("f %d %d\n", out.terminated ? 1 : 0, out.truncated ? 1 : 0);
      if (out.terminated || out.truncated) {
        env->Reset(obs);
        Print("o", obs.data(), obs.size());
      }
    }
    return 0;
  }
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < num_envs; ++i) list.push_back(experiments::MakeEnv(name, config));
  config.CheckAllUsed();
  envs::VectorEnv vec(std::move(list), 1);
  const envs::EnvSpec& spec = vec.spec();
  core::Matrix<float> obs(spec.obs_dim, num_envs), a(spec.act_dim, num_envs);
  core::Vector<float> ai(spec.act_dim);
  envs::VectorStepOutput out;
  out.Resize(spec, num_envs);
  vec.Seed(seed);
  vec.Reset(obs);
  Print("o", obs.data(), obs.size());
  for (int t = 0; t < steps; ++t) {
    for (int i = 0; i < num_envs; ++i) {
      experiments::UniformAction(spec, actions, ai);
      a.col(i) = ai;
    }
    Print("a", a.data(), a.size());
    if (!vec.Step(a, out).ok()) return 1;
    Print("o", out.obs.data(), out.obs.size());
    Print("r", out.rewards.data(), out.rewards.size());
    Print("c", out.costs.data(), out.costs.size());
    Print("x", out.final_obs.data(), out.final_obs.size());
    std::printf("f");
    for (int i = 0; i < num_envs; ++i) std::printf(" %d%d", out.terminated[i], out.truncated[i]);
    std::printf("\n");
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Trace(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "env_trace: %s\n", e.what());
    return 2;
  }
}
