# risk/: quantile distributions, risk measures and quantile critics (issue 4). Until it has
# sources, the dependency forwards core so that the dependency graph is already in place.
risk_dep = declare_dependency(dependencies: [core_dep])
