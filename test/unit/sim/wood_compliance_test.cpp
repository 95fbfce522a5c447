#include "coharvest/sim/wood_compliance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace coharvest::sim {
namespace {

constexpr double kE = 8e9;
constexpr double kPi = 3.14159265358979323846;

double secondMoment(double radius) { return kPi * std::pow(2.0 * radius, 4) / 64.0; }

/// A generated tree's shape: a trunk (two pieces) and one branch from it.
Tree trunkAndBranch(std::vector<BranchSegment> branch) {
  Tree tree;
  tree.wood.push_back({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1), 0.05});
  tree.wood.push_back({Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 2), 0.04});
  for (const BranchSegment& piece : branch) tree.wood.push_back(piece);
  return tree;
}

TEST(WoodChains, ATrunkAndTwoBranchesAreThreeChainsTheTrunkFirst) {
  Tree tree = trunkAndBranch({{Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.3, 0, 1), 0.01},
                              {Eigen::Vector3d(0.3, 0, 1), Eigen::Vector3d(0.6, 0, 1), 0.006}});
  tree.wood.push_back({Eigen::Vector3d(0, 0, 1.5), Eigen::Vector3d(0, 0.3, 1.5), 0.01});
  EXPECT_EQ(woodChains(tree, true), (std::vector<int>{0, 0, 1, 1, 2}));
  EXPECT_EQ(woodChains(tree, false), (std::vector<int>{1, 1, 2, 2, 3}));
}

TEST(WoodCompliance, AUniformBranchGivesAsACantileverAndTheTrunkNotAtAll) {
  const Tree tree = trunkAndBranch({{Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.5, 0, 1), 0.01}});
  const WoodCompliance compliance(tree, true, kE);
  // delta / F = L^3 / (3 E I) at the tip and half-way.
  EXPECT_NEAR(compliance.complianceAt(2, Eigen::Vector3d(0.5, 0, 1)), std::pow(0.5, 3) / (3 * kE * secondMoment(0.01)),
              1e-12);
  EXPECT_NEAR(compliance.complianceAt(2, Eigen::Vector3d(0.25, 0.01, 1)),
              std::pow(0.25, 3) / (3 * kE * secondMoment(0.01)), 1e-12);
  EXPECT_EQ(compliance.complianceAt(2, Eigen::Vector3d(0, 0, 1)), 0.0);
  EXPECT_EQ(compliance.complianceAt(0, Eigen::Vector3d(0.05, 0, 0.5)), 0.0);
  EXPECT_EQ(compliance.complianceAt(1, Eigen::Vector3d(0.04, 0, 1.9)), 0.0);
}

TEST(WoodCompliance, APushOnTheTwigBendsTheWholeBranchBehindIt) {
  // Thick first half, thin second half: the tip gives more than a branch all of the thick wood
  // and less than one all of the thin, and exactly the unit-load integral.
  const Tree tapered = trunkAndBranch({{Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.3, 0, 1), 0.012},
                                       {Eigen::Vector3d(0.3, 0, 1), Eigen::Vector3d(0.6, 0, 1), 0.004}});
  const WoodCompliance compliance(tapered, true, kE);
  const double tip = compliance.complianceAt(3, Eigen::Vector3d(0.6, 0, 1));
  const double thick = std::pow(0.6, 3) / (3 * kE * secondMoment(0.012));
  const double thin = std::pow(0.6, 3) / (3 * kE * secondMoment(0.004));
  EXPECT_GT(tip, thick);
  EXPECT_LT(tip, thin);
  const double expected = (std::pow(0.6, 3) - std::pow(0.3, 3)) / (3 * kE * secondMoment(0.012)) +
                          std::pow(0.3, 3) / (3 * kE * secondMoment(0.004));
  EXPECT_NEAR(tip, expected, 1e-9 * expected);
  // On the thick piece only the wood between the held end and the push bends.
  EXPECT_NEAR(compliance.complianceAt(2, Eigen::Vector3d(0.2, 0, 1)), std::pow(0.2, 3) / (3 * kE * secondMoment(0.012)),
              1e-12);
  // An 8 mm twig at the end of a 0.6 m branch gives a centimetre under a few newtons.
  EXPECT_GT(1.0 / tip, 100.0);
  EXPECT_LT(1.0 / tip, 5000.0);
}

TEST(WoodCompliance, ATwigOnABranchGivesAsTheBranchDoesWhereItIsHeldAndMore) {
  const Tree tree = trunkAndBranch({{Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.5, 0, 1), 0.01},
                                    {Eigen::Vector3d(0.4, 0, 1), Eigen::Vector3d(0.4, 0.2, 1), 0.004}});
  const WoodCompliance compliance(tree, true, kE);
  const double branch_at_twig = std::pow(0.4, 3) / (3 * kE * secondMoment(0.01));
  EXPECT_NEAR(compliance.complianceAt(3, Eigen::Vector3d(0.4, 0.2, 1)),
              branch_at_twig + std::pow(0.2, 3) / (3 * kE * secondMoment(0.004)), 1e-12);
  EXPECT_NEAR(compliance.complianceAt(3, Eigen::Vector3d(0.4, 0, 1)), branch_at_twig, 1e-12);
}

TEST(WoodCompliance, AnExplicitApplesTwigIsHeldWhereItMeetsTheBranch) {
  // No trunk (explicit apples only): a branch, and a twig grown from an apple's stem (a) up to it (b).
  Tree tree;
  tree.wood.push_back({Eigen::Vector3d(0, 0, 1.2), Eigen::Vector3d(0.5, 0, 1.2), 0.01});
  tree.wood.push_back({Eigen::Vector3d(0.3, 0, 1.05), Eigen::Vector3d(0.3, 0, 1.19), 0.005});
  const WoodCompliance compliance(tree, false, kE);
  // Without a trunk the first branch is a branch, held at its start; the twig is held on it
  // 0.3 m out, and gives as that point of the branch does plus its own bending.
  const double branch_there = std::pow(0.3, 3) / (3 * kE * secondMoment(0.01));
  EXPECT_NEAR(compliance.complianceAt(0, Eigen::Vector3d(0.3, 0, 1.2)), branch_there, 1e-12);
  EXPECT_NEAR(compliance.complianceAt(1, Eigen::Vector3d(0.3, 0, 1.19)), branch_there, 1e-12);
  EXPECT_NEAR(compliance.complianceAt(1, Eigen::Vector3d(0.3, 0, 1.05)),
              branch_there + std::pow(0.14, 3) / (3 * kE * secondMoment(0.005)), 1e-12);
}

TEST(WoodCompliance, RefusesAModulusThatIsNoModulusAndAPieceThatIsNotThere) {
  const Tree tree = trunkAndBranch({});
  EXPECT_THROW(WoodCompliance(tree, true, 0.0), std::invalid_argument);
  EXPECT_THROW(WoodCompliance(tree, true, std::nan("")), std::invalid_argument);
  const WoodCompliance compliance(tree, true, kE);
  EXPECT_THROW((void)compliance.complianceAt(7, Eigen::Vector3d::Zero()), std::out_of_range);
}

}  // namespace
}  // namespace coharvest::sim
