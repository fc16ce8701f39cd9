# envs/: the Env seam, ODE runtime and tasks (issue 3). Until it has sources, the dependency
# forwards core and ODE so that the dependency graph is already in place.
envs_dep = declare_dependency(dependencies: [core_dep, ode_dep])
