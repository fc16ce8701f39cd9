// Pareto tools for multi-objective results (report section 1.14.2): dominance, non-dominated
// filtering and the exact hypervolume indicator (Zitzler & Thiele 1998). Convention, written
// once: every objective is maximised (write a cost as its negative), and the hypervolume of a
// set S with reference point r is the Lebesgue measure of the union over p in S of the boxes
// [r, p]; a point that is not strictly better than r in every objective adds nothing.
// Algorithms: one objective, max(p) - r; two, a sweep over the points sorted by the first
// objective (O(n log n)); three, slicing along the third objective with the two-objective sweep
// in each slab (O(n^2 log n); Fonseca, Paquete & Lopez-Ibanez 2006 give the O(n log n) variant,
// not needed at front sizes of tens); four and more, WFG (While, Bradstreet & Barone 2012,
// IEEE TEC 16(1), eq. 2-4: exclusive volumes of each point against the limited set of the
// points after it).
#ifndef TAILSAFE_ALGOS_PARETO_H_
#define TAILSAFE_ALGOS_PARETO_H_

#include <cstddef>
#include <vector>

#include "core/status.h"

namespace tailsafe::algos {

using ObjectivePoint = std::vector<double>;

// a >= b in every objective and a > b in at least one (same dimension).
bool Dominates(const ObjectivePoint& a, const ObjectivePoint& b);

// The indices (in input order) of the points no other point dominates; of equal points only
// the first is kept.
std::vector<std::size_t> NonDominatedIndices(const std::vector<ObjectivePoint>& points);

// The exact hypervolume of points against reference; an error names the first point whose
// dimension differs from the reference's or that holds a non-finite value. Empty set: 0.
core::Result<double> Hypervolume(const std::vector<ObjectivePoint>& points,
                                 const ObjectivePoint& reference);

// The same by WFG whatever the dimension (the general algorithm; tests compare it with the
// sweeps). Same contract as Hypervolume.
core::Result<double> HypervolumeWfg(const std::vector<ObjectivePoint>& points,
                                    const ObjectivePoint& reference);

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_PARETO_H_
