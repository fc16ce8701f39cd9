# Verification of trained networks (report eq. 33-36): bounds on MLP outputs over input boxes.
verify_lib = static_library('tailsafe_verify',
  'bounds.cpp',
  include_directories: top_inc,
  dependencies: [core_dep])
verify_dep = declare_dependency(link_with: verify_lib, include_directories: top_inc,
  dependencies: [core_dep])
