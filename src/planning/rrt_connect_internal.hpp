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

}  // namespace coharvest::planning::internal
