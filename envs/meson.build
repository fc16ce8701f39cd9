envs_lib = static_library('tailsafe_envs',
  'cartpole.cpp',
  'chain_cmdp.cpp',
  'env.cpp',
  'ode_runtime.cpp',
  'pendulum.cpp',
  'point_circle.cpp',
  'risky_bandit.cpp',
  'safe_navigation.cpp',
  'vector_env.cpp',
  include_directories: top_inc,
  dependencies: [core_dep, ode_dep, thread_dep])
envs_dep = declare_dependency(link_with: envs_lib, include_directories: top_inc,
  dependencies: [core_dep, thread_dep])
