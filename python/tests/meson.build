# The binding's C++ reference: a task stepped by the library directly, printed bit for bit.
env_trace = executable('env_trace', 'env_trace.cpp', dependencies: [runner_dep])
test('python', py_inst, args: [files('test_tailsafe.py')], suite: 'integration', timeout: 300,
  env: ['PYTHONPATH=' + meson.current_build_dir() / '..',
        'TAILSAFE_ENV_TRACE=' + env_trace.full_path(),
        'TAILSAFE_BIN=' + tailsafe_exe.full_path()],
  depends: [tailsafe_py, tailsafe_py_init, env_trace, tailsafe_exe])
