# Verification (report eq. 33-36): bounds on MLP outputs over input boxes, sound enclosures of
# the tasks' analytic models over a control step.
verify_lib = static_library('tailsafe_verify',
  'bounds.cpp',
  'closed_loop.cpp',
  'reach.cpp',
  include_directories: top_inc,
  dependencies: [core_dep, envs_dep])
verify_dep = declare_dependency(link_with: verify_lib, include_directories: top_inc,
  dependencies: [core_dep, envs_dep])
