#include "coharvest/sim/wood_compliance.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace coharvest::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

double distanceToPiece(const Eigen::Vector3d& p, const BranchSegment& w) {
  const Eigen::Vector3d ab = w.b - w.a;
  const double t = std::clamp((p - w.a).dot(ab) / std::max(1e-12, ab.squaredNorm()), 0.0, 1.0);
  return (p - (w.a + t * ab)).norm();
}

}  // namespace

std::vector<int> woodChains(const Tree& tree, bool generated) {
  std::vector<int> chain_of(tree.wood.size());
  int chain = generated ? -1 : 0;
  for (std::size_t i = 0; i < tree.wood.size(); ++i) {
    if (i == 0 || tree.wood[i].a != tree.wood[i - 1].b) ++chain;
    chain_of[i] = chain;
  }
  return chain_of;
}

WoodCompliance::WoodCompliance(const Tree& tree, bool generated, double elastic_modulus_pa)
    : tree_(tree), modulus_(elastic_modulus_pa) {
  if (!(elastic_modulus_pa > 0.0) || !std::isfinite(elastic_modulus_pa)) {
    throw std::invalid_argument("WoodCompliance: the elastic modulus is " + std::to_string(elastic_modulus_pa) +
                                " Pa; it must be positive and finite (green wood: about 6e9-12e9 Pa)");
  }
  const std::vector<int> chain_of = woodChains(tree, generated);
  pieces_.resize(tree.wood.size());
  for (std::size_t i = 0; i < tree.wood.size(); ++i) {
    const auto c = static_cast<std::size_t>(chain_of[i]);
    if (chains_.size() <= c) chains_.resize(c + 1);
    chains_[c].push_back(i);
    pieces_[i].chain = chain_of[i];
    pieces_[i].rigid = generated && chain_of[i] == 0;
  }
  for (std::vector<std::size_t>& members : chains_) {
    if (members.empty()) continue;
    // A one-piece chain whose far end rests on other wood and whose near end does not grew
    // from its tip (an explicit apple's twig runs from the stem up to the branch it hangs on).
    if (members.size() == 1) {
      const BranchSegment& w = tree.wood[members.front()];
      auto onOtherWood = [&](const Eigen::Vector3d& p) {
        for (std::size_t j = 0; j < tree.wood.size(); ++j) {
          if (j != members.front() && distanceToPiece(p, tree.wood[j]) <= tree.wood[j].radius_m + 1e-3) return true;
        }
        return false;
      };
      if (onOtherWood(w.b) && !onOtherWood(w.a)) pieces_[members.front()].reversed = true;
    }
    double s = 0.0;
    for (const std::size_t i : members) {
      pieces_[i].start_s = s;
      s += (tree.wood[i].b - tree.wood[i].a).norm();
    }
  }
  // Where each branch is held: on the nearest piece grown before it that its held end touches.
  holders_.resize(chains_.size());
  for (std::size_t c = 0; c < chains_.size(); ++c) {
    if (chains_[c].empty() || pieces_[chains_[c].front()].rigid) continue;
    const std::size_t first = chains_[c].front();
    const BranchSegment& w = tree.wood[first];
    const Eigen::Vector3d held = pieces_[first].reversed ? w.b : w.a;
    double nearest = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < first; ++j) {
      const double d = distanceToPiece(held, tree.wood[j]);
      if (d <= tree.wood[j].radius_m + 2e-3 && d < nearest) {
        nearest = d;
        holders_[c] = Holder{static_cast<std::ptrdiff_t>(j), held};
      }
    }
  }
}

double WoodCompliance::complianceAt(std::size_t wood, const Eigen::Vector3d& point) const {
  if (wood >= pieces_.size()) {
    throw std::out_of_range("WoodCompliance: wood piece " + std::to_string(wood) + " of " +
                            std::to_string(pieces_.size()));
  }
  const Piece& piece = pieces_[wood];
  if (piece.rigid) return 0.0;
  const BranchSegment& w = tree_.wood[wood];
  const Eigen::Vector3d held = piece.reversed ? w.b : w.a;
  const Eigen::Vector3d free = piece.reversed ? w.a : w.b;
  const double length = (free - held).norm();
  const double along = length > 0.0 ? std::clamp((point - held).dot(free - held) / length, 0.0, length) : 0.0;
  const double x_p = piece.start_s + along;
  double compliance = 0.0;
  for (const std::size_t j : chains_[static_cast<std::size_t>(piece.chain)]) {
    const Piece& other = pieces_[j];
    if (other.start_s >= x_p) break;
    const BranchSegment& seg = tree_.wood[j];
    const double end_s = std::min(other.start_s + (seg.b - seg.a).norm(), x_p);
    const double d = 2.0 * seg.radius_m;
    const double inertia = kPi * d * d * d * d / 64.0;
    // integral over [start_s, end_s] of (x_p - x)^2 dx
    const double near = x_p - other.start_s;
    const double far = x_p - end_s;
    compliance += (near * near * near - far * far * far) / (3.0 * modulus_ * inertia);
  }
  // Held pieces are grown before the branch they hold: the recursion ends at the trunk.
  const Holder& holder = holders_[static_cast<std::size_t>(piece.chain)];
  if (holder.piece >= 0) compliance += complianceAt(static_cast<std::size_t>(holder.piece), holder.at);
  return compliance;
}

}  // namespace coharvest::sim
