core_lib = static_library('tailsafe_core',
  'check.cpp',
  'checkpoint.cpp',
  'gemm.cpp',
  'logger.cpp',
  'lp.cpp',
  'mlp.cpp',
  'normalizer.cpp',
  'optim.cpp',
  'policy.cpp',
  'rng.cpp',
  'rollout.cpp',
  'status.cpp',
  'worker_pool.cpp',
  include_directories: top_inc,
  dependencies: [eigen_dep, thread_dep, json_dep])
core_dep = declare_dependency(link_with: core_lib, include_directories: top_inc,
  dependencies: [eigen_dep, thread_dep])

# Lawson & Hanson's NNLS with Ceres subproblems (shields' projection, algos' dual subproblems):
# its own library, so that only its users link Ceres.
nnls_lib = static_library('tailsafe_nnls',
  'nnls.cpp',
  include_directories: top_inc,
  dependencies: [core_dep, ceres_dep])
nnls_dep = declare_dependency(link_with: nnls_lib, include_directories: top_inc,
  dependencies: [core_dep, ceres_dep.partial_dependency(links: true)])
