# Safety layers and shields. Ceres and NLopt stay private to the .cpp files (PIMPL in
# projection.h), so users of shields_dep see Eigen/Core and
# envs (the Env a shield reads) only.
shields_lib = static_library('tailsafe_shields',
  'cbf.cpp',
  'learned_safety_layer.cpp',
  'lyapunov.cpp',
  'monitor.cpp',
  'projection.cpp',
  'projection_ceres.cpp',
  'projection_exact.cpp',
  'projection_nlopt.cpp',
  'safety_layer.cpp',
  'shield.cpp',
  include_directories: top_inc,
  dependencies: [core_dep, envs_dep, nlopt_dep, nnls_dep])
shields_dep = declare_dependency(link_with: shields_lib, include_directories: top_inc,
  dependencies: [core_dep, envs_dep, nlopt_dep.partial_dependency(links: true), nnls_dep])
