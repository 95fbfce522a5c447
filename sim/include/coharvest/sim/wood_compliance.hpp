#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "coharvest/sim/tree_generator.hpp"

namespace coharvest::sim {

/// Which chain each piece of wood belongs to: the generator grows the trunk and every branch as
/// a chain of capsules, each starting where the one before it ends, the trunk first. Chains are
/// numbered in the order they were grown; a generated tree's first chain (its trunk) is 0, the
/// branches 1, 2, ...; a tree of explicit apples only has no trunk and starts at 1.
[[nodiscard]] std::vector<int> woodChains(const Tree& tree, bool generated);

/// How far a branch gives under a push, from beam theory: each branch is a cantilever held where
/// it grows out of its parent, of the capsules' tapering round sections. A point load F at arc
/// length x_P from the held end bends it by
///     delta = F * integral_0^{x_P} (x_P - x)^2 / (E I(x)) dx,   I = pi d^4 / 64
/// (Euler-Bernoulli; Gere & Goodno, Mechanics of Materials, the unit-load method), integrated
/// exactly per capsule. A branch held on another branch adds, in series, how far its parent
/// gives where it is held (the parent's turn there is left out, so this errs stiff); the
/// trunk is rigid.
///
/// Why the simulator needs it: ODE's contacts were equally hard on an 8 mm fruiting twig and on
/// the trunk (about 10^6 N/m), so an arm that brushed a twig the wood map had not seen stopped
/// dead against it; on orchard_row seed 14 half the run went to moves "blocked" by 8-9 mm twigs.
/// A real twig of that size springs aside under a few newtons.
class WoodCompliance {
 public:
  /// `elastic_modulus_pa`: E of green wood along the grain. Green temperate hardwoods measure
  /// about 6-12 GPa (USDA Forest Products Laboratory, Wood Handbook, FPL-GTR-282, ch. 5).
  WoodCompliance(const Tree& tree, bool generated, double elastic_modulus_pa);

  /// m/N at `point` (on or near piece `wood`): 0 for the trunk; the held end of a branch is the
  /// start of its chain, or, for a one-piece twig whose far end lies on other wood (an explicit
  /// apple's twig, grown from the stem up), that far end.
  [[nodiscard]] double complianceAt(std::size_t wood, const Eigen::Vector3d& point) const;

 private:
  struct Piece {
    int chain = 0;
    bool rigid = false;
    bool reversed = false;     ///< the chain is held at its last piece's far end
    double start_s = 0.0;      ///< arc length of this piece's held end from the chain's held end
  };
  struct Holder {
    std::ptrdiff_t piece = -1;  ///< the piece of an earlier-grown branch the chain is held on; -1: none
    Eigen::Vector3d at = Eigen::Vector3d::Zero();
  };
  const Tree& tree_;
  double modulus_;
  std::vector<Piece> pieces_;
  std::vector<std::vector<std::size_t>> chains_;  ///< wood indices per chain, held end first
  std::vector<Holder> holders_;                   ///< per chain
};

}  // namespace coharvest::sim
