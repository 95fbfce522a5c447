#pragma once

// Private to the planning layer: the two pieces In-Image RRT-Connect and the joint-space
// planner share around OMPL's RRTConnect.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include <ompl/base/PlannerTerminationCondition.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>

namespace coharvest::planning::internal {

struct BudgetedSolve {
  bool solved = false;           ///< an exact solution is in the problem definition
  std::uint32_t iterations = 0;  ///< termination checks used, at most the budget
  bool cancelled = false;        ///< `cancelled()` said stop before the budget ran out
};

/// Runs RRT-Connect on `problem` for at most `max_iterations` termination checks: a count, not
/// a clock, so that an answer does not depend on how loaded the machine is. `cancelled`, when
/// set, is asked every few iterations: a STOP must not wait for a search that may take seconds.
inline BudgetedSolve solveRrtConnect(const ompl::base::SpaceInformationPtr& si,
                                     const ompl::base::ProblemDefinitionPtr& problem, double range,
                                     std::uint32_t max_iterations,
                                     const std::function<bool()>& cancelled = {}) {
  auto planner = std::make_shared<ompl::geometric::RRTConnect>(si);
  planner->setRange(range);
  planner->setProblemDefinition(problem);
  planner->setup();
  std::uint32_t iterations = 0;
  bool was_cancelled = false;
  const ompl::base::PlannerTerminationCondition stop([&] {
    if (cancelled && iterations % 32 == 0 && cancelled()) was_cancelled = true;
    return was_cancelled || ++iterations > max_iterations;
  });
  const ompl::base::PlannerStatus status = planner->solve(stop);
  const bool solved = status == ompl::base::PlannerStatus::EXACT_SOLUTION;
  return {solved, std::min(iterations, max_iterations), was_cancelled && !solved};
}

/// Greedy shortcutting, deterministic (OMPL's own simplifier draws random numbers): from each
/// kept point jump to the farthest later one that `free(a, b)` accepts as a straight move.
template <typename Point, typename FreeMotion>
std::vector<Point> shortcutGreedily(const std::vector<Point>& points, FreeMotion free) {
  std::vector<Point> kept;
  if (points.empty()) {
    return kept;
  }
  kept.push_back(points.front());
  std::size_t at = 0;
  while (at + 1 < points.size()) {
    std::size_t next = points.size() - 1;
    while (next > at + 1 && !free(points[at], points[next])) {
      --next;
    }
    kept.push_back(points[next]);
    at = next;
  }
  return kept;
}

/// Partial shortcuts (Geraerts and Overmars, "Creating high-quality paths for motion planning",
/// IJRR 26(8), 2007), deterministic: a point a quarter, half or three quarters along segment i
/// (or its start) joined straight to a point along a later segment j (or its end), where
/// `cost` says the path gets cheaper and `free(a, b)` accepts the join; the longest spans first,
/// again after each join, until no join helps or `max_checks` joins were asked about. Vertex to
/// vertex joins are shortcutGreedily's, done before. `cost(a, b)`: the price of the straight
/// move a -> b on its own, so that every vertex, where a move stops, is paid for.
template <typename Point, typename FreeMotion, typename SegmentCost>
std::vector<Point> shortcutPartially(std::vector<Point> path, FreeMotion free, SegmentCost cost, int max_checks) {
  constexpr double kFractions[] = {0.0, 0.25, 0.5, 0.75};
  int checks = 0;
  bool joined = true;
  while (joined && checks < max_checks) {
    joined = false;
    const std::size_t segments = path.size() < 2 ? 0 : path.size() - 1;
    for (std::size_t span = segments > 0 ? segments - 1 : 0; span >= 1 && !joined && checks < max_checks; --span) {
      for (std::size_t i = 0; i + span < segments && !joined && checks < max_checks; ++i) {
        const std::size_t j = i + span;
        double before = 0.0;
        for (std::size_t k = i; k <= j; ++k) before += cost(path[k], path[k + 1]);
        for (const double fa : kFractions) {
          for (const double fb : kFractions) {
            if (fa == 0.0 && fb == 0.0) continue;  // vertex to vertex
            const Point a = path[i] + fa * (path[i + 1] - path[i]);
            const Point b = path[j + 1] - fb * (path[j + 1] - path[j]);
            const double after = cost(path[i], a) + cost(a, b) + cost(b, path[j + 1]);
            if (!(after < before - 1e-6)) continue;
            if (++checks > max_checks) return path;
            if (!free(a, b)) continue;
            std::vector<Point> next(path.begin(), path.begin() + static_cast<std::ptrdiff_t>(i) + 1);
            if (fa > 0.0) next.push_back(a);
            if (fb > 0.0) next.push_back(b);
            next.insert(next.end(), path.begin() + static_cast<std::ptrdiff_t>(j) + 1, path.end());
            path = std::move(next);
            joined = true;
            break;
          }
          if (joined) break;
        }
      }
      if (span == 1) break;  // size_t: no wrap below 1
    }
  }
  return path;
}

}  // namespace coharvest::planning::internal
