# One executable per module and suite (gtest headers are expensive to compile).
core_unit_tests = executable('core_unit_tests',
  'core/checkpoint_test.cpp',
  'core/gemm_test.cpp',
  'core/logger_test.cpp',
  'core/lp_test.cpp',
  'core/mlp_test.cpp',
  'core/normalizer_test.cpp',
  'core/optim_test.cpp',
  'core/policy_test.cpp',
  'core/rng_test.cpp',
  'core/rollout_test.cpp',
  'core/state_test.cpp',
  'core/status_test.cpp',
  dependencies: [core_dep, json_dep, gtest_dep])
test('core', core_unit_tests, suite: 'unit', protocol: 'gtest', timeout: 120)

algos_unit_tests = executable('algos_unit_tests',
  'algos/adaptive_threshold_test.cpp',
  'algos/attacks_test.cpp',
  'algos/augmented_lagrangian_test.cpp',
  'algos/cpo_test.cpp',
  'algos/evaluate_test.cpp',
  'algos/irl_test.cpp',
  'algos/distributional_test.cpp',
  'algos/dual_qp_test.cpp',
  'algos/dual_update_test.cpp',
  'algos/lagrange_test.cpp',
  'algos/multi_objective_test.cpp',
  'algos/on_policy_test.cpp',
  'algos/optimistic_lagrangian_test.cpp',
  'algos/pareto_test.cpp',
  'algos/pid_lagrangian_test.cpp',
  'algos/ppo_update_test.cpp',
  'algos/sac_test.cpp',
  'algos/smoothness_test.cpp',
  dependencies: [algos_dep, nlopt_dep, gtest_dep])
test('algos', algos_unit_tests, suite: 'unit', protocol: 'gtest', timeout: 300)

# The Debian packages the later modules stand on link and work (Ceres shared library, NLopt's
# C++ API, ODE in double precision, Boost headers).
deps_unit_tests = executable('deps_unit_tests',
  'deps_test.cpp',
  dependencies: [eigen_dep, ceres_dep, nlopt_dep, ode_dep, boost_dep, gtest_dep])
# Its own suite too: it checks Debian's libraries, so the sanitizer setup leaves it out.
test('deps', deps_unit_tests, suite: ['unit', 'deps'], protocol: 'gtest', timeout: 60)

envs_unit_tests = executable('envs_unit_tests',
  'envs/cartpole_test.cpp',
  'envs/chain_cmdp_test.cpp',
  'envs/drone_landing_test.cpp',
  'envs/env_test.cpp',
  'envs/half_cheetah_test.cpp',
  'envs/multi_objective_test.cpp',
  'envs/pendulum_test.cpp',
  'envs/point_circle_test.cpp',
  'envs/point_goal_test.cpp',
  'envs/risky_bandit_test.cpp',
  'envs/safe_navigation_test.cpp',
  'envs/vector_env_test.cpp',
  dependencies: [envs_dep, eigen_dep, gtest_dep])
test('envs', envs_unit_tests, suite: 'unit', protocol: 'gtest', timeout: 120)

risk_unit_tests = executable('risk_unit_tests',
  'risk/quantile_test.cpp',
  'risk/risk_measure_test.cpp',
  dependencies: [risk_dep, envs_dep, boost_dep, gtest_dep])
test('risk', risk_unit_tests, suite: 'unit', protocol: 'gtest', timeout: 300)

shields_unit_tests = executable('shields_unit_tests',
  'shields/cbf_test.cpp',
  'shields/learned_safety_layer_test.cpp',
  'shields/lyapunov_test.cpp',
  'shields/projection_test.cpp',
  'shields/safety_layer_test.cpp',
  'shields/task_agnostic_test.cpp',
  dependencies: [shields_dep, envs_dep, gtest_dep])
test('shields', shields_unit_tests, suite: 'unit', protocol: 'gtest', timeout: 120)

verify_unit_tests = executable('verify_unit_tests',
  'verify/bounds_test.cpp',
  'verify/closed_loop_test.cpp',
  'verify/loop_models_test.cpp',
  'verify/reach_test.cpp',
  dependencies: [verify_dep, envs_dep, shields_dep, gtest_dep])
test('verify', verify_unit_tests, suite: 'unit', protocol: 'gtest', timeout: 120)

experiments_unit_tests = executable('experiments_unit_tests',
  'experiments/config_test.cpp',
  'experiments/irl_test.cpp',
  'experiments/pareto_test.cpp',
  'experiments/stats_test.cpp',
  dependencies: [runner_dep, gtest_dep])
test('experiments', experiments_unit_tests, suite: 'unit', protocol: 'gtest', timeout: 120)
