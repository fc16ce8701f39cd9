#include "algos/pareto.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace tailsafe::algos {
namespace {

using Points = std::vector<ObjectivePoint>;

core::Status Validate(const Points& points, const ObjectivePoint& reference) {
  if (reference.empty()) return core::InvalidArgument("hypervolume: the reference point is empty");
  for (double r : reference)
    if (!std::isfinite(r))
      return core::InvalidArgument("hypervolume: the reference point holds a non-finite value");
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (points[i].size() != reference.size())
      return core::InvalidArgument(
          "hypervolume: point " + std::to_string(i) + " has " + std::to_string(points[i].size()) +
          " objectives, the reference " + std::to_string(reference.size()));
    for (double v : points[i])
      if (!std::isfinite(v))
        return core::InvalidArgument("hypervolume: point " + std::to_string(i) +
                                     " holds a non-finite value");
  }
  return core::Status::Ok();
}

// The points strictly better than the reference in every objective (the others add nothing).
Points Inside(const Points& points, const ObjectivePoint& r) {
  Points out;
  for (const ObjectivePoint& p : points) {
    bool inside = true;
    for (std::size_t i = 0; i < r.size(); ++i) inside = inside && p[i] > r[i];
    if (inside) out.push_back(p);
  }
  return out;
}

// Two objectives: sorted by the first objective descending, each point whose second objective
// exceeds every earlier one adds the strip [r0, p0] x [y_prev, p1].
double Sweep2(Points pts, double r0, double r1) {
  std::sort(pts.begin(), pts.end(),
            [](const ObjectivePoint& a, const ObjectivePoint& b) { return a[0] > b[0]; });
  double volume = 0, y = r1;
  for (const ObjectivePoint& p : pts)
    if (p[1] > y) {
      volume += (p[0] - r0) * (p[1] - y);
      y = p[1];
    }
  return volume;
}

// Three objectives: slabs between consecutive values of the third objective (descending); a
// slab's cross-section is the two-objective volume of the points at or above it.
double Slice3(Points pts, const ObjectivePoint& r) {
  std::sort(pts.begin(), pts.end(),
            [](const ObjectivePoint& a, const ObjectivePoint& b) { return a[2] > b[2]; });
  double volume = 0;
  Points slab;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    slab.push_back(pts[i]);
    const double below = i + 1 < pts.size() ? pts[i + 1][2] : r[2];
    if (below < pts[i][2]) volume += Sweep2(slab, r[0], r[1]) * (pts[i][2] - below);
  }
  return volume;
}

double BoxVolume(const ObjectivePoint& p, const ObjectivePoint& r) {
  double v = 1;
  for (std::size_t i = 0; i < r.size(); ++i) v *= p[i] - r[i];
  return v;
}

Points NonDominated(const Points& pts) {
  Points out;
  for (std::size_t i : NonDominatedIndices(pts)) out.push_back(pts[i]);
  return out;
}

// WFG (While et al. 2012, eq. 2-4): hv(S) = sum_k [ |box(p_k)| - hv(nds(limit(S, k))) ], with
// limit(S, k) = { min(p_k, p_j) componentwise : j > k } the parts of the later points that
// the box of p_k already covers. pts are non-dominated and inside the reference.
double Wfg(Points pts, const ObjectivePoint& r) {
  const std::size_t d = r.size();
  // Sorted by the last objective descending, so the limited sets shrink fast.
  std::sort(pts.begin(), pts.end(),
            [d](const ObjectivePoint& a, const ObjectivePoint& b) { return a[d - 1] > b[d - 1]; });
  double volume = 0;
  Points limited;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    limited.clear();
    for (std::size_t j = k + 1; j < pts.size(); ++j) {
      ObjectivePoint q(d);
      for (std::size_t i = 0; i < d; ++i) q[i] = std::min(pts[k][i], pts[j][i]);
      limited.push_back(std::move(q));
    }
    volume += BoxVolume(pts[k], r) - Wfg(NonDominated(Inside(limited, r)), r);
  }
  return volume;
}

}  // namespace

bool Dominates(const ObjectivePoint& a, const ObjectivePoint& b) {
  bool strictly = false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i] < b[i]) return false;
    strictly = strictly || a[i] > b[i];
  }
  return strictly;
}

std::vector<std::size_t> NonDominatedIndices(const std::vector<ObjectivePoint>& points) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < points.size(); ++i) {
    bool keep = true;
    for (std::size_t j = 0; j < points.size() && keep; ++j)
      keep = !(Dominates(points[j], points[i]) || (j < i && points[j] == points[i]));
    if (keep) out.push_back(i);
  }
  return out;
}

core::Result<double> Hypervolume(const std::vector<ObjectivePoint>& points,
                                 const ObjectivePoint& reference) {
  if (core::Status s = Validate(points, reference); !s.ok()) return s;
  const Points pts = NonDominated(Inside(points, reference));
  if (pts.empty()) return 0.0;
  switch (reference.size()) {
    case 1:
      return pts[0][0] - reference[0];  // one objective: a single non-dominated point
    case 2:
      return Sweep2(pts, reference[0], reference[1]);
    case 3:
      return Slice3(pts, reference);
    default:
      return Wfg(pts, reference);
  }
}

core::Result<double> HypervolumeWfg(const std::vector<ObjectivePoint>& points,
                                    const ObjectivePoint& reference) {
  if (core::Status s = Validate(points, reference); !s.ok()) return s;
  return Wfg(NonDominated(Inside(points, reference)), reference);
}

}  // namespace tailsafe::algos
