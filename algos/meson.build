algos_lib = static_library('tailsafe_algos',
  'ppo_update.cpp',
  include_directories: top_inc,
  dependencies: [core_dep, risk_dep])
algos_dep = declare_dependency(link_with: algos_lib, include_directories: top_inc,
  dependencies: [core_dep, risk_dep])
