#include "coharvest/coordination/harvest_journal.hpp"

#include <fstream>
#include <functional>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "coharvest/core/errors.hpp"
#include "coharvest/planning/apple_graph_io.hpp"

namespace coharvest::coordination {
namespace {

using planning::kNoNode;
using planning::NodeId;
using ::testing::HasSubstr;

planning::WorkspacePredicate workspace() {
  return planning::SphericalShellWorkspace::ur5(Eigen::Vector3d::Zero()).predicate();
}

std::string describe(const HarvestJournal& journal) {
  std::ostringstream out;
  out << planning::serializeAppleGraph(journal.graph());
  const HarvestProgress& progress = journal.progress();
  out << "picked";
  for (const NodeId id : progress.picked) {
    out << " " << id;
  }
  out << "\nabandoned";
  for (const auto& [id, reason] : progress.abandoned) {
    out << " " << id << ":" << reason;
  }
  out << "\nunconnected";
  for (const auto& [id, reason] : progress.unconnected) {
    out << " " << id << ":" << reason;
  }
  out << "\nconnected_by_path";
  for (const NodeId id : progress.connected_by_path) {
    out << " " << id;
  }
  out << "\ncommand " << progress.last_command_id << "\n";
  for (const auto& [role, state] : progress.fsm_state) {
    out << "fsm " << toString(role) << " " << state << "\n";
  }
  return out.str();
}

planning::AppleObservation observation(planning::ObservingArm arm, double x, double y, double z, double diameter,
                                       double time_s) {
  planning::AppleObservation o;
  o.arm = arm;
  o.location_world = Eigen::Vector3d(x, y, z);
  o.diameter_m = diameter;
  o.time_s = time_s;
  return o;
}

// A scripted harvest of the seed paper's two-apple case: apple A seen by the Grasp arm, apple
// B only by the Search arm, connected by a proposed path, both picked.
std::vector<std::function<void(HarvestJournal&)>> scriptedRun() {
  using planning::ObservingArm;
  return {
      [](HarvestJournal& j) { j.fsmState(ArmRole::kGrasp, "scanning", 0.0); },
      [](HarvestJournal& j) {
        (void)j.graspArmMoved({0.0, 0.40, 0.50}, 1.0);
      },
      [](HarvestJournal& j) { (void)j.observe(observation(ObservingArm::kGraspArm, 0.10, 0.60, 0.60, 0.075, 1.5)); },
      [](HarvestJournal& j) {
        // B's depth was unreliable: placed by the pinhole model from the Search arm's camera.
        planning::AppleObservation b = observation(ObservingArm::kSearchArm, -0.20, 0.60, 0.50, 0.080, 1.7);
        b.by_pinhole = true;
        b.camera_world = {-0.6, 0.2, 0.7};
        (void)j.observe(b);
      },
      [](HarvestJournal& j) { (void)j.commandIssued(ArmRole::kGrasp, "approach_and_grasp", 1, 2.0); },
      [](HarvestJournal& j) {
        (void)j.graspArmMoved({0.05, 0.50, 0.55}, 2.5);
      },
      [](HarvestJournal& j) { (void)j.observe(observation(ObservingArm::kGraspArm, 0.101, 0.602, 0.598, 0.076, 2.6)); },
      [](HarvestJournal& j) { j.verifiedEmpty(1, kNoNode, 3.0); },
      [](HarvestJournal& j) { j.applePicked(1, 4.0); },
      // B's first path request failed; a later one connects it (and so forgets the failure).
      [](HarvestJournal& j) { j.blueUnconnected(2, "no path in image", 4.2); },
      [](HarvestJournal& j) {
        const planning::ProposalResult result =
            j.connectProposedPath(3, 2, {{-0.10, 0.50, 0.50}, {-0.18, 0.52, 0.50}}, 4.5);
        ASSERT_EQ(result.status, planning::ProposalStatus::kConnected) << result.reason;
      },
      [](HarvestJournal& j) { j.fsmState(ArmRole::kSearch, "planning", 4.6); },
      [](HarvestJournal& j) { (void)j.commandIssued(ArmRole::kSearch, "connect blue", 2, 4.7); },
      [](HarvestJournal& j) { j.appleAbandoned(2, "approach failed 3 times\nstem in the way", 9.0); },
  };
}

class HarvestJournalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ =
        std::filesystem::temp_directory_path() /
        ("coharvest_harvest_journal_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    std::filesystem::remove(path_);
  }
  void TearDown() override {
    std::filesystem::remove(path_);
    std::filesystem::remove(path_.string() + ".cut");
  }
  std::filesystem::path path_;
};

TEST_F(HarvestJournalTest, RestartRebuildsExactlyTheSameState) {
  std::string before;
  {
    HarvestJournal journal(path_, workspace(), {}, /*durable=*/false);
    for (const auto& step : scriptedRun()) {
      step(journal);
    }
    before = describe(journal);
    EXPECT_EQ(journal.progress().picked.count(1), 1U);
    EXPECT_EQ(journal.graph().node(2).colour, planning::NodeColour::kBlue);
  }
  const HarvestJournal reopened(path_, workspace(), {}, false);
  EXPECT_EQ(describe(reopened), before);
  EXPECT_TRUE(reopened.graph().node(2).placed_by_pinhole);
  EXPECT_EQ(reopened.graph().node(2).pinhole_camera, Eigen::Vector3d(-0.6, 0.2, 0.7));
  EXPECT_EQ(reopened.recovery().records_replayed, 14U);
  EXPECT_TRUE(reopened.recovery().tail_problem.empty());
  EXPECT_EQ(reopened.progress().last_command_id, 2U);
  EXPECT_EQ(reopened.progress().abandoned.at(2), "approach failed 3 times stem in the way");
  EXPECT_EQ(reopened.progress().fsm_state.at(ArmRole::kSearch), "planning");
  // B (node 2) was connected by the Search arm's path; the restart must still know it.
  EXPECT_EQ(reopened.progress().connected_by_path, std::set<NodeId>{2});
  EXPECT_TRUE(reopened.progress().unconnected.empty()) << "the path connected B after its failed request";
}

TEST_F(HarvestJournalTest, ABlueNodeWithoutAPathIsRememberedApartFromTheAbandonedApples) {
  {
    HarvestJournal journal(path_, workspace(), {}, false);
    (void)journal.graspArmMoved({0.0, 0.40, 0.50}, 1.0);
    (void)journal.observe(observation(planning::ObservingArm::kSearchArm, -0.20, 0.60, 0.50, 0.080, 1.7));
    journal.blueUnconnected(1, "no viewpoint\nsees both", 2.0);
  }
  const HarvestJournal reopened(path_, workspace(), {}, false);
  EXPECT_EQ(reopened.progress().unconnected.at(1), "no viewpoint sees both");
  EXPECT_TRUE(reopened.progress().abandoned.empty());
  EXPECT_DOUBLE_EQ(reopened.progress().last_time_s, 2.0);
}

TEST_F(HarvestJournalTest, RecoversAConsistentStateWhereverTheCrashCut) {
  // Record the file size and the full state after every step of the run.
  std::vector<std::uintmax_t> sizes;
  std::vector<std::string> states;
  {
    HarvestJournal journal(path_, workspace(), {}, false);
    sizes.push_back(std::filesystem::file_size(path_));
    states.push_back(describe(journal));
    for (const auto& step : scriptedRun()) {
      step(journal);
      sizes.push_back(std::filesystem::file_size(path_));
      states.push_back(describe(journal));
    }
  }
  std::ifstream stream(path_, std::ios::binary);
  std::ostringstream bytes_stream;
  bytes_stream << stream.rdbuf();
  const std::string bytes = bytes_stream.str();
  ASSERT_EQ(bytes.size(), sizes.back());

  const std::filesystem::path cut = path_.string() + ".cut";
  // Every byte boundary: at record boundaries and inside records alike.
  for (std::size_t length = 0; length <= bytes.size(); ++length) {
    std::ofstream(cut, std::ios::binary | std::ios::trunc) << bytes.substr(0, length);
    std::size_t complete = 0;
    while (complete + 1 < sizes.size() && sizes[complete + 1] <= length) {
      ++complete;
    }
    const std::string expected = length < sizes.front() ? states.front() : states[complete];
    {
      HarvestJournal recovered(cut, workspace(), {}, false);
      ASSERT_EQ(describe(recovered), expected) << "journal cut at byte " << length;
      const bool at_boundary = length == sizes[complete];
      EXPECT_EQ(recovered.recovery().tail_problem.empty(), at_boundary || length == 0) << "cut at byte " << length;
      // Work goes on after the recovery: the next record follows the last good one.
      recovered.fsmState(ArmRole::kGrasp, "resumed", 100.0);
    }
    const HarvestJournal reopened(cut, workspace(), {}, false);
    ASSERT_EQ(reopened.progress().fsm_state.at(ArmRole::kGrasp), "resumed") << "cut at byte " << length;
    ASSERT_TRUE(reopened.recovery().tail_problem.empty()) << "cut at byte " << length;
  }
}

TEST_F(HarvestJournalTest, NoOpChangesAreNotRecorded) {
  HarvestJournal journal(path_, workspace(), {}, false);
  (void)journal.graspArmMoved({0.0, 0.40, 0.50}, 1.0);
  const std::uintmax_t size = std::filesystem::file_size(path_);
  // Far outside the Grasp arm's reach: ignored by the graph, so nothing to replay.
  const planning::ObservationResult result =
      journal.observe(observation(planning::ObservingArm::kSearchArm, 3.0, 0.0, 0.5, 0.07, 2.0));
  EXPECT_EQ(result.outcome, planning::ObservationOutcome::kOutsideWorkspace);
  EXPECT_EQ(std::filesystem::file_size(path_), size);
}

TEST_F(HarvestJournalTest, ARecordThatCannotBeReplayedNamesFileAndRecord) {
  {
    JournalWriter writer(path_, false);
    writer.append("move 0 0.4 0.5 1");
    writer.append("empty 7 - 2");  // node 7 does not exist
  }
  try {
    const HarvestJournal journal(path_, workspace(), {}, false);
    FAIL() << "an unreplayable record must stop the coordinator";
  } catch (const core::InputError& error) {
    EXPECT_THAT(error.what(), HasSubstr(path_.string()));
    EXPECT_THAT(error.what(), HasSubstr("record 2"));
    EXPECT_THAT(error.what(), HasSubstr("empty 7"));
  }
}

TEST_F(HarvestJournalTest, UnknownRecordKindIsRefused) {
  {
    JournalWriter writer(path_, false);
    writer.append("teleport 1 2 3");
  }
  EXPECT_THROW(HarvestJournal(path_, workspace(), {}, false), core::InputError);
}

TEST_F(HarvestJournalTest, PickedNeedsAnAppleNode) {
  HarvestJournal journal(path_, workspace(), {}, false);
  (void)journal.graspArmMoved({0.0, 0.40, 0.50}, 1.0);
  EXPECT_THROW(journal.applePicked(0, 2.0), std::invalid_argument);
  EXPECT_TRUE(journal.progress().picked.empty());
}

TEST_F(HarvestJournalTest, CommandIdsAreNeverReused) {
  {
    HarvestJournal journal(path_, workspace(), {}, false);
    EXPECT_EQ(journal.commandIssued(ArmRole::kGrasp, "scan", kNoNode, 0.0), 1U);
    EXPECT_EQ(journal.commandIssued(ArmRole::kSearch, "scan", kNoNode, 0.0), 2U);
  }
  HarvestJournal journal(path_, workspace(), {}, false);
  EXPECT_EQ(journal.commandIssued(ArmRole::kGrasp, "scan", kNoNode, 1.0), 3U);
}

}  // namespace
}  // namespace coharvest::coordination
