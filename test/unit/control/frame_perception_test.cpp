#include "coharvest/control/frame_perception.hpp"

#include <condition_variable>
#include <mutex>

#include <gtest/gtest.h>

#include "coharvest/core/resource_paths.hpp"
#include "fake_arm_driver.hpp"

namespace coharvest::control {
namespace {

using testing::FakeArmDriver;
using namespace std::chrono_literals;

/// Blocks inside perceive() until the test lets it go, so the test decides exactly which frames
/// arrive while inference is busy.
class FakeGatedPerception : public FramePerception {
 public:
  PerceivedFrame perceive(const CameraFrame& frame) override {
    std::unique_lock<std::mutex> lock(mutex_);
    seen_.push_back(frame.sequence);
    entered_.notify_all();
    released_.wait(lock, [this] { return open_; });
    PerceivedFrame out;
    out.stamp_s = frame.stamp_s;
    out.sequence = frame.sequence;
    return out;
  }
  bool waitUntilBusy(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return entered_.wait_for(lock, timeout, [this] { return !seen_.empty(); });
  }
  void open() {
    std::lock_guard<std::mutex> lock(mutex_);
    open_ = true;
    released_.notify_all();
  }
  std::vector<std::uint64_t> seen() {
    std::lock_guard<std::mutex> lock(mutex_);
    return seen_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable entered_;
  std::condition_variable released_;
  bool open_ = false;
  std::vector<std::uint64_t> seen_;
};

TEST(InferenceWorkerTest, RunsOnTheNewestFrameOnlyAndCountsTheStaleOnes) {
  FakeArmDriver driver(core::JointVector6::Zero());
  FakeGatedPerception perception;
  std::atomic<int> results{0};
  InferenceWorker worker(driver, perception, [&](const PerceivedFrame&) { ++results; });
  driver.waitFor(0.001);  // frame 1
  worker.start();
  ASSERT_TRUE(perception.waitUntilBusy(10s));
  for (int i = 0; i < 9; ++i) driver.waitFor(1.0 / 30.0);  // frames 2..10 arrive while it works on 1
  perception.open();
  const std::atomic<bool> cancel{false};
  const std::optional<PerceivedFrame> last = worker.perceivedAfter(driver.newestFrame()->stamp_s, 1.0, cancel);
  ASSERT_TRUE(last.has_value());
  EXPECT_EQ(last->sequence, 10U);
  worker.stop();
  EXPECT_EQ(perception.seen(), (std::vector<std::uint64_t>{1, 10}));
  EXPECT_EQ(worker.processedFrames(), 2U);
  EXPECT_EQ(worker.droppedFrames(), 8U);
  EXPECT_EQ(results.load(), 2);
}

TEST(CameraPoseModelTest, CameraAndTcpFollowTheBasePose) {
  const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  Eigen::Isometry3d world_T_base = Eigen::Isometry3d::Identity();
  world_T_base.translation() = Eigen::Vector3d(-0.6, -0.36, 1.0);
  const CameraPoseModel poses(model, world_T_base);
  core::JointVector6 q;
  q << -1.556834, -1.982694, 1.813397, 0.169297, -3.127630, -1.570796;
  // `coharvest fk --frame tcp` of this q gives (0.130138, 0.214949, 0.450053) in base.
  EXPECT_LT((poses.worldTTcp(q).translation() - Eigen::Vector3d(-0.469862, -0.145051, 1.450053)).norm(), 1e-5);
  // The camera looks along the cup axis.
  EXPECT_GT(poses.worldTCamera(q).linear().col(2).dot(poses.worldTTcp(q).linear().col(2)), 0.999);
}

}  // namespace
}  // namespace coharvest::control
