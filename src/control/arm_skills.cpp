#include "coharvest/control/arm_skills.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <limits>
#include <span>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "coharvest/control/in_image_picture.hpp"
#include "coharvest/planning/apple_graph.hpp"
#include "coharvest/planning/depth_image.hpp"
#include "coharvest/planning/in_image_rrt_connect.hpp"

namespace coharvest::control {
namespace {

constexpr double kPi = 3.14159265358979323846;
/// Wait step of the skills' polling loops, in the driver's clock: 50 Hz is well above what a
/// rest or arrival check needs and cheap on a 2-core machine.
constexpr double kPollS = 0.02;
/// The shoulder axis is DH d1 = 0.089159 m above the Base frame (shared/data/ur5/params.md).
constexpr double kUr5ShoulderHeightM = 0.089159;
/// How far off, as a share of the range, a range from the pinhole model (nominal diameter over
/// box size) may be: camera_faults, every apple's depth holed, placed apples 4-8 cm too deep from
/// ~0.27 m at the pre-grasp pose (boxes clipped by leaves, and apples unlike the nominal one).
constexpr double kPinholeRangeShare = 0.35;
/// A pinhole re-look from the pre-grasp pose that places the apple deeper than the aim by more
/// than this share of its range (or the floor) keeps the aim. The same apple's diameter error
/// scales both looks' ranges alike, so what moves it deeper is mostly a box cut by the gripper's
/// own tube (in view from there) or leaves; an aim too near only makes the feel for the skin
/// longer (it starts up to 10 cm before the located surface), one too deep pushes the apple
/// away or meets it off centre.
constexpr double kPinholeDeeperShare = 0.1;
constexpr double kPinholeDeeperFloorM = 0.02;
/// Two TCP positions this close are one place (a green node the coordinator sends back is the
/// TCP position the arm published, up to message rounding).
constexpr double kSamePlaceM = 0.01;
/// Two apple centres this close are one apple (the graph's association radius, 5 cm since session 11).
constexpr double kSameAppleM = 0.05;
/// A held apple whose size no grasp measured (a restart found it in the cup): a large one, 85 mm
/// (typical apples measure 65-90 mm, US Apple Association size grades).
constexpr double kUnknownAppleRadiusM = 0.0425;
/// Two configurations at one place this close in every joint are one look.
constexpr double kSameLookRad = 0.05;
/// In a connect frame, pixels on the lone blue apple's disc up to this far in front of its
/// nominal front surface are its own skin (a larger apple than nominal, a leaf lying on it) ...
constexpr double kTargetSkinBandM = 0.02;
/// ... and count this far behind that surface: the gripper square at the goal then clears it,
/// a path state deeper than the goal does not.
constexpr double kTargetSkinGiveM = 0.01;
/// The roll about the view axis is free for a look: the turns of the wrist tried, as it is first.
constexpr std::array<double, 4> kToolRolls{0.0, kPi / 2.0, -kPi / 2.0, kPi};

/// `pose` turned by `roll` about its own z (the tool axis): the same look, the wrist turned.
Eigen::Isometry3d turnedAboutToolAxis(const Eigen::Isometry3d& pose, double roll) {
  Eigen::Isometry3d turned = pose;
  turned.linear() = pose.linear() * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return turned;
}

/// Waits until the gripper reports `holding` (a seal, or a release), polling the driver: true when
/// it did within `timeout_s`, false when not, nullopt when an abort came first.
std::optional<bool> waitForGripper(ArmDriver& driver, const std::atomic<bool>& abort, bool holding, double timeout_s) {
  const double deadline = driver.now() + timeout_s;
  while (true) {
    if (abort.load()) return std::nullopt;
    const auto g = driver.gripper();
    if (g && g->holding == holding) return true;
    if (driver.now() >= deadline) return false;
    driver.waitFor(kPollS);
  }
}

std::string fmt(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s.precision(3);
  s << std::fixed << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return s.str();
}

planning::CollisionCheckConfig collisionConfig(const ArmConfig& config) {
  planning::CollisionCheckConfig c;
  c.link_padding_m = config.motion.link_padding_m;
  c.max_step_displacement_m = config.motion.link_padding_m;
  return c;
}

/// The joint speeds the arm's trajectories are timed with: the URDF's limits times velocity_scale.
core::JointVector6 velocityLimits(const core::RobotModel& model, const ArmConfig& config) {
  core::JointVector6 limits;
  for (int j = 0; j < 6; ++j) limits[j] = model.joints()[static_cast<std::size_t>(j)].limits.velocity * config.motion.velocity_scale;
  return limits;
}

planning::JointSpacePlannerConfig plannerConfig(const ArmConfig& config) {
  planning::JointSpacePlannerConfig c;
  c.collision = collisionConfig(config);
  c.tip_frame = "tcp";
  c.ik_base_frame = "base";
  c.acceleration_limit = config.motion.acceleration_rad_s2;
  c.velocity_scale = config.motion.velocity_scale;
  c.max_iterations = config.motion.planner_iterations;
  return c;
}

Eigen::Isometry3d worldTRoot(const core::RobotModel& model, const Eigen::Isometry3d& world_T_base) {
  // The scene places the controller's Base frame; the checker wants the URDF's root link.
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.dof());
  return world_T_base * model.pose(zero, 0, model.linkIndex("base"));
}

}  // namespace

core::JointVector6 sameTurnsAs(const core::JointVector6& posture, const core::JointVector6& from,
                               const core::RobotModel& model) {
  constexpr double kTurn = 2.0 * kPi;
  core::JointVector6 out = posture;
  for (int j = 1; j < 6; ++j) {
    const core::JointLimits& limits = model.joints()[static_cast<std::size_t>(j)].limits;
    const double nearest = posture[j] + kTurn * std::round((from[j] - posture[j]) / kTurn);
    double best = posture[j];
    for (const double candidate : {nearest, nearest - kTurn, nearest + kTurn}) {
      if (candidate >= limits.lower && candidate <= limits.upper &&
          std::abs(candidate - from[j]) < std::abs(best - from[j])) {
        best = candidate;
      }
    }
    out[j] = best;
  }
  return out;
}

Eigen::Isometry3d turnedWithThePan(const Eigen::Isometry3d& world_T_tcp, const Eigen::Vector3d& drop_world,
                                   const Eigen::Isometry3d& world_T_base) {
  const Eigen::Vector3d from = world_T_base.inverse() * world_T_tcp.translation();
  const Eigen::Vector3d to = world_T_base.inverse() * drop_world;
  const double turn = std::atan2(to.y(), to.x()) - std::atan2(from.y(), from.x());
  const Eigen::Matrix3d about_base_z =
      world_T_base.linear() * Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()).toRotationMatrix() * world_T_base.linear().transpose();
  Eigen::Isometry3d out = world_T_tcp;
  out.linear() = about_base_z * world_T_tcp.linear();
  out.translation() = drop_world;
  return out;
}

std::vector<core::JointVector6> foldPostures(const core::JointVector6& fold_q, const core::JointVector6& from,
                                             const core::RobotModel& model, const std::vector<double>& leans) {
  core::JointVector6 configured = fold_q;
  configured[0] = from[0];
  const core::JointVector6 short_way = sameTurnsAs(configured, from, model);
  std::vector<core::JointVector6> postures{short_way};
  const auto add = [&](const core::JointVector6& q) {
    for (const core::JointVector6& p : postures) {
      if ((p - q).cwiseAbs().maxCoeff() < 1e-6) return;
    }
    postures.push_back(q);
  };
  // Wrist 1 (joint 3), wrist 2 (joint 4), then both, turned the long way round where the limits
  // allow: going the short way the wrist may fold through the forearm.
  for (const std::vector<int>& long_way : {std::vector<int>{3}, std::vector<int>{4}, std::vector<int>{3, 4}}) {
    core::JointVector6 q = short_way;
    bool within = true;
    for (const int j : long_way) {
      const core::JointLimits& limits = model.joints()[static_cast<std::size_t>(j)].limits;
      q[j] += from[j] > short_way[j] ? 2.0 * kPi : -2.0 * kPi;
      within = within && q[j] >= limits.lower && q[j] <= limits.upper;
    }
    if (within) add(q);
  }
  add(configured);
  // Each of those with the upper arm leaned, the forearm and the tool kept as they were (the
  // elbow takes the lean back): a branch over the pedestal met the fold's elbow wherever the arm
  // folded after a high pick (orchard_row seed 14, five of eleven PLACEs: upper_arm_link in
  // mapped wood 0.17 m from the shoulder's axis, 0.45-0.52 m above it), and the stretched turn
  // that followed knocked fruit off. Leaned 30 deg the elbow stands 0.22 m from there and the
  // folded TCP as much further out; the turn stays folded.
  const std::vector<core::JointVector6> upright(postures);
  for (const double lean : leans) {
    for (core::JointVector6 q : upright) {
      q[1] += lean;
      q[2] -= lean;
      if (model.withinLimits(q)) add(q);
    }
  }
  return postures;
}

namespace {

/// What is known without looking: the ground and the config's fixed boxes (the bin).
planning::WorldObstacles fixedObstacles(const ArmConfig& config) {
  planning::WorldObstacles obstacles;
  obstacles.ground_plane = true;
  obstacles.ground_height_m = 0.0;
  for (const ArmConfig::FixedBox& b : config.fixed_boxes) {
    planning::ObstacleBox box;
    box.world_T_box.translation() = b.centre;
    box.size = b.size;
    box.name = b.name;
    obstacles.boxes.push_back(box);
  }
  return obstacles;
}

/// The D435 (and the simulator's model of it) leaves scattered pixels without depth at edges and
/// in IR shadows; In-Image RRT-Connect treats any unknown pixel under the gripper as blocked, so a
/// few holes veto every start. A hole takes the nearest (smallest) depth measured within
/// `radius_px`: the surface in front can only come nearer, so no space becomes freer than its
/// neighbours say. Wide areas without returns (sky) stay unknown.
cv::Mat fillDepthHoles(const cv::Mat& depth_mm, int radius_px) {
  cv::Mat holes = depth_mm == 0;
  cv::Mat far = depth_mm.clone();
  far.setTo(std::numeric_limits<std::uint16_t>::max(), holes);
  cv::Mat nearest;
  cv::erode(far, nearest, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * radius_px + 1, 2 * radius_px + 1)));
  cv::Mat filled = depth_mm.clone();
  nearest.copyTo(filled, holes);
  filled.setTo(0, filled == std::numeric_limits<std::uint16_t>::max());
  return filled;
}

/// The TCP path length of visiting `order` from `from`.
double pathLength(const std::vector<ScanView>& views, const std::vector<std::size_t>& order, const Eigen::Vector3d& from) {
  double length = 0.0;
  Eigen::Vector3d at = from;
  for (const std::size_t i : order) {
    length += (views[i].world_T_tcp.translation() - at).norm();
    at = views[i].world_T_tcp.translation();
  }
  return length;
}

/// Boustrophedon over a grid of `counts` (x, y, z; index (ix * ny + iy) * nz + iz): `axes` names
/// the outer, middle and inner axis, `flipped` the axes swept from their high end first. Every
/// line reverses the one before it, so consecutive views are always grid neighbours.
std::vector<std::size_t> serpentine(const std::array<int, 3>& counts, const std::array<int, 3>& axes,
                                    const std::array<bool, 3>& flipped) {
  std::vector<std::size_t> order;
  const int outer = counts[static_cast<std::size_t>(axes[0])];
  const int middle = counts[static_cast<std::size_t>(axes[1])];
  const int inner = counts[static_cast<std::size_t>(axes[2])];
  int line = 0;
  for (int a = 0; a < outer; ++a) {
    for (int bb = 0; bb < middle; ++bb) {
      const int b = a % 2 == 0 ? bb : middle - 1 - bb;
      for (int cc = 0; cc < inner; ++cc) {
        const int c = line % 2 == 0 ? cc : inner - 1 - cc;
        std::array<int, 3> index{};
        index[static_cast<std::size_t>(axes[0])] = a;
        index[static_cast<std::size_t>(axes[1])] = b;
        index[static_cast<std::size_t>(axes[2])] = c;
        for (std::size_t k = 0; k < 3; ++k) {
          if (flipped[k]) index[k] = counts[k] - 1 - index[k];
        }
        order.push_back(static_cast<std::size_t>((index[0] * counts[1] + index[1]) * counts[2] + index[2]));
      }
      ++line;
    }
  }
  return order;
}

}  // namespace

Eigen::Isometry3d scanCameraPose(const Eigen::Vector3d& target, const ScanViewSettings& views) {
  const Eigen::Vector3d z = -views.look_from.normalized();
  // Optical frame: y is image down. World -z off the optical axis keeps the image upright.
  Eigen::Vector3d y = -(Eigen::Vector3d::UnitZ() - z * z.z());
  y.normalize();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear().col(0) = y.cross(z);
  pose.linear().col(1) = y;
  pose.linear().col(2) = z;
  pose.translation() = target + views.look_from.normalized() * views.standoff_m;
  return pose;
}

std::vector<ScanView> orderScanViews(const ScanViewSettings& views, const Eigen::Isometry3d& tcp_T_camera,
                                     const Eigen::Vector3d& tcp_now) {
  std::vector<ScanView> all;
  const Eigen::Isometry3d camera_T_tcp = tcp_T_camera.inverse(Eigen::Isometry);
  for (const Eigen::Vector3d& target : views.targets) {
    ScanView v;
    v.target = target;
    v.world_T_camera = scanCameraPose(target, views);
    v.world_T_tcp = v.world_T_camera * camera_T_tcp;
    all.push_back(v);
  }
  std::vector<std::size_t> best;
  const bool grid = views.grid_counts.size() == 3 &&
                    static_cast<std::size_t>(views.grid_counts[0]) * static_cast<std::size_t>(views.grid_counts[1]) *
                            static_cast<std::size_t>(views.grid_counts[2]) == all.size();
  if (grid) {
    const std::array<int, 3> counts{views.grid_counts[0], views.grid_counts[1], views.grid_counts[2]};
    double best_start = std::numeric_limits<double>::infinity();
    double best_length = std::numeric_limits<double>::infinity();
    std::array<int, 3> axes{0, 1, 2};
    do {
      for (int corner = 0; corner < 8; ++corner) {
        const std::array<bool, 3> flipped{(corner & 1) != 0, (corner & 2) != 0, (corner & 4) != 0};
        std::vector<std::size_t> order = serpentine(counts, axes, flipped);
        const double start = (all[order.front()].world_T_tcp.translation() - tcp_now).norm();
        const double length = pathLength(all, order, tcp_now);
        // The nearest corner first (1 mm decides nothing), then the shortest sweep from it.
        if (start < best_start - 1e-3 || (start < best_start + 1e-3 && length < best_length - 1e-9)) {
          best_start = std::min(best_start, start);
          best_length = length;
          best = std::move(order);
        }
      }
    } while (std::next_permutation(axes.begin(), axes.end()));
  } else {
    std::vector<bool> used(all.size(), false);
    Eigen::Vector3d at = tcp_now;
    for (std::size_t k = 0; k < all.size(); ++k) {
      std::size_t next = all.size();
      for (std::size_t i = 0; i < all.size(); ++i) {
        if (!used[i] && (next == all.size() || (all[i].world_T_tcp.translation() - at).norm() <
                                                   (all[next].world_T_tcp.translation() - at).norm())) {
          next = i;
        }
      }
      used[next] = true;
      best.push_back(next);
      at = all[next].world_T_tcp.translation();
    }
  }
  std::vector<ScanView> ordered;
  ordered.reserve(best.size());
  for (const std::size_t i : best) ordered.push_back(all[i]);
  return ordered;
}

const char* toString(SkillKind kind) {
  switch (kind) {
    case SkillKind::kScan: return "SCAN";
    case SkillKind::kMoveAlong: return "MOVE_ALONG_WAYPOINTS";
    case SkillKind::kApproachAndGrasp: return "APPROACH_AND_GRASP";
    case SkillKind::kVerifyEmpty: return "VERIFY_EMPTY";
    case SkillKind::kPlace: return "PLACE";
    case SkillKind::kRetreat: return "RETREAT";
    case SkillKind::kStop: return "STOP";
  }
  return "?";
}

const char* toString(SkillResult result) {
  switch (result) {
    case SkillResult::kSucceeded: return "SUCCEEDED";
    case SkillResult::kFailed: return "FAILED";
    case SkillResult::kAborted: return "ABORTED";
  }
  return "?";
}

ArmSkills::ArmSkills(ArmDriver& driver, PerceptionSource& perception, const core::RobotModel& model,
                     const ArmConfig& config, const core::CameraIntrinsics& intrinsics, ObservationSink sink)
    : driver_(driver),
      perception_(perception),
      model_(model),
      config_(config),
      intrinsics_(intrinsics),
      sink_(std::move(sink)),
      poses_(model, config.world_T_base),
      tcp_T_camera_(poses_.worldTTcp(core::JointVector6::Zero()).inverse(Eigen::Isometry) *
                    poses_.worldTCamera(core::JointVector6::Zero())),
      world_T_root_(worldTRoot(model, config.world_T_base)),
      checker_(model, world_T_root_, fixedObstacles(config), collisionConfig(config)),
      planner_(model, plannerConfig(config)) {
  if (config.other_world_T_base) other_world_T_root_ = worldTRoot(model, *config.other_world_T_base);
  // A STOP or a newer command must not wait for an RRT-Connect search to run out of iterations.
  planner_.setCancellation([this] { return abort_.load(); });
  if (config.wood_map.enabled) {
    WoodMapConfig wood;
    wood.voxel_size_m = config.wood_map.voxel_m;
    wood.max_depth_m = config.wood_map.max_range_m;
    wood.min_depth_m = std::min(wood.min_depth_m, wood.max_depth_m);
    wood.target_clearance_m = config.wood_map.target_clearance_m;
    wood.twig_max_width_m = config.wood_map.twig_max_width_m;
    wood.twig_clearance_m = config.wood_map.twig_clearance_m;
    wood_map_.emplace(wood);
  }
}

void ArmSkills::updateOtherArm() {
  const std::optional<OtherArmReading> other = other_world_T_root_ ? driver_.otherArm() : std::nullopt;
  other_trajectory_start_s_ = other ? other->trajectory_start_s : -1.0;
  if (!other) {
    checker_.clearOtherArm();
    return;
  }
  // Its current joints, and at most kOtherArmSamples states of what is left of its trajectory
  // (its end, where it will stand, always among them). The checker's dense sweep of a whole
  // trajectory (a state every 4 mm, hundreds per move) makes every check of an RRT-Connect
  // that many times dearer (on orchard_row seed 11 a PLACE started while the Search arm moved
  // had not ended 40 s of sim time later). The price: between two kept states the other arm
  // is not checked.
  constexpr std::size_t kOtherArmSamples = 8;
  std::vector<Eigen::VectorXd> configurations{other->current};
  const std::size_t n = other->remaining.size();
  for (std::size_t k = 1; k <= std::min(n, kOtherArmSamples); ++k) {
    configurations.emplace_back(other->remaining[(k * n) / std::min(n, kOtherArmSamples) - 1]);
  }
  checker_.setOtherArm(model_, *other_world_T_root_, configurations);
}

std::optional<std::string> ArmSkills::otherArmContactAlong(const std::vector<core::JointVector6>& path,
                                                           bool start_counts) const {
  if (path.size() < 2 || checker_.otherArmConfigurations() == 0) return std::nullopt;
  if (!start_counts && checker_.check(path.front()) == planning::StateValidity::kOtherArmCollision) return std::nullopt;
  for (std::size_t i = 1; i < path.size(); ++i) {
    const planning::MotionCheck c = checker_.checkMotion(path[i - 1], path[i]);
    // Only the other arm: the wood map may have grown since, and the plan was checked against it.
    if (c.valid || c.first_failure != planning::StateValidity::kOtherArmCollision) continue;
    const core::JointVector6 at = path[i - 1] + c.failure_fraction * (path[i] - path[i - 1]);
    std::ostringstream s;
    s.precision(2);
    s << "(" << checker_.explain(at).describe() << ", " << 100.0 * c.failure_fraction << " % along segment " << i << "/"
      << path.size() - 1 << ")";
    return s.str();
  }
  return std::nullopt;
}

std::optional<std::string> ArmSkills::otherArmCrosses(const std::vector<core::JointVector6>& path) {
  if (!other_world_T_root_ || path.size() < 2) return std::nullopt;
  updateOtherArm();
  // A start that touches it already is the planner's and the escapes' to deal with.
  const std::optional<std::string> contact = otherArmContactAlong(path, false);
  if (!contact) return std::nullopt;
  return "not sent: the other arm began a move across this path while it was planned " + *contact;
}

bool ArmSkills::yieldsToOtherArm() const { return config_.role == ArmRole::kSearch && other_world_T_root_.has_value(); }

double ArmSkills::woodCarveMargin() const {
  // A voxel is a cube: its centre may lie this far outside a padded link whose surface it
  // still reaches (half the cube's diagonal), plus the checker's padding and a little more.
  return config_.motion.link_padding_m + 0.5 * std::sqrt(3.0) * config_.wood_map.voxel_m + 0.005;
}

void ArmSkills::recordWood(const PerceivedFrame& frame) {
  if (!wood_map_) return;
  const std::shared_ptr<const CameraFrame> raw = driver_.newestFrame();
  // Perception keeps boxes, not images: take the newest frame, which shows the same view as
  // long as the arm has not moved since the perceived one.
  if (!raw || raw->bgr.empty() || raw->depth_mm.empty() || raw->stamp_s < frame.stamp_s ||
      (raw->joints - frame.joints).cwiseAbs().maxCoeff() > config_.motion.arrival_tolerance_rad) {
    return;
  }
  std::vector<perception::PixelBox> apples;
  apples.reserve(frame.apples.size());
  for (const LocatedApple& apple : frame.apples) apples.push_back(apple.detection.box);
  try {
    (void)wood_map_->insertFrame(raw->bgr, raw->depth_mm, raw->intrinsics, poses_.worldTCamera(raw->joints), apples);
  } catch (const std::invalid_argument&) {
    return;  // a frame the driver delivered malformed carries no wood; the next one may
  }
  // Neither arm is wood: the grey links turn brown-orange in low sun, and a voxel left where
  // the other arm stood would block that place after it moved away.
  wood_map_->carveArm(model_, world_T_root_, raw->joints, woodCarveMargin());
  if (other_world_T_root_) {
    if (const std::optional<OtherArmReading> other = driver_.otherArm()) {
      wood_map_->carveArm(model_, *other_world_T_root_, other->current, woodCarveMargin() + 0.02);
    }
  }
}

// A joint this far from its goal when the move should long be over was stopped by contact; a
// tracking or settling problem leaves errors of the order of arrival_tolerance_rad.
constexpr double kBlockedErrorRad = 0.1;

std::string ArmSkills::markStall(const core::JointVector6& stalled, const core::JointVector6& commanded) {
  if (!wood_map_) return "";
  // Only a stop near the goal, after the trajectory ended, tells which way the links pushed: the
  // joints' error then points from where they stand to where they were going. Held far behind a
  // trajectory that bends (an RRT path), the error points at a place the links were never headed
  // for (orchard_row seed 14 at 6c09f3d: the forearm held 1.4 rad short, 815 voxels marked on
  // its way back out, and the retreat along that way was refused).
  if ((commanded - stalled).cwiseAbs().maxCoeff() > kBlockedErrorRad) return "";
  const double voxel = config_.wood_map.voxel_m;
  StallContact contact;
  try {
    contact = stallContact(model_, world_T_root_, stalled, commanded, config_.motion.arrival_tolerance_rad, voxel, voxel);
  } catch (const std::invalid_argument&) {
    return "";  // a model without six joints has no stall to read
  }
  // One contact is a branch or a twig across a link: a few hundred voxels at most. Far more is
  // a stall the joints do not tell clearly (the whole arm held mid-move), and marking it would
  // wall off the arm's own way out.
  constexpr std::size_t kMostVoxelsPerStop = 1500;
  if (contact.voxels.size() > kMostVoxelsPerStop) {
    return "; not marked as wood: the " + std::to_string(contact.voxels.size()) + " voxel(s) ahead of the links that stopped are more than one contact";
  }
  std::optional<ArmVolume> other;
  if (other_world_T_root_) {
    if (const std::optional<OtherArmReading> o = driver_.otherArm()) other.emplace(model_, *other_world_T_root_, o->current);
  }
  // Kept bounded: a run that stalls often keeps its latest contacts.
  constexpr std::size_t kFeltVoxelsKept = 20000;
  std::size_t added = 0;
  for (const Eigen::Vector3d& v : contact.voxels) {
    // Not the apple approached (the cup stopped on its skin, or the stem it hangs from), which
    // the wood map leaves clear as well; not the other arm, which may be what stopped this one
    // and moves on.
    if (wood_target_ && (v - *wood_target_).norm() <= config_.wood_map.target_clearance_m) continue;
    if (other && other->contains(v, woodCarveMargin() + 0.02)) continue;
    if (std::any_of(felt_.begin(), felt_.end(), [&](const Eigen::Vector3d& f) { return (f - v).squaredNorm() < 1e-10; })) continue;
    if (felt_.size() >= kFeltVoxelsKept) felt_.erase(felt_.begin());
    felt_.push_back(v);
    ++added;
  }
  if (added == 0) return "";
  std::string links;
  for (const std::string& l : contact.links) links += (links.empty() ? "" : ", ") + l;
  return "; " + std::to_string(added) + " voxel(s) just ahead of " + links + " marked as wood";
}

void ArmSkills::carry(const std::optional<planning::CarriedSphere>& carried) {
  carried_ = carried;
  checker_.setCarried(carried);
}

namespace {
// "the core of the apple at (x, y, z)" -> "the apple at (x, y, z)": what a refusal names.
std::string wholeNeighbourName(const std::string& core_name) {
  constexpr std::string_view kCore = "the core of ";
  return core_name.starts_with(kCore) ? core_name.substr(kCore.size()) : core_name;
}
}  // namespace

void ArmSkills::setKnownApples(std::vector<KnownApple> apples) {
  std::erase_if(apples, [](const KnownApple& a) { return !a.centre.allFinite() || !(a.diameter_m > 0.0) || !std::isfinite(a.diameter_m); });
  {
    const std::lock_guard<std::mutex> lock(known_mutex_);
    known_apples_ = std::move(apples);
  }
  ++known_revision_;
}

void ArmSkills::updateWoodObstacles() {
  const std::uint64_t known_revision = known_revision_.load();
  const bool cores_changed = neighbour_applied_revision_ != neighbour_revision_ ||
                             (config_.grasp.known_apple_share > 0.0 &&
                              (known_applied_revision_ != known_revision || known_applied_target_ != known_target_));
  if (!wood_map_ && !cores_changed) return;
  // Where the arm stands is free, whatever a reading said: else the planner refuses to start.
  // So is where the apple it holds is (orchard_row seed 12: a PLACE whose start had the held
  // apple touching mapped wood was refused, and so was every move after it for 200 s).
  if (wood_map_) {
    wood_map_->carveArm(model_, world_T_root_, currentJoints(), woodCarveMargin());
    if (carried_ && carried_->link == "tcp") {
      wood_map_->carveBall(poses_.worldTTcp(currentJoints()) * carried_->centre, carried_->radius + woodCarveMargin());
    }
  }
  // What the links felt is wood too, but not where the arm stands now: the planner must be able
  // to leave the pose the arm stopped in. Those voxels go in once it has moved off them.
  std::vector<bool> felt_in(felt_.size(), false);
  std::size_t felt_count = 0;
  if (wood_map_ && !felt_.empty()) {
    const ArmVolume here(model_, world_T_root_, currentJoints());
    for (std::size_t i = 0; i < felt_.size(); ++i) {
      const bool near_target = wood_target_ && (felt_[i] - *wood_target_).norm() <= config_.wood_map.target_clearance_m;
      felt_in[i] = !near_target && !here.contains(felt_[i], woodCarveMargin());
      felt_count += felt_in[i] ? 1 : 0;
    }
  }
  if (wood_applied_ && !cores_changed && wood_map_->revision() == wood_applied_revision_ &&
      wood_target_ == wood_applied_target_ && twigs_give_ == twigs_applied_ && felt_in == felt_applied_) {
    return;
  }
  planning::WorldObstacles obstacles = fixedObstacles(config_);
  std::size_t twigs = 0;
  const auto told = std::chrono::steady_clock::now();
  const std::size_t voxels =
      wood_map_ ? wood_map_->addTo(obstacles, wood_target_, twigs_give_ ? wood_target_ : std::nullopt, &twigs) : 0;
  const double twig_ms = 1000.0 * std::chrono::duration<double>(std::chrono::steady_clock::now() - told).count();
  if (wood_map_) {
    obstacles.octree_resolution_m = config_.wood_map.voxel_m;
    for (std::size_t i = 0; i < felt_.size(); ++i) {
      if (felt_in[i]) obstacles.occupied_points.push_back(felt_[i]);
    }
    obstacles.occupied_points_name = "the tree (wood map, " + std::to_string(voxels) + " voxels" +
                                     (felt_count > 0 ? ", " + std::to_string(felt_count) + " felt by the links" : "") + ")";
  }
  const std::size_t fixed_spheres = obstacles.spheres.size();
  for (planning::ObstacleSphere core : neighbour_cores_) {
    if (neighbours_whole_) {
      core.radius *= config_.grasp.pre_grasp_neighbour_share / config_.grasp.neighbour_core_share;
      core.name = wholeNeighbourName(core.name);
    }
    obstacles.spheres.push_back(std::move(core));
  }
  if (pre_grasp_target_) obstacles.spheres.push_back(*pre_grasp_target_);
  if (config_.grasp.known_apple_share > 0.0) {
    const std::lock_guard<std::mutex> lock(known_mutex_);
    for (const KnownApple& a : known_apples_) {
      if (known_target_ && (a.centre - *known_target_).norm() < config_.grasp.known_apple_clearance_m) continue;
      planning::ObstacleSphere sphere;
      sphere.centre = a.centre;
      sphere.radius = 0.5 * a.diameter_m * config_.grasp.known_apple_share;
      sphere.name = "the known apple at " + fmt(a.centre);
      obstacles.spheres.push_back(std::move(sphere));
    }
  }
  const auto began = std::chrono::steady_clock::now();
  checker_.setObstacles(obstacles);
  // A core the arm already reaches into where it stands (the camera beside a neighbour at the
  // pre-grasp pose) is dropped: every move from here would be refused as starting in it.
  const core::JointVector6 here = currentJoints();
  for (planning::CollisionDetail d = checker_.explain(here); d.validity == planning::StateValidity::kObstacleCollision;
       d = checker_.explain(here)) {
    const auto core = std::find_if(obstacles.spheres.begin() + static_cast<std::ptrdiff_t>(fixed_spheres), obstacles.spheres.end(),
                                   [&](const planning::ObstacleSphere& c) { return c.name == d.other; });
    if (core == obstacles.spheres.end()) break;
    timings_ += (timings_.empty() ? "" : "; ") + std::string("left out ") + core->name + " (" + d.link + " reaches into it)";
    obstacles.spheres.erase(core);
    checker_.setObstacles(obstacles);
  }
  const double build_ms = 1000.0 * std::chrono::duration<double>(std::chrono::steady_clock::now() - began).count();
  // Counted after the loop above: a known apple the arm reaches into is left out too.
  const auto known = static_cast<std::size_t>(std::count_if(obstacles.spheres.begin() + static_cast<std::ptrdiff_t>(fixed_spheres),
                                                 obstacles.spheres.end(), [](const planning::ObstacleSphere& c) {
                                                   return c.name.starts_with("the known apple at");
                                                 }));
  const bool target_kept_out = pre_grasp_target_ &&
                               std::any_of(obstacles.spheres.begin() + static_cast<std::ptrdiff_t>(fixed_spheres), obstacles.spheres.end(),
                                           [&](const planning::ObstacleSphere& c) { return c.name == pre_grasp_target_->name; });
  const std::size_t cores = obstacles.spheres.size() - fixed_spheres - known - (target_kept_out ? 1 : 0);
  wood_applied_ = true;
  known_applied_revision_ = known_revision;
  known_applied_target_ = known_target_;
  wood_applied_revision_ = wood_map_ ? wood_map_->revision() : 0;
  wood_applied_target_ = wood_target_;
  twigs_applied_ = twigs_give_;
  felt_applied_ = felt_in;
  neighbour_applied_revision_ = neighbour_revision_;
  std::ostringstream t;
  t.precision(0);
  t << std::fixed << (timings_.empty() ? "" : "; ");
  if (wood_map_) {
    t << "wood map " << voxels << " voxels" << (felt_count > 0 ? " + " + std::to_string(felt_count) + " felt" : "")
      << (twigs > 0 ? " (" + std::to_string(twigs) + " twig voxel(s) by the apple left out, told in " +
                          std::to_string(std::lround(twig_ms)) + " ms)"
                    : "")
      << (cores > 0 ? ", " : "");
  }
  if (cores > 0) t << cores << (neighbours_whole_ ? " neighbour(s) kept out whole" : " neighbour core(s)");
  if (known > 0) t << (wood_map_ || cores > 0 ? ", " : "") << known << " known apple(s)";
  if (target_kept_out) t << (wood_map_ || cores > 0 || known > 0 ? ", " : "") << "the apple approached kept out";
  t << " (octree " << build_ms << " ms)";
  timings_ += t.str();
}

std::vector<planning::ObstacleSphere> neighbourCores(const std::vector<planning::ObstacleSphere>& earlier,
                                                     const PerceivedFrame& frame, const LocatedApple* target, double share) {
  std::vector<planning::ObstacleSphere> cores;
  if (!(share > 0.0)) return cores;
  const auto on_target = [&](const Eigen::Vector3d& p) {
    return target != nullptr && (p - target->position_world).norm() < 0.5 * target->diameter_m;
  };
  for (const LocatedApple& a : frame.apples) {
    if (&a == target || a.method != perception::LocalizationMethod::kDepth || !(a.diameter_m > 0.0)) continue;
    // A second box on the target itself is no neighbour.
    if (on_target(a.position_world)) continue;
    planning::ObstacleSphere core;
    core.centre = a.position_world;
    core.radius = 0.5 * a.diameter_m * share;
    core.name = "the core of the apple at " + fmt(a.position_world);
    cores.push_back(core);
  }
  for (const planning::ObstacleSphere& e : earlier) {
    // Seen again and placed anew by depth, or the target itself, seen from nearer. A box the
    // pinhole model placed (leaves across the neighbour) gives no core, so it replaces none.
    const bool seen_again = std::any_of(frame.apples.begin(), frame.apples.end(), [&](const LocatedApple& a) {
      return a.method == perception::LocalizationMethod::kDepth &&
             (a.position_world - e.centre).norm() < std::max(e.radius / share, 0.5 * a.diameter_m);
    });
    if (!seen_again && !on_target(e.centre)) cores.push_back(e);
  }
  return cores;
}

void ArmSkills::setNeighbourCores(const PerceivedFrame& frame, const LocatedApple* target, bool keep_earlier) {
  neighbour_cores_ = neighbourCores(keep_earlier ? neighbour_cores_ : std::vector<planning::ObstacleSphere>{}, frame,
                                    target, config_.grasp.neighbour_core_share);
  ++neighbour_revision_;
}

void ArmSkills::clearNeighbourCores() {
  if (neighbour_cores_.empty()) return;
  neighbour_cores_.clear();
  ++neighbour_revision_;
}

bool ArmSkills::keepsNeighboursWhole() const {
  return !neighbour_cores_.empty() && config_.grasp.neighbour_core_share > 0.0 &&
         config_.grasp.pre_grasp_neighbour_share > config_.grasp.neighbour_core_share;
}

ArmSkills::Motion ArmSkills::preGraspMove(const Eigen::Isometry3d& pre, const std::string& what, bool whole) {
  if (!whole) return moveToPose(pre, what);
  neighbours_whole_ = true;
  ++neighbour_revision_;
  Motion m = moveToPose(pre, what);
  neighbours_whole_ = false;
  ++neighbour_revision_;
  return m;
}

bool ArmSkills::refusedForTheNeighbours(const Motion& m) {
  // A goal among them (which the reason names only for the first IK solution) or a straight
  // move it names them on. A search that found no way, naming nothing, costs seconds and would
  // most likely fail round the cores too: not made again.
  return !m.ok && !m.aborted && !m.planned &&
         (m.reason.find("goal invalid") != std::string::npos || m.reason.find("touches the apple at") != std::string::npos);
}

Eigen::Isometry3d ArmSkills::lookAtPose(const Eigen::Vector3d& position, const Eigen::Vector3d& look_at,
                                        const Eigen::Matrix3d& reference) {
  Eigen::Vector3d z = look_at - position;
  if (z.norm() < 1e-9) z = reference.col(2);
  z.normalize();
  // Keep the roll about the view axis nearest the reference, so consecutive poses do not spin
  // the wrist (and the camera image) for nothing.
  Eigen::Vector3d x = reference.col(0) - z * z.dot(reference.col(0));
  if (x.norm() < 1e-6) x = reference.col(1) - z * z.dot(reference.col(1));
  x.normalize();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear().col(0) = x;
  pose.linear().col(1) = z.cross(x);
  pose.linear().col(2) = z;
  pose.translation() = position;
  return pose;
}

core::JointVector6 ArmSkills::currentJoints() const {
  const std::optional<JointReading> j = driver_.joints();
  if (!j) return config_.initial_q;
  // A joint sent to its limit may come to rest a hair past it (orchard_row seed 15: wrist 3 at
  // 2 pi + 1e-4 after the drop, and every move after it was refused 'start invalid: outside the
  // joint limits' until the end of the run): read it at the limit. Further out it is a real
  // violation and stays one.
  constexpr double kLimitOvershootRad = 0.01;
  core::JointVector6 q = j->position;
  for (int i = 0; i < q.size() && static_cast<std::size_t>(i) < model_.joints().size(); ++i) {
    const core::JointLimits& limits = model_.joints()[static_cast<std::size_t>(i)].limits;
    if (q[i] > limits.upper && q[i] <= limits.upper + kLimitOvershootRad) q[i] = limits.upper;
    if (q[i] < limits.lower && q[i] >= limits.lower - kLimitOvershootRad) q[i] = limits.lower;
  }
  return q;
}

std::optional<Eigen::Vector3d> ArmSkills::tcpNow() const {
  const std::optional<JointReading> j = driver_.joints();
  if (!j) return std::nullopt;
  return poses_.worldTTcp(j->position).translation();
}

SkillOutcome ArmSkills::fail(std::string reason) const {
  SkillOutcome o;
  o.result = SkillResult::kFailed;
  o.reason = std::move(reason);
  if (const auto g = driver_.gripper()) o.holding_apple = g->holding;
  return o;
}

SkillOutcome ArmSkills::aborted(std::string reason) {
  driver_.holdPosition(currentJoints());
  SkillOutcome o;
  o.result = SkillResult::kAborted;
  o.reason = std::move(reason);
  if (const auto g = driver_.gripper()) o.holding_apple = g->holding;
  return o;
}

// Still, by the joint velocities, for this long while that far behind the trajectory: blocked.
constexpr double kStuckVelocityRadS = 0.05;
constexpr double kStuckForS = 0.5;
// Past the trajectory's end, at rest and short of the goal by more than the arrival tolerance
// for this long: pressed on something (orchard_row seed 15 at 686ac95: the forearm on a branch
// no camera had mapped, 0.06 rad short, waited out the 5.5 s settle timeout six times, and at
// 3496b14 the cup on a twig 0.03 rad short; the arm settles within a few tenths of a second
// where nothing holds it).
constexpr double kSettledShortForS = 1.0;

ArmSkills::Motion ArmSkills::execute(const planning::MoveResult& move, const core::JointVector6& goal,
                                     const std::string& what, const std::function<bool()>& stop_when) {
  Motion m;
  if (!move.planned()) {
    m.reason = what + ": " + std::string(planning::toString(move.status)) + (move.reason.empty() ? "" : " (" + move.reason + ")");
    m.aborted = move.status == planning::MoveStatus::kCancelled;
    return m;
  }
  // The other arm may have begun a move while this one was planned (orchard_row seed 12: both
  // arms planned at the same sim time, each against the other standing still, and the Grasp
  // arm's upper arm met the Search arm's forearm): the path is checked against it as it is now,
  // just before it is sent. Not sent, the callers' fallbacks plan again, seeing its move.
  if (std::optional<std::string> crossed = otherArmCrosses(move.path)) {
    m.reason = what + ": " + *crossed;
    return m;
  }
  m.planned = true;
  if (!move.path.empty()) extendTrail(move.path.front());
  const double start = driver_.now();
  const double duration = move.trajectory.segments.empty() ? 0.0 : move.trajectory.duration();
  if (duration > 0.0) driver_.executeTrajectory(move.trajectory, task_id_);
  // Two arms that plan in parallel and both check before the other's trajectory reached them
  // both go (seed 12 again: PLACE and CONNECT sent at the same sim time, the arms met 0.9 s
  // later). The tie-break: the arm that yields (yieldsToOtherArm) checks what is left of its
  // path against every move of the other arm heard after its own was sent and begun before
  // its own was sent plus kSimultaneousS, and on a crossing stops where it is and gives the
  // move back to be planned again. A move the other arm began later was checked by it against
  // this one's trajectory before it was sent (otherArmCrosses), so only near-simultaneous
  // starts are the yielding arm's to resolve. kSimultaneousS is far above the sim clock's
  // spread between processes and the transport's latency (a few ms of sim time).
  constexpr double kSimultaneousS = 0.25;
  double other_seen_start_s = other_trajectory_start_s_;
  const bool yields = duration > 0.0 && yieldsToOtherArm();
  const double deadline = start + duration + config_.motion.settle_timeout_s;
  double stuck_since = -1.0;  // sim time the arm first stood still far behind the trajectory; < 0: it has not
  double short_since = -1.0;  // the same, at rest short of the goal after the trajectory's end
  // Far short of a goal that the plan says is free: the arm ran into something the plan did not
  // know (a branch). Stop pushing; retrying the same move meets it again, so the coordinator
  // counts this against the target, not against the arm.
  // `pushed_to`: where the trajectory has the arm as it stands (its goal once it is over): the
  // joints short of it are the ones the contact loads.
  const auto blocked = [&](const JointReading& at, double after_s, const core::JointVector6& pushed_to) {
    driver_.holdPosition(at.position);
    std::ostringstream s;
    s << what << ": blocked: the arm stopped " << (at.position - goal).cwiseAbs().maxCoeff()
      << " rad short of the goal after " << after_s << " s (it met something the plan did not know of)";
    m.reason = s.str() + markStall(at.position, pushed_to);
    m.blocked = true;
    extendTrail(at.position);
    return m;
  };
  while (true) {
    if (abort_.load()) {
      m.aborted = true;
      m.reason = what + ": aborted";
      extendTrail(currentJoints());
      return m;
    }
    const std::optional<JointReading> j = driver_.joints();
    // An arm that stands still far behind where the trajectory has it has met something the
    // plan did not know of: waiting out the rest of the trajectory and the settle timeout
    // only pushes on it (orchard_row seed 12: two feels for the skin blocked 8.9 s each).
    if (j && duration > 0.0 && j->stamp_s < start + duration) {
      const double lag =
          (move.trajectory.sample(std::max(0.0, j->stamp_s - start)).position - j->position).cwiseAbs().maxCoeff();
      const bool still = j->velocity_known && j->velocity.cwiseAbs().maxCoeff() <= kStuckVelocityRadS;
      if (lag > kBlockedErrorRad && still) {
        if (stuck_since < 0.0) stuck_since = j->stamp_s;
      } else {
        stuck_since = -1.0;
      }
    }
    if (j && stuck_since >= 0.0 && j->stamp_s - stuck_since >= kStuckForS) {
      return blocked(*j, driver_.now() - start, move.trajectory.sample(std::max(0.0, j->stamp_s - start)).position);
    }
    if (j && j->stamp_s >= start + duration) {
      const bool at_rest = j->velocity_known && j->velocity.cwiseAbs().maxCoeff() <= config_.motion.rest_velocity_rad_s;
      if (at_rest && (j->position - goal).cwiseAbs().maxCoeff() > config_.motion.arrival_tolerance_rad) {
        if (short_since < 0.0) short_since = j->stamp_s;
        if (j->stamp_s - short_since >= kSettledShortForS) return blocked(*j, driver_.now() - start, goal);
      } else {
        short_since = -1.0;
      }
    }
    if (j && yields && driver_.now() < start + duration) {
      const std::optional<OtherArmReading> other = driver_.otherArm();
      if (other && other->trajectory_start_s >= 0.0 && other->trajectory_start_s != other_seen_start_s) {
        other_seen_start_s = other->trajectory_start_s;
        if (other->trajectory_start_s <= start + kSimultaneousS) {
          // What is left: from where the arm is, through the ends of the segments not yet done.
          const double elapsed = driver_.now() - start;
          std::vector<core::JointVector6> ahead{j->position};
          for (const planning::TrajectorySegment& segment : move.trajectory.segments) {
            const double end = segment.start_time_s + segment.duration_s;
            if (end > elapsed) ahead.push_back(move.trajectory.sample(end).position);
          }
          updateOtherArm();
          if (const std::optional<std::string> contact = otherArmContactAlong(ahead, true)) {
            driver_.holdPosition(j->position);
            extendTrail(j->position);
            std::ostringstream s;
            s.precision(2);
            s << std::fixed << what << ": yielded " << elapsed << " s into the move: the other arm began a move across it "
              << other->trajectory_start_s - start << " s from when it was sent " << *contact;
            m.reason = s.str();
            m.planned = false;
            m.yielded = true;
            return m;
          }
        }
      }
    }
    if (j && stop_when && stop_when()) {
      driver_.holdPosition(j->position);
      m.ok = true;
      extendTrail(j->position);
      std::ostringstream t;
      t.precision(2);
      t << std::fixed << (timings_.empty() ? "" : "; ") << what.substr(0, what.find(" (")) << " stopped at "
        << driver_.now() - start << " of " << duration << " s";
      timings_ += t.str();
      return m;
    }
    if (j && driver_.now() >= start + duration) {
      const bool arrived = (j->position - goal).cwiseAbs().maxCoeff() <= config_.motion.arrival_tolerance_rad;
      const bool still = !j->velocity_known || j->velocity.cwiseAbs().maxCoeff() <= config_.motion.rest_velocity_rad_s;
      if (arrived && still) {
        m.ok = true;
        m.path = move.path;
        for (std::size_t i = 1; i < move.path.size(); ++i) extendTrail(move.path[i]);
        std::ostringstream t;
        t.precision(2);
        t << std::fixed << (timings_.empty() ? "" : "; ") << what.substr(0, what.find(" (")) << " " << duration << "/"
          << driver_.now() - start << " s";
        // A detour's straight segments each start and end at rest: how many says what its time went on.
        if (plan_s_ >= 0.0) {
          t << " (plan " << std::setprecision(0) << 1000.0 * plan_s_ << " ms"
            << (move.path.size() > 2 ? ", " + std::to_string(move.path.size() - 1) + " segments" : std::string()) << ")";
        }
        timings_ += t.str();
        return m;
      }
    }
    if (driver_.now() >= deadline) {
      const double error = j ? (j->position - goal).cwiseAbs().maxCoeff() : std::numeric_limits<double>::infinity();
      if (j && error > kBlockedErrorRad) return blocked(*j, duration + config_.motion.settle_timeout_s, goal);
      std::ostringstream s;
      s << what << ": the arm did not reach the goal within " << duration + config_.motion.settle_timeout_s
        << " s (largest joint error " << error << " rad)";
      m.reason = s.str();
      if (j) extendTrail(j->position);  // somewhere on the segment it was sent along
      return m;
    }
    driver_.waitFor(kPollS);
  }
}

bool ArmSkills::escapeIsFree(const core::JointVector6& start, const core::JointVector6& goal,
                             const planning::CollisionDetail& contact) const {
  const double relax_rad = config_.motion.recovery_relax_deg * kPi / 180.0;
  const int n = std::max(2, checker_.motionStates(start, goal));
  for (int i = 0; i < n; ++i) {
    const core::JointVector6 q = start + (goal - start) * (static_cast<double>(i) / (n - 1));
    if ((q - start).cwiseAbs().maxCoeff() > relax_rad) {
      if (checker_.check(q) != planning::StateValidity::kValid) return false;
      continue;
    }
    const planning::CollisionDetail d = checker_.explain(q);
    if (d.validity == planning::StateValidity::kValid) continue;
    // Only the contact the arm already stands in may persist, so the escape cannot start a new
    // one. Between the arm's own links that contact may slide from one link of a cluster to the
    // next (shoulder_link touches wrist_2_link, then gripper_link, as the wrist swings clear): a
    // self-contact that keeps one of the two links is the same contact.
    const bool same_pair = d.validity == contact.validity &&
                           ((d.link == contact.link && d.other == contact.other) ||
                            (d.link == contact.other && d.other == contact.link));
    const bool slid = d.validity == planning::StateValidity::kSelfCollision &&
                      contact.validity == planning::StateValidity::kSelfCollision &&
                      (d.link == contact.link || d.link == contact.other || d.other == contact.link ||
                       d.other == contact.other);
    if (!same_pair && !slid) return false;
  }
  return true;
}

std::optional<ArmSkills::Motion> ArmSkills::escapeInvalidStart(const std::string& what) {
  const core::JointVector6 start = currentJoints();
  if (checker_.check(start) == planning::StateValidity::kValid) return std::nullopt;
  const planning::CollisionDetail contact = checker_.explain(start);
  if (contact.validity != planning::StateValidity::kSelfCollision &&
      contact.validity != planning::StateValidity::kGroundCollision) {
    return std::nullopt;  // valid, or a refusal no escape move can cure: the planner reports it
  }
  std::vector<std::pair<core::JointVector6, std::string>> escapes;
  if (config_.motion.recovery_retreat_m > 0.0) {
    Eigen::Isometry3d back = poses_.worldTTcp(start);
    back.translation() -= back.linear().col(2) * config_.motion.recovery_retreat_m;
    if (const auto q = planner_.ik().nearest(config_.world_T_base.inverse() * back, start)) {
      escapes.emplace_back(*q, "back " + fmt(back.translation()) + " along -tool z");
    }
  }
  // Where the arm came from: the path there was checked and, unlike a scan viewpoint across the
  // workspace, it lies a few degrees back. A branch that stopped a low approach pushed the arm
  // into a self-contact (upper_arm_link touches camera_link) from which neither the retreat nor
  // the one scan viewpoint was free, and every later command failed (orchard_row seed 13).
  constexpr std::size_t kTrailEscapes = 3;
  std::size_t trail_escapes = 0;
  for (auto q = trail_.rbegin(); q != trail_.rend() && trail_escapes < kTrailEscapes; ++q) {
    if ((*q - start).cwiseAbs().maxCoeff() < 1e-3) continue;
    escapes.emplace_back(*q, "the way it came, " + std::to_string(++trail_escapes) + " segment(s) back");
  }
  std::vector<std::size_t> order(config_.scan_viewpoints.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return (config_.scan_viewpoints[a] - start).cwiseAbs().maxCoeff() <
           (config_.scan_viewpoints[b] - start).cwiseAbs().maxCoeff();
  });
  for (const std::size_t i : order) escapes.emplace_back(config_.scan_viewpoints[i], "scan viewpoint " + std::to_string(i + 1));
  if (config_.home_q) escapes.emplace_back(*config_.home_q, "home_q");

  const std::string from = contact.describe();
  const core::JointVector6 velocity_limits = velocityLimits(model_, config_);
  for (const auto& [goal, name] : escapes) {
    if (!escapeIsFree(start, goal, contact)) continue;
    planning::MoveResult move;
    move.status = planning::MoveStatus::kPlanned;
    move.direct = true;
    move.path = {start, goal};
    move.trajectory = planning::timeParameterize(move.path, velocity_limits, config_.motion.acceleration_rad_s2);
    Motion m = execute(move, goal, what + ": escape to " + name);
    recoveries_ += (recoveries_.empty() ? "" : "; ") + std::string("from '") + from + "' via " + name +
                   (m.ok ? "" : " FAILED (" + m.reason + ")");
    if (m.aborted) return m;
    if (m.ok) return std::nullopt;
  }
  Motion m;
  m.reason = what + ": the arm stands in a contact (" + from + ") and no escape (" +
             std::to_string(escapes.size()) + " tried: retreat, the way it came, scan viewpoints" + (config_.home_q ? ", home_q" : "") +
             ") is free beyond the first " + std::to_string(config_.motion.recovery_relax_deg) + " deg";
  recoveries_ += (recoveries_.empty() ? "" : "; ") + std::string("from '") + from + "': no free escape";
  return m;
}

ArmSkills::Motion ArmSkills::moveToJoints(const core::JointVector6& goal, const std::string& what,
                                          planning::PathSearch search) {
  updateOtherArm();
  updateWoodObstacles();
  if (std::optional<Motion> escape = escapeInvalidStart(what)) return *escape;
  const core::JointVector6 start = currentJoints();
  const auto planning_began = std::chrono::steady_clock::now();
  const planning::MoveResult move = planner_.planToJoints(checker_, start, goal, 1, search);
  plan_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - planning_began).count();
  Motion m = execute(move, goal, what);
  plan_s_ = -1.0;
  return replannedAfterYield(std::move(m), [&] { return moveToJoints(goal, what, search); });
}

ArmSkills::Motion ArmSkills::replannedAfterYield(Motion m, const std::function<Motion()>& again) {
  // A yield is rare (both arms starting within kSimultaneousS) and each replan sees the other
  // arm's move; the bound only keeps two arms that keep starting at once from looping.
  constexpr int kReplansAfterYield = 2;
  if (!m.yielded || yield_replans_ >= kReplansAfterYield) return m;
  timings_ += (timings_.empty() ? "" : "; ") + m.reason + ", planned again";
  ++yield_replans_;
  (void)waitForRest(config_.motion.settle_timeout_s);  // held mid-move: plan from where it stands, not where it slows
  Motion again_m = again();
  --yield_replans_;
  return again_m;
}

planning::MoveResult ArmSkills::planToPose(const core::JointVector6& start, const Eigen::Isometry3d& world_T_tcp,
                                           planning::PathSearch search, std::uint32_t rrt_iterations) {
  planning::MoveResult move = planner_.planToPose(checker_, start, world_T_tcp, 1, search, rrt_iterations);
  if (!move.planned() && (move.status == planning::MoveStatus::kNoIkSolution ||
                          move.status == planning::MoveStatus::kGoalInvalid ||
                          (search == planning::PathSearch::kStraightOnly && move.status == planning::MoveStatus::kNoPathFound))) {
    // The roll about the view axis is free: try the wrist turned, nearest turn first.
    for (const double roll : std::span(kToolRolls).subspan(1)) {
      if (abort_.load()) break;
      planning::MoveResult alternative =
          planner_.planToPose(checker_, start, turnedAboutToolAxis(world_T_tcp, roll), 1, search, rrt_iterations);
      if (alternative.planned()) {
        move = std::move(alternative);
        break;
      }
    }
  }
  return move;
}

ArmSkills::Motion ArmSkills::moveToPose(const Eigen::Isometry3d& world_T_tcp, const std::string& what,
                                        planning::PathSearch search, std::uint32_t rrt_iterations) {
  updateOtherArm();
  updateWoodObstacles();
  if (std::optional<Motion> escape = escapeInvalidStart(what)) return *escape;
  const core::JointVector6 start = currentJoints();
  const auto planning_began = std::chrono::steady_clock::now();
  const planning::MoveResult move = planToPose(start, world_T_tcp, search, rrt_iterations);
  plan_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - planning_began).count();
  Motion m = move.planned() ? execute(move, move.path.back(), what) : execute(move, start, what);
  plan_s_ = -1.0;
  return replannedAfterYield(std::move(m), [&] { return moveToPose(world_T_tcp, what, search, rrt_iterations); });
}

planning::MoveResult ArmSkills::planStraightOrAlongLine(const core::JointVector6& start, const Eigen::Isometry3d& world_T_tcp,
                                                        bool whole_line, std::string& along_line) {
  planning::MoveResult move = planToPose(start, world_T_tcp, planning::PathSearch::kStraightOnly);
  if (move.status == planning::MoveStatus::kCancelled) return move;
  // A straight joint move to a far IK solution (the elbow or wrist another way) is no line: a
  // pull back so swung the held apple 7 cm off its line into the twig above it, the seal lost
  // at 56 N (orchard_row seed 13, apple 37: the joints 0.1-2.2 rad apart for 15 cm).
  constexpr double kMostStrayM = 0.01;
  if (move.planned()) {
    const double stray = tcpStrayFromLine(move.path);
    if (stray <= kMostStrayM) return move;
    move.status = planning::MoveStatus::kNoPathFound;
    move.reason = "the straight joint move strays " + std::to_string(std::lround(stray * 1000.0)) + " mm off the tool's line";
    move.path.clear();
    move.trajectory = {};
  }
  // The straight joint move over several centimetres bows off the tool's line and was refused
  // where 1 cm steps along it went through (orchard_row: 8 of 8 refused feels in three runs,
  // then up to 13 steps of ~0.7 s each). Through IK points 1 cm apart along the line instead,
  // each step checked: one trajectory.
  constexpr double kLineStepM = 0.01;
  std::vector<core::JointVector6> path = planner_.alongLine(checker_, start, world_T_tcp, kLineStepM);
  if (path.size() < 2) return move;
  const double short_m = (world_T_tcp.translation() - poses_.worldTTcp(path.back()).translation()).norm();
  if (whole_line && short_m > 1e-3) return move;
  // Every step was a stop (rest-to-rest timing): a 15 cm pull in 16 steps took 4 s. So from
  // each point kept, the farthest point whose straight joint move keeps within kMostStrayM of
  // the line and is free: a move to a solution on the arm's own elbow and wrist bows far less
  // than one to another branch, and the line needs a few segments, not one per centimetre.
  std::vector<core::JointVector6> kept{path.front()};
  for (std::size_t from = 0; from + 1 < path.size();) {
    std::size_t to = path.size() - 1;
    while (to > from + 1 && (tcpStrayFromLine({path[from], path[to]}) > kMostStrayM ||
                             !checker_.checkMotion(path[from], path[to]).valid)) {
      --to;
    }
    kept.push_back(path[to]);
    from = to;
  }
  const std::size_t steps = path.size() - 1;
  path = std::move(kept);
  const double line_cm = 100.0 * (world_T_tcp.translation() - poses_.worldTTcp(start).translation()).norm();
  along_line = " (along the line, " + std::to_string(steps) + " step(s) of at most 1 cm free of " +
               std::to_string(std::lround(line_cm)) + " cm in " + std::to_string(path.size() - 1) + " segment(s); " +
               move.reason + ")";
  move.status = planning::MoveStatus::kPlanned;
  move.reason.clear();
  move.direct = false;
  move.path = std::move(path);
  // And the segments as one move, the arm passing each kept point at speed: they lie within
  // kMostStrayM of one line, so the joints turn little there. Rest-to-rest, a 15 cm pull in
  // 3 segments took 2.4 s, a pre-grasp line in 2 segments 2.2 s (orchard_row at 91fd291).
  move.trajectory = planning::timeAsOneMove(move.path, velocityLimits(model_, config_), config_.motion.acceleration_rad_s2);
  return move;
}

double ArmSkills::tcpStrayFromLine(const std::vector<core::JointVector6>& path) const {
  if (path.size() < 2) return 0.0;
  const Eigen::Vector3d a = poses_.worldTTcp(path.front()).translation();
  const Eigen::Vector3d b = poses_.worldTTcp(path.back()).translation();
  constexpr int kSamplesPerSegment = 16;
  double stray = 0.0;
  for (std::size_t k = 0; k + 1 < path.size(); ++k) {
    for (int u = 1; u < kSamplesPerSegment; ++u) {
      const core::JointVector6 q = path[k] + (path[k + 1] - path[k]) * (static_cast<double>(u) / kSamplesPerSegment);
      const Eigen::Vector3d p = poses_.worldTTcp(q).translation();
      const double t = std::clamp((p - a).dot(b - a) / std::max(1e-12, (b - a).squaredNorm()), 0.0, 1.0);
      stray = std::max(stray, (p - (a + t * (b - a))).norm());
    }
  }
  return stray;
}

ArmSkills::Motion ArmSkills::lineMove(const Eigen::Isometry3d& world_T_tcp, const std::string& what) {
  // No speed limit: the trajectory keeps the joints' own timing.
  Motion m = guardedMove(world_T_tcp, std::numeric_limits<double>::infinity(), {}, what, true);
  return replannedAfterYield(std::move(m), [&] { return lineMove(world_T_tcp, what); });
}

ArmSkills::Motion ArmSkills::guardedMove(const Eigen::Isometry3d& world_T_tcp, double tcp_speed_m_s,
                                         const std::function<bool()>& stop_when, const std::string& what,
                                         bool whole_line) {
  updateOtherArm();
  updateWoodObstacles();
  if (std::optional<Motion> escape = escapeInvalidStart(what)) return *escape;
  const core::JointVector6 start = currentJoints();
  const auto planning_began = std::chrono::steady_clock::now();
  std::string along_line;
  planning::MoveResult move = planStraightOrAlongLine(start, world_T_tcp, whole_line, along_line);
  if (move.planned() && !move.trajectory.segments.empty()) {
    // Slowed as a whole (every segment's times stretched alike), so the checked straight path
    // and the trapezoid's shape stay as planned.
    const double travel = (poses_.worldTTcp(move.path.back()).translation() - poses_.worldTTcp(start).translation()).norm();
    planning::stretchTrajectory(move.trajectory, std::max(1.0, travel / tcp_speed_m_s / move.trajectory.duration()));
  }
  plan_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - planning_began).count();
  if (!along_line.empty()) timings_ += (timings_.empty() ? "" : "; ") + what.substr(0, what.find(" (")) + along_line;
  Motion m = move.planned() ? execute(move, move.path.back(), what, stop_when) : execute(move, start, what);
  plan_s_ = -1.0;
  return m;
}

std::optional<core::JointVector6> ArmSkills::firstFreeSolution(const Eigen::Isometry3d& world_T_tcp,
                                                               const core::JointVector6& near) const {
  for (const core::JointVector6& q : planner_.ik().solveNear(config_.world_T_base.inverse(Eigen::Isometry) * world_T_tcp, near)) {
    if (checker_.check(q) == planning::StateValidity::kValid) return q;
  }
  return std::nullopt;
}

bool ArmSkills::poseHasFreeSolution(const Eigen::Isometry3d& world_T_tcp, bool any_roll) const {
  const core::JointVector6 near = currentJoints();
  for (const double roll : std::span(kToolRolls).first(any_roll ? kToolRolls.size() : 1)) {
    if (firstFreeSolution(turnedAboutToolAxis(world_T_tcp, roll), near)) return true;
  }
  return false;
}

ArmSkills::Motion ArmSkills::moveToScanView(const ScanView& view, const std::string& what) {
  updateOtherArm();
  updateWoodObstacles();
  if (std::optional<Motion> escape = escapeInvalidStart(what)) return *escape;
  const core::JointVector6 start = currentJoints();
  const std::vector<core::JointVector6> solutions =
      planner_.ik().solveNear(config_.world_T_base.inverse(Eigen::Isometry) * view.world_T_tcp, start);
  Motion m;
  if (solutions.empty()) {
    m.reason = what + ": no IK solution within the joint limits for the TCP at " + fmt(view.world_T_tcp.translation());
    return m;
  }
  std::string first_refusal;
  for (const core::JointVector6& goal : solutions) {
    if (checker_.check(goal) == planning::StateValidity::kValid) return moveToJoints(goal, what);
    if (first_refusal.empty()) first_refusal = checker_.explain(goal).describe();
  }
  m.reason = what + ": all " + std::to_string(solutions.size()) + " IK solution(s) collide (first: " + first_refusal + ")";
  return m;
}

std::optional<double> ArmSkills::waitForRest(double timeout_s) {
  const double deadline = driver_.now() + timeout_s;
  std::optional<core::JointVector6> previous;
  while (!abort_.load()) {
    const std::optional<JointReading> j = driver_.joints();
    if (j) {
      bool still = false;
      if (j->velocity_known) {
        still = j->velocity.cwiseAbs().maxCoeff() <= config_.motion.rest_velocity_rad_s;
      } else if (previous) {
        still = (j->position - *previous).cwiseAbs().maxCoeff() <= config_.motion.rest_velocity_rad_s * kPollS;
      }
      if (still) return driver_.now();
      previous = j->position;
    }
    if (driver_.now() >= deadline) return std::nullopt;
    driver_.waitFor(kPollS);
  }
  return std::nullopt;
}

void ArmSkills::noteWait(const std::string& what, double since) {
  std::ostringstream t;
  t.precision(2);
  t << std::fixed << (timings_.empty() ? "" : "; ") << what << " " << driver_.now() - since << " s";
  timings_ += t.str();
}

std::optional<PerceivedFrame> ArmSkills::stillFrame(std::string& reason) {
  const double began = driver_.now();
  const std::optional<double> rest = waitForRest(config_.motion.settle_timeout_s);
  if (!rest) {
    reason = abort_.load() ? "aborted" : "the arm did not come to rest";
    return std::nullopt;
  }
  // A frame exposed after rest began shows the scene from this pose, not a blur of the move.
  std::optional<PerceivedFrame> frame = perception_.perceivedAfter(*rest, config_.motion.frame_timeout_s, abort_);
  if (!frame) reason = abort_.load() ? "aborted" : "no camera frame captured at rest within the frame timeout";
  if (frame) recordWood(*frame);
  noteWait("look", began);
  return frame;
}

std::optional<std::shared_ptr<const CameraFrame>> ArmSkills::stillRawFrame(std::string& reason) {
  const std::optional<double> rest = waitForRest(config_.motion.settle_timeout_s);
  if (!rest) {
    reason = abort_.load() ? "aborted" : "the arm did not come to rest";
    return std::nullopt;
  }
  const double deadline = driver_.now() + config_.motion.frame_timeout_s;
  while (!abort_.load()) {
    std::shared_ptr<const CameraFrame> frame = driver_.newestFrame();
    if (frame && frame->stamp_s >= *rest) return frame;
    if (driver_.now() >= deadline) break;
    driver_.waitFor(kPollS);
  }
  reason = abort_.load() ? "aborted" : "no camera frame captured at rest within the frame timeout";
  return std::nullopt;
}

std::size_t ArmSkills::publishAtViewpoint(const PerceivedFrame& frame) {
  ViewpointObservation v;
  v.frame = frame;
  if (!config_.detector.publish_occluded_pinhole) {
    // A partly hidden apple's pinhole range is a guess: as a node it sends the Grasp arm to look
    // where no apple is (DetectorSettings::publish_occluded_pinhole).
    v.occluded_left_out = static_cast<int>(std::erase_if(v.frame.apples, [](const LocatedApple& a) {
      return a.pinhole_reason == perception::PinholeReason::kInconsistentDepth;
    }));
  }
  // The apples in the harvest bin are picked ones, and those on the ground fell: as nodes they
  // sent the Grasp arm to pick from the bin (orchard_row seeds 14 and 15: up to 9 approaches a
  // run to apples at z 0.15-0.19 m, the bin's top at 0.3 m, one 17 s).
  v.off_tree_left_out = static_cast<int>(std::erase_if(v.frame.apples, [this](const LocatedApple& a) {
    const double r = 0.5 * std::max(a.diameter_m, 0.0);
    if (a.position_world.z() < 2.0 * r) return true;
    return std::any_of(config_.fixed_boxes.begin(), config_.fixed_boxes.end(), [&](const ArmConfig::FixedBox& b) {
      return ((a.position_world - b.centre).cwiseAbs() - 0.5 * b.size).maxCoeff() <= r;
    });
  }));
  v.at_viewpoint = true;
  v.viewpoint_position = poses_.worldTTcp(frame.joints).translation();
  if (const auto g = driver_.gripper(); g && g->holding) {
    // The apple in the cup (carried back to a node to be placed from there) fills the view
    // nearer than the depth camera ranges, and its pinhole range is anywhere: a node made of it
    // would send the arm to grasp air. This rare look publishes no apples.
    v.frame.apples.clear();
  }
  rememberVisit(v.viewpoint_position, frame.joints);
  if (sink_) sink_(v);
  return v.frame.apples.size();
}

void ArmSkills::extendTrail(const core::JointVector6& q) {
  // A few hundred segments since a scan at most; keep the newest, which lead back.
  constexpr std::size_t kTrailLength = 512;
  if (!trail_.empty() && (trail_.back() - q).cwiseAbs().maxCoeff() < 1e-6) return;
  if (trail_.size() >= kTrailLength) {
    const std::size_t dropped = trail_.size() / 4;
    trail_.erase(trail_.begin(), trail_.begin() + static_cast<std::ptrdiff_t>(dropped));
    approach_began_ = approach_began_ > dropped ? approach_began_ - dropped : 0;
  }
  trail_.push_back(q);
}

void ArmSkills::rememberVisit(const Eigen::Vector3d& tcp, const core::JointVector6& joints) {
  // A few hundred places and looks in a run: a linear list is enough.
  constexpr std::size_t kMaxVisits = 2048;
  const bool known = std::any_of(visited_.begin(), visited_.end(), [&](const VisitedNode& n) {
    return (n.tcp - tcp).norm() <= kSamePlaceM && (n.joints - joints).cwiseAbs().maxCoeff() <= kSameLookRad;
  });
  if (!known && visited_.size() < kMaxVisits) visited_.push_back({tcp, joints});
}

std::vector<ArmSkills::VisitedNode> ArmSkills::visitsAt(const Eigen::Vector3d& tcp) const {
  std::vector<VisitedNode> out;
  for (const VisitedNode& n : visited_) {
    if ((n.tcp - tcp).norm() <= kSamePlaceM) out.push_back(n);
  }
  return out;
}

namespace {
/// Where an apple a frame placed lies from `target`, along the camera's ray through the apple
/// (positive: deeper than the target) and across it.
planning::RayOffset offsetAlongCameraRay(const PerceivedFrame& frame, const LocatedApple& apple, const Eigen::Vector3d& target) {
  return planning::splitAlongRay(frame.world_T_camera.translation(), apple.position_world, apple.position_world - target);
}
}  // namespace

const LocatedApple* ArmSkills::nearestTo(const PerceivedFrame& frame, const Eigen::Vector3d& target) const {
  const LocatedApple* best = nullptr;
  const double gate = config_.grasp.target_gate_m;
  double best_distance = gate;
  for (const LocatedApple& apple : frame.apples) {
    double d = (apple.position_world - target).norm();
    if (apple.method == perception::LocalizationMethod::kPinhole) {
      // The range gated by its own uncertainty.
      d = planning::pinholeGatedDistance(offsetAlongCameraRay(frame, apple, target), gate, kPinholeRangeShare);
    }
    if (d <= best_distance) {
      best = &apple;
      best_distance = d;
    }
  }
  return best;
}

const LocatedApple* ArmSkills::hiddenAt(const PerceivedFrame& frame, const Eigen::Vector3d& target) const {
  const Eigen::Vector3d p = frame.world_T_camera.inverse(Eigen::Isometry) * target;
  if (p.z() <= 0.0) return nullptr;
  const double u = intrinsics_.cx + intrinsics_.fx * p.x() / p.z();
  const double v = intrinsics_.cy + intrinsics_.fy * p.y() / p.z();
  const LocatedApple* best = nullptr;
  for (const LocatedApple& apple : frame.apples) {
    const perception::PixelBox& box = apple.detection.box;
    if (apple.method != perception::LocalizationMethod::kPinhole || u < box.x1 || u > box.x2 || v < box.y1 ||
        v > box.y2) {
      continue;
    }
    if (best == nullptr || box.area() < best->detection.box.area()) best = &apple;
  }
  return best;
}

SkillOutcome ArmSkills::run(const ArmTask& task) {
  task_id_ = task.id;
  timings_.clear();
  recoveries_.clear();
  // PLACE keeps the grasp's clearance: with the branch the apple hung from back in the map the
  // cup stood hemmed in, the fold and every step back were refused a few centimetres out, and
  // the planned detour swept the stretched arm through the trunk (hil_paper_two_apples, apple B).
  wood_target_ = task.kind == SkillKind::kApproachAndGrasp ? task.target
                 : task.kind == SkillKind::kPlace           ? held_centre_
                                                            : std::nullopt;
  twigs_give_ = task.kind == SkillKind::kApproachAndGrasp && config_.wood_map.twig_clearance_m > 0.0 &&
                config_.wood_map.twig_max_width_m > 0.0;
  // The known apples near the one approached or held are the approach's own looks' to place.
  known_target_ = task.kind == SkillKind::kApproachAndGrasp ? task.target : held_centre_;
  // A MOVE_ALONG takes the owed way back into its first leg; everything else begins where the
  // arm would stand had PLACE walked it (a PLACE or an approach from the fold would reach into
  // the tree from the wrong place; a scan's views were chosen from the node).
  if (way_back_owed_ && task.kind != SkillKind::kMoveAlong && task.kind != SkillKind::kStop) {
    if (const Motion in = payWayBack(); !in.ok) return in.aborted ? aborted(in.reason) : fail(in.reason);
  }
  switch (task.kind) {
    case SkillKind::kScan: return scan(task);
    case SkillKind::kMoveAlong: return moveAlong(task);
    case SkillKind::kApproachAndGrasp: return approachAndGrasp(task);
    case SkillKind::kVerifyEmpty: return verifyEmpty(task);
    case SkillKind::kPlace: return place(task);
    case SkillKind::kRetreat: return retreat(task);
    case SkillKind::kStop: {
      driver_.holdPosition(currentJoints());
      SkillOutcome o;
      o.result = SkillResult::kSucceeded;
      o.reason = "holding position";
      return o;
    }
  }
  return fail("unknown command kind");
}

SkillOutcome ArmSkills::scan(const ArmTask&) {
  trail_.clear();
  approach_began_ = 0;
  extendTrail(currentJoints());
  int observed = 0;
  std::vector<PerceivedFrame> seen;  // held back for confirmation when scan_min_views > 1
  std::size_t apples = 0;
  std::string skipped;
  // Joint viewpoints first (the scenes that were tuned with them keep their first looks), then
  // the looked-at views in a short order from wherever the arm then stands.
  std::vector<ScanView> looks;
  const std::size_t joint_count = config_.scan_viewpoints.size();
  std::size_t total = joint_count;
  if (config_.scan_views) total += config_.scan_views->targets.size();
  for (std::size_t i = 0; i < total; ++i) {
    if (i == joint_count && config_.scan_views) {
      const Eigen::Vector3d tcp = poses_.worldTTcp(currentJoints()).translation();
      looks = orderScanViews(*config_.scan_views, tcp_T_camera_, tcp);
    }
    const std::string what = "scan viewpoint " + std::to_string(i + 1) + "/" + std::to_string(total);
    const Motion m = i < joint_count ? moveToJoints(config_.scan_viewpoints[i], what)
                                     : moveToScanView(looks[i - joint_count],
                                                      what + " (looking at " + fmt(looks[i - joint_count].target) + ")");
    if (m.aborted) return aborted(m.reason);
    if (!m.ok) {
      // An unreachable viewpoint costs coverage, not the scan: the others may still see the apples.
      skipped += (skipped.empty() ? "" : "; ") + m.reason;
      continue;
    }
    std::string reason;
    const std::optional<PerceivedFrame> frame = stillFrame(reason);
    if (!frame) {
      if (abort_.load()) return aborted(what + ": " + reason);
      skipped += (skipped.empty() ? "" : "; ") + what + ": " + reason;
      continue;
    }
    if (config_.detector.scan_min_views > 1) {
      seen.push_back(*frame);
    } else {
      apples += publishAtViewpoint(*frame);
    }
    ++observed;
  }
  if (observed == 0) return fail("no scan viewpoint could be observed: " + skipped);
  std::size_t unconfirmed = 0;
  for (PerceivedFrame& frame : seen) {
    std::vector<LocatedApple> confirmed;
    for (const LocatedApple& apple : frame.apples) {
      int views = 0;
      for (const PerceivedFrame& other : seen) {
        for (const LocatedApple& o : other.apples) {
          // A partly hidden apple is localized near the right place with the wrong size; the
          // coordinator would not fuse it with the apple's node (sizes must agree) and makes a
          // second node. Agreeing sightings must agree on the size too.
          if ((o.position_world - apple.position_world).norm() <= config_.detector.confirm_distance_m &&
              std::abs(o.diameter_m - apple.diameter_m) <= config_.detector.confirm_diameter_m) {
            ++views;
            break;
          }
        }
      }
      if (views >= config_.detector.scan_min_views) {
        confirmed.push_back(apple);
      } else {
        ++unconfirmed;
      }
    }
    frame.apples = std::move(confirmed);
    apples += publishAtViewpoint(frame);
  }
  SkillOutcome o;
  o.result = SkillResult::kSucceeded;
  o.reached_location = tcpNow();
  o.reason = std::to_string(observed) + "/" + std::to_string(total) + " viewpoints, " +
             std::to_string(apples) + " apple observation(s)" +
             (unconfirmed > 0 ? ", " + std::to_string(unconfirmed) + " seen from fewer than " +
                                    std::to_string(config_.detector.scan_min_views) + " viewpoints left out"
                              : "") +
             (skipped.empty() ? "" : "; skipped: " + skipped);
  if (const auto g = driver_.gripper()) o.holding_apple = g->holding;
  return o;
}

ArmSkills::Motion ArmSkills::fromWherePlaceLeft(const Eigen::Vector3d& waypoint, const std::optional<Eigen::Vector3d>& target,
                                                const std::string& what) {
  Motion refused;
  if (!way_back_owed_ || way_back_owed_->points.empty() || (currentJoints() - owed_at_).cwiseAbs().maxCoeff() > 0.02) {
    refused.reason = "not standing where a PLACE left the arm";
    return refused;
  }
  // The goal as the leg from the end of the way back would have it: looked at from there, the
  // solution nearest the joints it would have stood with (another wrist branch would leave the
  // approach that follows a different arm).
  const core::JointVector6 end = way_back_owed_->points.back();
  const Eigen::Isometry3d there = poses_.worldTTcp(end);
  Eigen::Isometry3d goal = there;
  goal.translation() = waypoint;
  if (target) goal = lookAtPose(waypoint, *target, there.linear());
  updateOtherArm();
  updateWoodObstacles();
  const core::JointVector6 here = currentJoints();
  const Eigen::Isometry3d base_T_world = config_.world_T_base.inverse(Eigen::Isometry);
  for (const double roll : kToolRolls) {
    for (const core::JointVector6& q : planner_.ik().solveNear(base_T_world * turnedAboutToolAxis(goal, roll), end)) {
      if (checker_.check(q) != planning::StateValidity::kValid) continue;
      if (!checker_.checkMotion(here, q).valid) break;
      // Named so in the motion timings: the straight move from the bin or the fold, not by way
      // of the node.
      Motion m = moveToJoints(q, (owed_to_fold_ ? "from the bin to " : "from the fold to ") + what,
                              planning::PathSearch::kStraightOnly);
      if (m.ok || m.planned || m.aborted) {  // it moved: the way back starts nowhere now
        way_back_owed_.reset();
        owed_to_fold_.reset();
      }
      return m;
    }
  }
  refused.reason = std::string("no straight move from the ") + (owed_to_fold_ ? "bin" : "fold") + " the checker passes";
  return refused;
}

SkillOutcome ArmSkills::moveAlong(const ArmTask& task) {
  if (task.waypoints.empty()) return fail("MOVE_ALONG_WAYPOINTS needs at least one waypoint");
  for (std::size_t i = 0; i < task.waypoints.size(); ++i) {
    const std::string what = "waypoint " + std::to_string(i + 1) + "/" + std::to_string(task.waypoints.size()) + " " +
                             fmt(task.waypoints[i]);
    Motion m;
    if (i == 0 && way_back_owed_) {
      // One move from the fold (or the bin) instead of two (into the node, on from it) when it
      // is free.
      m = fromWherePlaceLeft(task.waypoints[0], task.target, what);
      if (!m.ok && !m.planned && !m.aborted) {
        if (const Motion in = payWayBack(); !in.ok) return in.aborted ? aborted(in.reason) : fail(in.reason);
      }
    }
    const Eigen::Isometry3d now = poses_.worldTTcp(currentJoints());
    Eigen::Isometry3d goal = now;
    goal.translation() = task.waypoints[i];
    if (task.target) goal = lookAtPose(task.waypoints[i], *task.target, now.linear());
    if (!m.ok && !m.planned && !m.aborted) m = moveToPose(goal, what);
    if (!m.ok && !m.aborted && !m.planned) {
      std::vector<Eigen::Isometry3d> alternatives;
      if (task.target) {
        // Looking at the apple from a waypoint on the far side of the shoulder can ask the wrist
        // for the impossible (In-Image paths start wherever the Grasp arm was). Half-way to the
        // look, then the tool as it is: the last waypoint's look is what the approach needs, and
        // the approach re-aims from wherever it starts.
        Eigen::Isometry3d half = goal;
        half.linear() =
            Eigen::Quaterniond(now.linear()).slerp(0.5, Eigen::Quaterniond(goal.linear())).toRotationMatrix();
        Eigen::Isometry3d kept = now;
        kept.translation() = task.waypoints[i];
        alternatives = {half, kept};
      } else {
        // A move with no apple to look at (the coordinator's recovery to a green node) keeps the
        // tool as it is, which fails when the arm stands somewhere else entirely (after a restart
        // it may be over the bin). Face the tool outwards, away from the shoulder, level: the way
        // the arm looked when it stood at its green nodes.
        Eigen::Vector3d outward = task.waypoints[i] - config_.world_T_base.translation();
        outward.z() = 0.0;
        if (outward.norm() > 1e-6) {
          alternatives.push_back(
              lookAtPose(task.waypoints[i], task.waypoints[i] + outward.normalized(), now.linear()));
        }
      }
      for (const Eigen::Isometry3d& alternative : alternatives) {
        Motion retry = moveToPose(alternative, what);
        if (retry.ok || retry.aborted || retry.planned) {
          m = std::move(retry);
          break;
        }
      }
      // A green node is a place the arm has stood: the joints it stood there with reach it,
      // whatever the look (a corner of the reach has IK for one orientation only).
      if (!m.ok && !m.aborted && !m.planned) {
        for (const VisitedNode& before : visitsAt(task.waypoints[i])) {
          Motion retry = moveToJoints(before.joints, what + " (joints it stood there with)");
          if (retry.ok || retry.aborted || retry.planned) {
            m = std::move(retry);
            break;
          }
        }
      }
    }
    if (m.aborted) return aborted(m.reason);
    if (!m.ok) return fail(m.reason);
    std::string reason;
    std::optional<PerceivedFrame> frame = stillFrame(reason);
    if (!frame) {
      if (abort_.load()) return aborted(what + ": " + reason);
      // The coordinator still needs the green node of a waypoint reached; report it without apples.
      PerceivedFrame empty;
      empty.stamp_s = driver_.now();
      empty.joints = currentJoints();
      empty.world_T_camera = poses_.worldTCamera(empty.joints);
      frame = empty;
    }
    publishAtViewpoint(*frame);
  }
  SkillOutcome o;
  o.result = SkillResult::kSucceeded;
  o.reached_location = tcpNow();
  o.reason = "reached " + fmt(o.reached_location.value_or(Eigen::Vector3d::Zero()));
  if (const auto g = driver_.gripper()) o.holding_apple = g->holding;
  return o;
}

SkillOutcome ArmSkills::approachAndGrasp(const ArmTask& task) {
  if (!task.target) return fail("APPROACH_AND_GRASP needs a target");
  // The neighbours' cores are this approach's obstacles only.
  struct CoresCleared {
    ArmSkills& skills;
    ~CoresCleared() { skills.clearNeighbourCores(); }
  } cores_cleared{*this};
  extendTrail(currentJoints());
  approach_began_ = trail_.size();
  held_centre_.reset();
  held_radius_m_ = 0.0;
  SkillOutcome o = sealOnTheApple(task);
  const std::optional<GripperReading> grip = driver_.gripper();
  if (o.result != SkillResult::kFailed || (grip && grip->holding) || approach_began_ == 0 || approach_began_ > trail_.size()) {
    return o;
  }
  // A failed approach leaves the cup in the canopy, and the next command planned its first move
  // from there: orchard_row seed 12 at b987814, a MOVE_ALONG's first leg was a 4.3 s detour
  // planned among the branches, and the wrist links knocked three apples off on it. Out the way
  // the cup came in first, as PLACE leaves (the neighbours' cores still obstacles); the reason
  // stays the approach's, which the coordinator reads.
  // An approach that only looked again from its node, the wrist turned (the look the node had
  // before), is not in the tree: walking back from that cost 2-3 s for nothing (orchard_row seed
  // 13 at 674f24b, three approaches that found no apple).
  const core::JointVector6 node = trail_[approach_began_ - 1];
  constexpr double kLeftTheNodeM = 0.02;
  if ((poses_.worldTTcp(node).translation() - poses_.worldTTcp(currentJoints()).translation()).norm() < kLeftTheNodeM) return o;
  const std::vector<core::JointVector6> trail = trail_;  // the moves out extend trail_
  carveApproachTrail(trail);
  const WayOut out = outTheWayTheCupCameIn(trail);
  timings_ += (timings_.empty() ? "" : "; ") +
              std::string(out.at_node  ? "after the failed approach, back at the node it began from"
                          : out.aborted ? "after the failed approach, leaving the tree aborted: " + out.reason
                                        : "after the failed approach, not back at its node (" +
                                              std::to_string(out.retraced.size()) + " trail point(s) out): " + out.refused);
  return o;
}

SkillOutcome ArmSkills::sealOnTheApple(const ArmTask& task) {
  std::string reason;
  std::optional<PerceivedFrame> frame = stillFrame(reason);
  if (!frame) return abort_.load() ? aborted(reason) : fail("approach: " + reason);
  const LocatedApple* seen = nearestTo(*frame, *task.target);
  std::string relooked;
  if (seen == nullptr) {
    // The node saw the apple before, perhaps with the wrist turned otherwise (a scan view looks
    // straight at the wall, a traversal ends looking at the apple): look again as it looked then.
    const core::JointVector6 here = currentJoints();
    for (const VisitedNode& before : visitsAt(poses_.worldTTcp(here).translation())) {
      if ((before.joints - here).cwiseAbs().maxCoeff() <= kSameLookRad) continue;
      const Motion back = moveToJoints(before.joints, "the look this node had before");
      if (back.aborted) return aborted(back.reason);
      if (!back.ok) continue;
      frame = stillFrame(reason);
      if (!frame) return abort_.load() ? aborted(reason) : fail("approach: " + reason);
      seen = nearestTo(*frame, *task.target);
      relooked = ", looked again as the node looked before";
      break;
    }
  }
  // Leaves across the fruit leave depth that fits no apple: the detector boxes it, the pinhole
  // range of the part it sees is a guess. The graph's place for it, fused over earlier looks, is
  // better (orchard_row seed 12: 7 approaches marked hanging apples empty this way, 0-2 cm from the
  // node, the box right there). The cup pushes through leaves.
  const LocatedApple* hidden = seen == nullptr ? hiddenAt(*frame, *task.target) : nullptr;
  if (seen == nullptr && hidden == nullptr) {
    SkillOutcome o = fail("approach: no apple detected within " + std::to_string(config_.grasp.target_gate_m) +
                          " m of the target " + fmt(*task.target) + " (" + std::to_string(frame->apples.size()) +
                          " detection(s) in view" + relooked + ")");
    o.target_absent = true;
    return o;
  }
  if (seen == nullptr) relooked += ", partly hidden: approached where the graph has it";
  setNeighbourCores(*frame, seen != nullptr ? seen : hidden);
  Eigen::Vector3d centre = seen != nullptr ? seen->position_world : *task.target;
  double radius = 0.5 * (task.target_diameter_m > 0.0 ? task.target_diameter_m
                                                       : (seen != nullptr ? seen : hidden)->diameter_m);
  // How the last look placed the apple, and from how far.
  bool by_pinhole = seen == nullptr || seen->method == perception::LocalizationMethod::kPinhole;
  double look_range = (centre - frame->world_T_camera.translation()).norm();
  // Approach along the camera's line of sight: the side of the apple the camera sees is free.
  // At the end of an In-Image path the camera (8.5 cm off the tool axis) may look at the apple
  // from a side the arm cannot reach round; the line from the cup, which the path brought here
  // through free space, and the line from the shoulder come next.
  const Eigen::Isometry3d tcp_now = poses_.worldTTcp(currentJoints());
  const Eigen::Vector3d shoulder = config_.world_T_base * Eigen::Vector3d(0.0, 0.0, kUr5ShoulderHeightM);
  std::vector<Eigen::Vector3d> axes{(centre - frame->world_T_camera.translation()).normalized()};
  if ((centre - tcp_now.translation()).norm() > radius) axes.push_back((centre - tcp_now.translation()).normalized());
  const Eigen::Vector3d straight = (centre - shoulder).normalized();
  axes.push_back(straight);
  // Then oblique approaches round the shoulder's line, as a harvester comes in beside a branch
  // (the simulator's "reachable" tries the same four tilts, 0.35 rad-ish, for its cup corridor).
  for (const Eigen::Vector3d& tilt : {Eigen::Vector3d(0, 0, 0.35), Eigen::Vector3d(0, 0, -0.35),
                                      Eigen::Vector3d(0, 0.35, 0), Eigen::Vector3d(0, -0.35, 0)}) {
    axes.push_back((straight + tilt).normalized());
  }
  // Last, the diagonals of those tilts and a ring twice as far off (~35 degrees): the simulator
  // counts an apple reachable when the cup's corridor alone is free, while the arm also needs its
  // camera (8.5 cm off the tool axis), wrist and forearm clear of the mapped wood, and a branch
  // beside the apple often leaves a gap only further round.
  // Only a line free all along is taken on one of them: the fallbacks below plan to every axis
  // whose ends are free, and each failed search there costs seconds.
  std::vector<Eigen::Vector3d> wide_axes;
  for (const Eigen::Vector3d& tilt : {Eigen::Vector3d(0, 0.25, 0.25), Eigen::Vector3d(0, -0.25, 0.25),
                                      Eigen::Vector3d(0, 0.25, -0.25), Eigen::Vector3d(0, -0.25, -0.25),
                                      Eigen::Vector3d(0, 0, 0.7), Eigen::Vector3d(0, 0, -0.7),
                                      Eigen::Vector3d(0, 0.7, 0), Eigen::Vector3d(0, -0.7, 0)}) {
    wide_axes.push_back((straight + tilt).normalized());
  }
  Eigen::Vector3d axis = axes.front();
  Eigen::Matrix3d reference = tcp_now.linear();
  // A line is worth moving along only when the cup can keep to it from the pre-grasp pose to
  // the skin, its wrist turned as it arrives: the checks at its ends alone, each with any turn
  // of the wrist, passed lines that the feel for the skin then found blocked a few centimetres
  // in (orchard_row seeds 11-15: 8 of 11 seals missed, the cup stopped 5-11 cm from the apple's
  // centre, mostly the camera, 8.5 cm off the tool axis, in mapped wood). So every axis is tried
  // with each turn of the wrist, on the arm's own IK branch from the pre-grasp pose to where the
  // feel ends (line_is_free below). Axes within 5 degrees of one already listed add nothing.
  struct ApproachLine {
    Eigen::Vector3d axis;
    double roll = 0.0;  // of the wrist about the axis, from the pose nearest the arm's now
    double standoff_m = 0.0;  // of the pre-grasp pose from the skin
    std::size_t candidate = 0;  // its axis's index in the candidates tried
  };
  std::vector<ApproachLine> open_lines;
  std::string line_note;
  {
    updateOtherArm();
    updateWoodObstacles();
    // The near axes, then the wide ones, each unless within 5 degrees of one listed before.
    std::vector<Eigen::Vector3d> candidates;
    const auto add_distinct = [&candidates](const std::vector<Eigen::Vector3d>& from) {
      for (const Eigen::Vector3d& a : from) {
        if (std::any_of(candidates.begin(), candidates.end(), [&](const Eigen::Vector3d& d) { return a.dot(d) > std::cos(5.0 * kPi / 180.0); })) continue;
        candidates.push_back(a);
      }
    };
    add_distinct(axes);
    std::vector<Eigen::Vector3d> distinct = candidates;  // the fallbacks' axes: the near ones only
    add_distinct(wide_axes);
    const auto along = [&](const Eigen::Vector3d& a, double roll, double from_skin) {
      return turnedAboutToolAxis(lookAtPose(centre - a * (radius + from_skin), centre, reference), roll);
    };
    // A line the cup was stopped on before, for this apple, by something no map shows stops it
    // again (orchard_row seed 12: two feels for apple 3's skin blocked 4 s in at the same place,
    // a twig the camera had not mapped): every other line first.
    const auto blocked_before = [&](const Eigen::Vector3d& a) {
      return std::any_of(blocked_lines_.begin(), blocked_lines_.end(), [&](const BlockedLine& b) {
        return (b.centre - centre).norm() < kSameAppleM && b.axis.dot(a) > std::cos(10.0 * kPi / 180.0);
      });
    };
    std::stable_partition(distinct.begin(), distinct.end(), [&](const Eigen::Vector3d& a) { return !blocked_before(a); });
    std::stable_partition(candidates.begin(), candidates.end(), [&](const Eigen::Vector3d& a) { return !blocked_before(a); });
    const auto blocked_axes = static_cast<std::size_t>(std::count_if(candidates.begin(), candidates.end(), blocked_before));
    if (blocked_axes > 0) {
      timings_ += (timings_.empty() ? "" : "; ") + std::to_string(blocked_axes) + " axis/axes blocked before on this apple tried last";
    }
    // Half the standoff only when no line is free at the whole of it: the pre-grasp pose is
    // where the servo looks again from, but nearer the apple it lies inside the clearance the
    // wood map keeps round the target, and less far out along a tilted axis. orchard_row seeds
    // 11-15 at b987814 / f5fee21: 12 reachable apples were given up with no approach pose, most
    // of them refused at the pre-grasp pose (no IK at the edge of the reach, or links in mapped
    // wood) where the sim's truth found the grasp pose free.
    const double standoffs[] = {config_.grasp.standoff_m, 0.5 * config_.grasp.standoff_m};
    // The line as the arm will follow it: at the pre-grasp pose the first free IK solution
    // nearest the joints now (what the pre-grasp plan takes), then every 2 cm on to where the
    // feel for the skin ends, `seal_search_m` past it, the solution nearest the last one, which
    // must be free itself (the line moves go through IK points nearest the last, `alongLine`,
    // and cannot change elbow or wrist on the way). A free solution of any branch at four
    // points had passed lines whose feel was then refused 1-2 cm in, the upper arm in mapped
    // wood (orchard_row seeds 11-15 at 567b4d1: 5 of 6 feels along the line failed so).
    const Eigen::Isometry3d base_T_world = config_.world_T_base.inverse(Eigen::Isometry);
    const core::JointVector6 joints_now = currentJoints();
    const auto line_is_free = [&](const Eigen::Vector3d& a, double roll, double standoff) {
      std::optional<core::JointVector6> q = firstFreeSolution(along(a, roll, standoff), joints_now);
      if (!q) return false;
      constexpr double kLineCheckStepM = 0.02;
      constexpr double kBranchJumpRad = 0.5;  // more between 2 cm points is another branch
      const double deepest = -config_.grasp.seal_search_m;
      const int steps = std::max(3, static_cast<int>(std::ceil((standoff - deepest) / kLineCheckStepM)));
      for (int i = 1; i <= steps; ++i) {
        const double from_skin = standoff - (standoff - deepest) * i / steps;
        const std::optional<core::JointVector6> next = planner_.ik().nearest(base_T_world * along(a, roll, from_skin), *q);
        if (!next || (*next - *q).cwiseAbs().maxCoeff() > kBranchJumpRad ||
            checker_.check(*next) != planning::StateValidity::kValid) {
          return false;
        }
        q = next;
      }
      return true;
    };
    for (const double standoff : standoffs) {
      for (std::size_t k = 0; k < candidates.size(); ++k) {
        for (const double roll : kToolRolls) {
          if (!line_is_free(candidates[k], roll, standoff)) continue;
          open_lines.push_back({candidates[k], roll, standoff, k});
        }
      }
      if (!open_lines.empty() || !(config_.grasp.standoff_m > 0.0)) break;
    }
    const bool some_line_free = !open_lines.empty();
    // None free all along: the ends alone, then every axis, so that the refusal the coordinator
    // hears is the planner's own.
    if (open_lines.empty()) {
      for (const Eigen::Vector3d& a : distinct) {
        if (poseHasFreeSolution(along(a, 0.0, config_.grasp.standoff_m)) && poseHasFreeSolution(along(a, 0.0, config_.grasp.contact_offset_m))) {
          open_lines.push_back({a, 0.0, config_.grasp.standoff_m});
        }
      }
      line_note = "no line to the skin free all along";
    }
    if (open_lines.empty()) {
      for (const Eigen::Vector3d& a : distinct) open_lines.push_back({a, 0.0, config_.grasp.standoff_m});
    }
    // The wood within target_clearance_m of the apple is no obstacle of the line's checks (the
    // approach must come near its stem and branch), so a line can run the cup in along a twig:
    // held, the apple was then pressed against that twig on every pull (orchard_row seed 13,
    // apple 37, four runs: the mapped twig 6 cm from the centre, 10 degrees off the pull, the
    // gripper_link touching it on the contact move, the seal lost at 53 N). Lines whose cup keeps
    // off the mapped wood there go first, in their order; then the rest, farthest from it first.
    if (some_line_free && wood_map_ && wood_map_->map().size() > 0 && wood_target_) {
      constexpr double kGripperRadiusM = 0.04;  // gripper_link's collision cylinder (models/ur5/ur5.urdf)
      const double reach = config_.wood_map.target_clearance_m + wood_map_->config().voxel_size_m;
      const double beside = kGripperRadiusM + 0.5 * wood_map_->config().voxel_size_m;
      std::vector<Eigen::Vector3d> near_wood;
      for (const Eigen::Vector3d& v : wood_map_->map().voxelCentres()) {
        if ((v - centre).norm() <= reach) near_wood.push_back(v - centre);
      }
      // How far the cup's cylinder, from the apple out along the line, keeps off that wood.
      const auto cup_clearance = [&](const ApproachLine& line) {
        double gap = std::numeric_limits<double>::infinity();
        for (const Eigen::Vector3d& v : near_wood) {
          const double out = -v.dot(line.axis);  // along the line, from the centre out to the cup's side
          if (out > 0.0) gap = std::min(gap, (v + out * line.axis).norm() - beside);
        }
        return gap;
      };
      std::vector<std::pair<double, ApproachLine>> ranked;
      for (const ApproachLine& line : open_lines) ranked.emplace_back(cup_clearance(line), line);
      std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
        const bool a_off = a.first >= 0.0;
        const bool b_off = b.first >= 0.0;
        if (a_off != b_off) return a_off;
        return a_off ? false : a.first > b.first;
      });
      const auto meeting = static_cast<std::size_t>(
          std::count_if(ranked.begin(), ranked.end(), [](const auto& r) { return r.first < 0.0; }));
      if (meeting > 0 && (ranked.front().second.candidate != open_lines.front().candidate ||
                          ranked.front().second.roll != open_lines.front().roll)) {
        timings_ += (timings_.empty() ? "" : "; ") + std::to_string(meeting) + " of " + std::to_string(open_lines.size()) +
                    " free line(s) run the cup into the mapped wood by the apple: " +
                    (ranked.front().first >= 0.0 ? "one clear of it first"
                                                 : "the one least into it (" + std::to_string(std::lround(-ranked.front().first * 1000.0)) + " mm) first");
      }
      for (std::size_t k = 0; k < ranked.size(); ++k) open_lines[k] = ranked[k].second;
    }
    if (const ApproachLine* first = some_line_free ? &open_lines.front() : nullptr;
        first != nullptr && (first->candidate > 0 || first->roll != 0.0 || first->standoff_m != standoffs[0])) {
      line_note = "approached along axis " + std::to_string(first->candidate + 1) + "/" + std::to_string(candidates.size()) +
                  " (wrist turned " + std::to_string(std::lround(first->roll * 180.0 / kPi)) + " deg" +
                  (first->standoff_m != standoffs[0] ? ", pre-grasp " + std::to_string(std::lround(first->standoff_m * 100.0)) + " cm from the skin" : "") +
                  "): the first whose line to the skin is free";
    }
  }
  if (!line_note.empty()) timings_ += (timings_.empty() ? "" : "; ") + line_note;
  double standoff = config_.grasp.standoff_m;
  for (int iteration = 0; iteration <= config_.grasp.servo_iterations; ++iteration) {
    Motion m;
    Eigen::Isometry3d pre;
    // The way to the pre-grasp pose keeps out of the neighbours whole: planned round their
    // cores alone it swung the cup or the camera through their outer half, and they fell
    // (orchard_row seeds 12-15 at 0f49023-8e7f075: 9 of the 43 apples lost in 12 runs went on
    // pre-grasp moves, by gripper_link or camera_link, 52-1770 N). Every line so first; then
    // round their cores on the lines they may have refused. The line in to the skin keeps out
    // of the cores only: it must come near them. So does the servo's re-aim from the pre-grasp
    // pose, millimetres: kept out of them whole it was refused straight and planned as a 7.7 s
    // detour, with 10.6 s of planning (orchard_row seed 14 at c886f58).
    const std::size_t lines = iteration == 0 ? open_lines.size() : 1;
    const bool whole_first = iteration == 0 && keepsNeighboursWhole();
    std::vector<bool> retry(lines, !whole_first);
    std::string whole_refusal;
    // On the way to the first pre-grasp pose the apple itself is an obstacle too: that pose can
    // lie on another side of it than the arm (a line that keeps the cup off the wood by the apple
    // goes first, and an In-Image path may end beside the apple). The servo's re-aims from there
    // are millimetres, on the line's side.
    if (iteration == 0) {
      // No smaller than a large apple: a partly hidden last look measures it small (hil
      // kill_coordinator and kill_grasp_arm: B 5.6 cm across against ~8 cm, knocked off at
      // 140 N by gripper_link on this move). The pre-grasp pose lies 8 cm beyond the skin.
      pre_grasp_target_ = planning::ObstacleSphere{centre, std::max(radius, kUnknownAppleRadiusM), "the apple approached at " + fmt(centre)};
      ++neighbour_revision_;
    }
    for (int pass = whole_first ? 0 : 1; pass < 2; ++pass) {
      for (std::size_t a = 0; a < lines; ++a) {
        if (pass == 1 && !retry[a]) continue;
        if (iteration == 0) {
          axis = open_lines[a].axis;
          standoff = open_lines[a].standoff_m;
        }
        pre = lookAtPose(centre - axis * (radius + standoff), centre, reference);
        if (iteration == 0) pre = turnedAboutToolAxis(pre, open_lines[a].roll);
        const std::string what = std::string(pass == 1 && whole_first ? "pre-grasp round the neighbours' cores " : "pre-grasp ") +
                                 fmt(pre.translation());
        m = preGraspMove(pre, what, pass == 0);
        if (m.ok || m.aborted || m.planned) break;
        if (pass == 0 && refusedForTheNeighbours(m)) {
          retry[a] = true;
          if (whole_refusal.empty()) whole_refusal = m.reason;
        }
      }
      if (m.ok || m.aborted || m.planned || whole_refusal.empty()) break;
      if (pass == 0) {
        timings_ += (timings_.empty() ? "" : "; ") + std::string("pre-grasp round the neighbours whole refused on every line (first: ") +
                    whole_refusal + ")";
      }
    }
    if (pre_grasp_target_) {
      pre_grasp_target_.reset();
      ++neighbour_revision_;
    }
    if (m.aborted) return aborted(m.reason);
    if (!m.ok) return fail(m.reason);
    reference = pre.linear();
    if (iteration == config_.grasp.servo_iterations) break;
    // Visual servo: re-localize the target on the live frame from here, re-aim while it moves.
    const std::optional<PerceivedFrame> live = stillFrame(reason);
    if (!live) return abort_.load() ? aborted(reason) : fail("approach: " + reason);
    const LocatedApple* again = nearestTo(*live, centre);
    if (again == nullptr && hiddenAt(*live, centre) != nullptr) {
      // Still boxed where it was, still without a depth fit: keep the aim, feel for the skin.
      by_pinhole = true;
      look_range = (centre - live->world_T_camera.translation()).norm();
      break;
    }
    if (again == nullptr) {
      // The look this approach began with saw the apple; 8 cm from its skin one leaf between
      // camera and fruit hides all of it, and that is no proof it is gone (orchard_row seeds
      // 11-15: 3 hanging apples were marked empty this way). Keep the aim and feel for the skin:
      // if nothing is there the cup seals on nothing and the pick fails, without losing the node.
      by_pinhole = true;
      look_range = (centre - live->world_T_camera.translation()).norm();
      relooked += ", out of sight at the pre-grasp pose: kept the aim";
      break;
    }
    if (again->method == perception::LocalizationMethod::kDepth && config_.grasp.min_apple_diameter_m > 0.0 &&
        again->diameter_m < config_.grasp.min_apple_diameter_m) {
      SkillOutcome o = fail("approach: the target at " + fmt(again->position_world) + " measures " +
                            std::to_string(again->diameter_m) + " m across by depth from the pre-grasp pose, under "
                            "grasp.min_apple_diameter_m (" + std::to_string(config_.grasp.min_apple_diameter_m) +
                            " m): not an apple");
      o.target_absent = true;
      return o;
    }
    setNeighbourCores(*live, again, true);
    if (again->method == perception::LocalizationMethod::kPinhole) {
      // From the pre-grasp pose the camera, 8.5 cm off the tool axis, sees the gripper's own
      // tube across the apple's far side (sim/tools/pregrasp_view.py: paper_two_apples' A in two
      // boxes, placed 8-11 cm too deep by the pinhole model, 1.2 cm off from 16 cm), and leaves
      // cut boxes too: a box smaller than the apple puts the pinhole range deep, its middle
      // aside. hil camera_faults (every apple's depth holed) failed 1 run in 6 so: apple B
      // placed 7-11 cm deeper and 5 cm aside, twice, the cup met it 0.66-0.73 rad off its centre
      // and knocked it off. A placement nearer than the aim is taken (the cup feels forward).
      const planning::RayOffset o = offsetAlongCameraRay(*live, *again, centre);
      if (o.along > std::max(kPinholeDeeperFloorM, kPinholeDeeperShare * o.range)) {
        by_pinhole = true;
        look_range = (centre - live->world_T_camera.translation()).norm();
        relooked += ", the pre-grasp look's pinhole range " + std::to_string(std::lround(o.along * 100.0)) +
                    " cm deeper: kept the aim";
        break;
      }
    }
    const double moved = (again->position_world - centre).norm();
    centre = again->position_world;
    by_pinhole = again->method == perception::LocalizationMethod::kPinhole;
    look_range = (centre - live->world_T_camera.translation()).norm();
    if (task.target_diameter_m <= 0.0) radius = 0.5 * again->diameter_m;
    if (moved < config_.grasp.servo_converged_m) break;
  }
  // An apple the pinhole model placed is felt for from before its located surface: its range is
  // the uncertain part (kPinholeRangeShare), and a cup that starts behind the skin pushes the
  // apple away instead of sealing.
  const double before = by_pinhole && config_.grasp.seal_search_m > 0.0
                            ? std::clamp(kPinholeRangeShare * look_range, 0.01, 0.1)
                            : 0.0;
  Eigen::Isometry3d contact =
      lookAtPose(centre - axis * (radius + config_.grasp.contact_offset_m + before), centre, reference);
  const auto note_blocked = [&](const Motion& mv) {
    if (!mv.blocked) return;
    constexpr std::size_t kBlockedLinesKept = 64;
    if (blocked_lines_.size() >= kBlockedLinesKept) blocked_lines_.erase(blocked_lines_.begin());
    blocked_lines_.push_back({centre, axis});
  };
  // The contact pose is a few centimetres along the line from the pre-grasp pose: straight, or
  // along the line where the straight joint move bows off it, and a capped search only then.
  // orchard_row seeds 11-15 at b987814: 38 contact moves went round by RRT-Connect (1-5.7 s of
  // motion, up to 4 s of planning, all but one ending in a seal), and 11 searched the whole 5000
  // iterations (~9.5 s each) and found nothing.
  constexpr std::uint32_t kContactRrtIterations = 2500;
  const std::string touch_what = "contact " + fmt(contact.translation());
  Motion touch = lineMove(contact, touch_what);
  if (!touch.ok && !touch.planned && !touch.aborted) {
    touch = moveToPose(contact, touch_what, planning::PathSearch::kStraightOrRrt, kContactRrtIterations);
  }
  if (touch.aborted) return aborted(touch.reason);
  if (!touch.ok) {
    note_blocked(touch);
    return fail(touch.reason);
  }
  driver_.setVacuum(true);
  // Started short of the skin on purpose, or about to feel for it: no point waiting the full
  // seal time here (a cup that touches seals within tenths of a second).
  double seal_began = driver_.now();
  std::optional<bool> sealed =
      waitForGripper(driver_, abort_, true, before + config_.grasp.seal_search_m > 0.0 ? std::min(0.5, config_.grasp.grip_timeout_s)
                                                                                   : config_.grasp.grip_timeout_s);
  noteWait("seal wait", seal_began);
  // Feeling for the skin: the range of an apple placed by the pinhole model alone is centimetres
  // off, the direction much less; a vacuum cup seals once it touches, so creep along the axis:
  // one slow move that stops at the seal (the 1 cm steps, each planned, settled and waited on,
  // took ~1 s per centimetre: 12 s where an apple had been pushed away), steps where it is refused.
  std::string crept;
  auto describeCrept = [&](double advanced) {
    const long past_cm = std::lround((advanced - before) * 100.0);
    crept = ", " + std::to_string(std::labs(past_cm)) + " cm " + (past_cm < 0 ? "before" : "past") +
            " the located surface" + (before > 0.0 ? " (range by the pinhole model)" : "");
  };
  double advanced_first = 0.01;
  if (sealed == false && before + config_.grasp.seal_search_m > 0.0) {
    Eigen::Isometry3d deepest = contact;
    deepest.translation() += axis * (before + config_.grasp.seal_search_m);
    const auto has_seal = [&] {
      const auto g = driver_.gripper();
      return g && g->holding;
    };
    const Motion feel = guardedMove(deepest, config_.grasp.feel_speed_m_s, has_seal, "feeling for the skin " + fmt(deepest.translation()));
    if (feel.aborted) return aborted(feel.reason);
    if (feel.planned && !feel.ok) {
      note_blocked(feel);
      driver_.setVacuum(false);
      return fail(feel.reason);
    }
    // Refused (on orchard_row seed 12 one such feel was, and 13 steps then went through): the
    // log says why, for the next look at it.
    if (!feel.planned) timings_ += (timings_.empty() ? "" : "; ") + feel.reason + ", felt for in 1 cm steps";
    if (feel.ok) {
      const Eigen::Isometry3d reached = poses_.worldTTcp(currentJoints());
      const double advanced = (reached.translation() - contact.translation()).dot(axis);
      contact = reached;
      seal_began = driver_.now();
      sealed = waitForGripper(driver_, abort_, true, has_seal() ? 0.0 : std::min(0.5, config_.grasp.grip_timeout_s));
      noteWait("seal wait", seal_began);
      describeCrept(advanced);
      advanced_first = before + config_.grasp.seal_search_m + 1.0;  // searched: no steps
    }
  }
  for (double advanced = advanced_first; sealed == false && advanced <= before + config_.grasp.seal_search_m + 1e-9;
       advanced += 0.01) {
    Eigen::Isometry3d deeper = contact;
    deeper.translation() += axis * 0.01;
    const Motion step = moveToPose(deeper, "creep " + fmt(deeper.translation()));
    if (step.aborted) return aborted(step.reason);
    if (!step.ok) {
      note_blocked(step);
      break;
    }
    contact = deeper;
    describeCrept(advanced);
    seal_began = driver_.now();
    sealed = waitForGripper(driver_, abort_, true, std::min(0.5, config_.grasp.grip_timeout_s));
    noteWait("seal wait", seal_began);
  }
  if (!sealed) return aborted("approach: aborted while sealing");
  const bool holding = *sealed;
  if (!holding) {
    driver_.setVacuum(false);
    return fail("grasp: the cup did not seal within " + std::to_string(config_.grasp.grip_timeout_s) +
                " s at " + fmt(contact.translation()) + " (apple centre " + fmt(centre) + ")");
  }
  // Back along the approach, tilted down first (pullDirections); near the edge of the reach (an
  // apple reached by an In-Image path) that may have no IK, so shorter pulls and the pull towards
  // the shoulder follow: the stem breaks within a few centimetres of travel.
  // The apple on the cup is as wide as the gripper and sweeps the tube behind it; the wood
  // within target_clearance_m of it, which the approach may brush, is what it meets: every seal
  // lost on orchard_row (seeds 11-12 at 91d34cd) was the held apple pressed against a branch, 4 of
  // 7 while pulling back. Of the straight pull and pulls tilted 30 degrees off it (the tool kept
  // as it is), the first whose path keeps the apple clear of the mapped wood and of the apples
  // beside it (whole, as their cores are to the links) goes first.
  std::vector<planning::ObstacleSphere> neighbours = neighbour_cores_;
  for (planning::ObstacleSphere& n : neighbours) n.radius /= config_.grasp.neighbour_core_share;
  const std::vector<Pull> ways_off = pulls(-axis, centre, radius, config_.grasp.pull_back_m, neighbours);
  const Eigen::Vector3d towards_shoulder = (shoulder - contact.translation()).normalized();
  // Straight joint moves first, every pull of them; a detour only when none is free: the apple
  // is no part of the arm's check here, and a detour swings it through what the arm went round
  // (hil_camera_faults at af53474: apple B's seal gave way 0.4 s into a 2.1 s planned pull,
  // pressed against a branch).
  Motion pull;
  int refused = 0;
  for (const planning::PathSearch search : {planning::PathSearch::kStraightOnly, planning::PathSearch::kStraightOrRrt}) {
    for (const double distance : {config_.grasp.pull_back_m, 0.66 * config_.grasp.pull_back_m, 0.4 * config_.grasp.pull_back_m}) {
      for (const Pull& way : ways_off) {
        Eigen::Isometry3d back = contact;
        back.translation() += way.direction * distance;
        // Which pull, and how clear the wood map says it is: what a seal lost on it is read by.
        const long mm = std::isfinite(way.clearance_m) ? std::lround(way.clearance_m * 1000.0) : 0;
        const std::string clear = !std::isfinite(way.clearance_m) ? "nothing mapped ahead"
                                  : mm >= 0                       ? std::to_string(mm) + " mm clear"
                                                                  : std::to_string(-mm) + " mm into what is mapped";
        const std::string what = "pull back " + way.name + " " + std::to_string(static_cast<int>(std::lround(distance * 100.0))) +
                                 " cm, " + clear + (refused > 0 ? ", after " + std::to_string(refused) + " refused" : "") + " " +
                                 fmt(back.translation());
        // On the line itself first: the clearance above is the line's.
        pull = search == planning::PathSearch::kStraightOnly ? lineMove(back, what) : moveToPose(back, what, search);
        if (pull.ok || pull.aborted || pull.planned) break;
        ++refused;
      }
      if (pull.ok || pull.aborted || pull.planned) break;
      const Eigen::Isometry3d back = lookAtPose(contact.translation() + towards_shoulder * distance, centre, reference);
      const std::string what = "pull back towards the shoulder " + std::to_string(static_cast<int>(std::lround(distance * 100.0))) +
                               " cm, after " + std::to_string(refused) + " refused " + fmt(back.translation());
      pull = search == planning::PathSearch::kStraightOnly ? lineMove(back, what) : moveToPose(back, what, search);
      if (pull.ok || pull.aborted || pull.planned) break;
      ++refused;
    }
    if (pull.ok || pull.aborted || pull.planned) break;
  }
  if (pull.aborted) return aborted(pull.reason);
  if (!pull.ok) return fail(pull.reason);
  const auto g = driver_.gripper();
  if (!(g && g->holding)) {
    driver_.setVacuum(false);
    SkillOutcome o = fail("grasp: the apple was lost while pulling back (the gripper reports not holding)");
    // Its stem broke and it fell, or the stem held and it still hangs: one look says which. A
    // fallen apple left its node red, and the coordinator sent the arm back to it (orchard_row
    // seeds 11-13 at eb00e9f: 14 of 19 approaches that found no apple were apples already lost).
    std::string unseen;
    if (const std::optional<PerceivedFrame> after = stillFrame(unseen);
        after && nearestTo(*after, centre) == nullptr && hiddenAt(*after, centre) == nullptr) {
      o.target_absent = true;
      o.reason += "; no apple within " + std::to_string(config_.grasp.target_gate_m) + " m of " + fmt(centre) +
                  " in the look after: it fell";
    }
    return o;
  }
  held_centre_ = centre;
  held_radius_m_ = radius;
  SkillOutcome o;
  o.result = SkillResult::kSucceeded;
  o.holding_apple = true;
  o.reached_location = tcpNow();
  o.reason = "holding the apple at " + fmt(centre) + crept + relooked;
  return o;
}

std::vector<Eigen::Vector3d> ArmSkills::pullDirections(const Eigen::Vector3d& straight, const Eigen::Vector3d& centre,
                                                       double radius, double length,
                                                       const std::vector<planning::ObstacleSphere>& neighbours) const {
  std::vector<Eigen::Vector3d> directions;
  for (const Pull& p : pulls(straight, centre, radius, length, neighbours)) directions.push_back(p.direction);
  return directions;
}

std::vector<ArmSkills::Pull> ArmSkills::pulls(const Eigen::Vector3d& straight, const Eigen::Vector3d& centre,
                                              double radius, double length,
                                              const std::vector<planning::ObstacleSphere>& neighbours) const {
  // 30 degrees down from the straight pull, the straight pull, then 30 degrees down and to
  // either side, to either side, up and to either side, and up. An apple hangs below the wood
  // that bears it: its stem's twig, too thin for the wood map, and the branch within
  // target_clearance_m, kept out of the map. Pulled straight back towards the arm, the held
  // apple slides under that wood; tilted down it leaves it. On orchard_row seeds 11-15 (the trees' wood, `coharvest_sim --dump-tree`), of the 75
  // apples within 0.9 m of the Grasp arm's shoulder, the apple pulled 15 cm straight back from
  // the shoulder's line comes into the wood for 18, tilted 30 degrees down for 8; of the seals lost
  // while pulling back (27 of 670 in the 44 orchard runs kept before session 22), nearly all were
  // apples pressed against a branch.
  const Eigen::Vector3d s = straight.normalized();
  Eigen::Vector3d side = s.cross(Eigen::Vector3d::UnitZ());
  if (side.norm() < 1e-6) side = s.cross(Eigen::Vector3d::UnitX());
  side.normalize();
  const Eigen::Vector3d up = side.cross(s).normalized();
  const double c = std::cos(30.0 * kPi / 180.0);
  const double n = std::sin(30.0 * kPi / 180.0);
  const Eigen::Vector3d down = c * s - n * up;
  constexpr double kUnknown = std::numeric_limits<double>::infinity();
  // The diagonals too: a twig beside the apple that runs down past it leaves a pull down and one
  // to its side both rubbing it, and the one between them clear (orchard_row seed 13, apple 37,
  // in four runs: the best of the five pulls 1 cm into the mapped twig, the seal lost at 53 N;
  // in the true wood (`coharvest_sim --dump-tree`) a pull 30 degrees down and to the side of the
  // line to the shoulder keeps 19 cm clear).
  const Eigen::Vector3d left = std::sqrt(0.5) * side;
  const Eigen::Vector3d above = std::sqrt(0.5) * up;
  std::vector<Pull> directions{{down, "30 deg down", kUnknown},
                               {s, "straight", kUnknown},
                               {c * s + n * (left - above), "30 deg down-left", kUnknown},
                               {c * s + n * (-left - above), "30 deg down-right", kUnknown},
                               {c * s + n * side, "30 deg left", kUnknown},
                               {c * s - n * side, "30 deg right", kUnknown},
                               {c * s + n * (left + above), "30 deg up-left", kUnknown},
                               {c * s + n * (-left + above), "30 deg up-right", kUnknown},
                               {c * s + n * up, "30 deg up", kUnknown}};
  // A pull straight down already (an apple reached from above it) stays first.
  if (!(down.z() < s.z())) std::swap(directions[0], directions[1]);
  const bool wood = wood_map_ && wood_map_->map().size() > 0;
  if (!wood && neighbours.empty()) return directions;
  // The apple's clearance along each: the nearest mapped wood that the segment its centre
  // follows comes closer to than the apple is now, less its radius and half a voxel. Wood the
  // pull moves away from (the branch the apple hung on, beside or above it) does not count.
  // So do the apples beside it: the apple pulled off is no part of the arm's check here, and
  // pulled into a neighbour it pushes that one off its stem and loses its own seal (orchard_row
  // seed 11 at 3eae251, in both runs: the apple at (0.235, -0.418, 0.838) pulled into the one
  // beside it, 350 N on that one's stem, both lost).
  const std::vector<Eigen::Vector3d> voxels = wood ? wood_map_->map().voxelCentres() : std::vector<Eigen::Vector3d>{};
  const double half_voxel = wood ? 0.5 * wood_map_->config().voxel_size_m : 0.0;
  std::vector<std::pair<double, std::size_t>> clearance;
  for (std::size_t i = 0; i < directions.size(); ++i) {
    const Eigen::Vector3d end = centre + directions[i].direction * length;
    // How near the segment comes to `p`, where that is nearer than `p` is now.
    const auto approaches = [&](const Eigen::Vector3d& p) -> std::optional<double> {
      const double t = std::clamp((p - centre).dot(end - centre) / std::max(1e-12, (end - centre).squaredNorm()), 0.0, 1.0);
      const double d = (p - (centre + t * (end - centre))).norm();
      return d < (p - centre).norm() - 1e-3 ? std::optional<double>(d) : std::nullopt;
    };
    double gap = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& v : voxels) {
      if (const std::optional<double> d = approaches(v)) gap = std::min(gap, *d - radius - half_voxel);
    }
    for (const planning::ObstacleSphere& apple : neighbours) {
      if (const std::optional<double> d = approaches(apple.centre)) gap = std::min(gap, *d - radius - apple.radius);
    }
    clearance.emplace_back(gap, i);
  }
  // Clear pulls in their order (down first); then the rest, most clearance first.
  constexpr double kClearM = 0.01;
  std::stable_sort(clearance.begin(), clearance.end(), [&](const auto& a, const auto& b) {
    const bool a_clear = a.first >= kClearM;
    const bool b_clear = b.first >= kClearM;
    if (a_clear != b_clear) return a_clear;
    return a_clear ? false : a.first > b.first;
  });
  std::vector<Pull> ordered;
  for (const auto& [gap, i] : clearance) {
    ordered.push_back(directions[i]);
    ordered.back().clearance_m = gap;
  }
  return ordered;
}

SkillOutcome ArmSkills::verifyEmpty(const ArmTask& task) {
  if (!task.target) return fail("VERIFY_EMPTY needs a target");
  std::string reason;
  const std::optional<PerceivedFrame> frame = stillFrame(reason);
  if (!frame) return abort_.load() ? aborted(reason) : fail("verify: " + reason);
  const LocatedApple* seen = nearestTo(*frame, *task.target);
  SkillOutcome o;
  o.result = SkillResult::kSucceeded;
  o.target_absent = seen == nullptr;
  o.reason = seen == nullptr ? "no apple at " + fmt(*task.target)
                             : "an apple is still at " + fmt(seen->position_world);
  if (const auto g = driver_.gripper()) o.holding_apple = g->holding;
  return o;
}

ArmSkills::Motion ArmSkills::walkWayBack(const WayBack& way, std::size_t& skipped) {
  // Out, the arm stepped back one trail point at a time because the fold was tried after each;
  // in, the straight move from where it stands to the point nearest the end that the checker
  // passes is taken (orchard_row seed 12 at eb00e9f: PLACEs that stepped back 6-9 points took
  // 13-23 s, half of it stepping in again).
  Motion done;
  done.ok = true;
  for (std::size_t next_in = 0; next_in < way.points.size();) {
    std::size_t to = next_in;
    // From a trail point only: the first move in (from the fold or the bin) is the one out, reversed.
    if (next_in > 0 && way.points.size() - next_in > 1) {
      updateOtherArm();
      updateWoodObstacles();
      const core::JointVector6 here = currentJoints();
      for (std::size_t j = way.points.size() - 1; j > next_in; --j) {
        if (checker_.checkMotion(here, way.points[j]).valid) {
          to = j;
          break;
        }
      }
    }
    skipped += to - next_in;
    const std::string what = to < way.detour_points  ? "back along the detour to the bin"
                             : to < way.trail_points ? "back into the tree the way it came out"
                                                     : way.end_what;
    Motion step = moveToJoints(way.points[to], what, planning::PathSearch::kStraightOnly);
    if (!step.planned && !step.aborted) step = moveToJoints(way.points[to], what);
    if (!step.ok) return step;
    next_in = to + 1;
  }
  return done;
}

ArmSkills::Motion ArmSkills::payWayBack() {
  Motion done;
  done.ok = true;
  if (!way_back_owed_) return done;
  const WayBack way = std::move(*way_back_owed_);
  way_back_owed_.reset();
  std::optional<WayBack> to_fold = std::move(owed_to_fold_);
  owed_to_fold_.reset();
  // Moved since (a restart's STOP, a person): the way from the fold is no way from here.
  if ((currentJoints() - owed_at_).cwiseAbs().maxCoeff() > 0.02) return done;
  std::size_t skipped = 0;
  if (to_fold) {
    // Left over the bin (from_the_bin): the turn back to the fold first, the way it came.
    if (Motion m = walkWayBack(*to_fold, skipped); !m.ok) {
      m.reason = "the way back from the last PLACE's bin drop to its fold: " + m.reason;
      return m;
    }
  }
  Motion m = walkWayBack(way, skipped);
  if (!m.ok) m.reason = "the way back from the last PLACE's fold: " + m.reason;
  return m;
}

void ArmSkills::carveApproachTrail(const std::vector<core::JointVector6>& trail) {
  if (!wood_map_ || approach_began_ == 0 || approach_began_ > trail.size()) return;
  // The links swept the approach's trail moments ago: what the map holds there is a branch
  // that gave way or a misreading. Left in, it refused the way out a few per cent along it
  // (orchard_row seeds 11-13: 6 of 36 PLACEs), and the detour to the bin planned from in the
  // canopy dragged the apple (not checked then) through the branches (2 of those 6 lost it).
  std::vector<Eigen::VectorXd> travelled(trail.begin() + static_cast<std::ptrdiff_t>(approach_began_ - 1), trail.end());
  travelled.emplace_back(currentJoints());
  constexpr double kSweepStepRad = 0.02;  // ~2 cm at the cup, within woodCarveMargin()
  const std::size_t carved = wood_map_->carveSweep(model_, world_T_root_, travelled, woodCarveMargin(), kSweepStepRad);
  if (carved > 0) {
    timings_ += (timings_.empty() ? "" : "; ") + std::string("cleared ") + std::to_string(carved) +
                " wood voxel(s) on the approach's way in";
  }
}

ArmSkills::WayOut ArmSkills::outTheWayTheCupCameIn(const std::vector<core::JointVector6>& trail) {
  WayOut way;
  const core::JointVector6 node = trail[approach_began_ - 1];
  const Motion out = moveToJoints(node, "out of the tree the way the cup came in", planning::PathSearch::kStraightOnly);
  if (out.aborted) {
    way.aborted = true;
    way.reason = out.reason;
    return way;
  }
  if (!out.ok) way.refused = out.reason;
  way.at_node = out.ok;
  if (out.ok || out.planned) return way;
  // The one straight joint move to the node leaves the way the cup came in, through what the
  // approach went round or the camera mapped since; the approach's own moves do not (their
  // sweep is carved, carveApproachTrail). From each point the arm reaches, the straight move to
  // the point of them nearest the node that the checker passes. orchard_row seed 11: out
  // refused 1 % of the way, the fold too, the detour planned to the bin from in the canopy
  // swept the held apple through five others.
  const std::vector<core::JointVector6> way_out(trail.begin() + static_cast<std::ptrdiff_t>(approach_began_ - 1),
                                                trail.end());  // the node first
  std::size_t reached = way_out.size();
  while (reached > 0) {
    updateOtherArm();
    updateWoodObstacles();
    const core::JointVector6 here = currentJoints();
    std::optional<std::size_t> to;
    for (std::size_t j = 0; j < reached && !to; ++j) {
      if ((way_out[j] - here).cwiseAbs().maxCoeff() >= 1e-3 && checker_.checkMotion(here, way_out[j]).valid) to = j;
    }
    if (!to) break;
    const Motion step =
        moveToJoints(way_out[*to], "out of the tree along the approach's own moves", planning::PathSearch::kStraightOnly);
    if (step.aborted) {
      way.aborted = true;
      way.reason = step.reason;
      return way;
    }
    if (!step.ok) break;
    reached = *to;
    if (reached > 0) way.retraced.push_back(way_out[reached]);
  }
  way.at_node = reached == 0;
  return way;
}

SkillOutcome ArmSkills::place(const ArmTask&) {
  const core::JointVector6 left = currentJoints();
  // The apple in the cup is part of the arm until it is released: on orchard_row (seeds 11-13,
  // eb00e9f) 9 of 23 apples lost were held apples pressed against branches on the way out and in
  // the fold (seals gave way at 50-85 N, the stem broken), which the checker knew of only as
  // obstacles of the links. It sits on the cup's axis, its skin at the TCP. The wood round where
  // it hung stays out of the map (wood_target_), as for the links.
  struct PutDown {
    ArmSkills& skills;
    ~PutDown() { skills.carry(std::nullopt); }
  } put_down{*this};
  if (const std::optional<GripperReading> grip = driver_.gripper(); grip && grip->holding) {
    const double r = held_radius_m_ > 0.0 ? held_radius_m_ : kUnknownAppleRadiusM;
    carry(planning::CarriedSphere{"tcp", Eigen::Vector3d(0.0, 0.0, r), r, "the held apple"});
  }
  Motion to_bin;
  // The configurations PLACE stepped back through before it could turn to the bin, in order.
  std::vector<core::JointVector6> backed;
  bool from_node = false;  // backed.front() is the node the approach began from
  // Where PLACE folded the arm before the turn (empty optional: it turned from `left`), and why
  // the first fold it tried was not made.
  std::optional<core::JointVector6> folded;
  bool turned_from_node = false;  // to the bin straight from the node: `folded` was never visited
  std::string fold_refused;
  std::string step_refused;  // why the first step back along the trail was not made
  // The inner points of a detour planned into the fold when no straight way in was free: the
  // way back retraces them.
  std::vector<core::JointVector6> into_fold;
  if (config_.bin_drop_xyz) {
    // The apple drops when the vacuum goes off, whichever way the cup points: only the TCP's
    // place matters, so the tool keeps its orientation and the move stays short.
    Eigen::Isometry3d drop = poses_.worldTTcp(left);
    drop.translation() = *config_.bin_drop_xyz;
    const std::string what = "to the bin drop point " + fmt(drop.translation());
    // Backing out retraces the trail (the segment ends of the moves since the last scan: space
    // the arm has passed through), from where the approach began, one end per step.
    constexpr std::size_t kMostSteps = 12;
    const std::vector<core::JointVector6> trail = trail_;  // the moves below extend trail_
    std::size_t next = approach_began_ > 0 ? std::min(approach_began_, trail.size()) : trail.size();
    std::string aborted_why;
    const auto step_back = [&]() {
      while (next > 0 && backed.size() < kMostSteps) {
        const core::JointVector6 q = trail[--next];
        if ((q - currentJoints()).cwiseAbs().maxCoeff() < 1e-3) continue;
        const Motion step = moveToJoints(q, "back the way it came", planning::PathSearch::kStraightOnly);
        if (step.aborted) aborted_why = step.reason;
        if (!step.ok) {
          if (step_refused.empty()) step_refused = step.reason;
          return false;
        }
        backed.push_back(q);
        return true;
      }
      return false;
    };
    // Out of the canopy the way the cup came in, before anything folds or turns: the held apple
    // hangs a diameter beyond the cup, and folding where it was picked swept it through the
    // fruit and wood beside it (orchard_row at 767b3e9: seals gave way 0.5-0.65 s into the fold,
    // 150-390 N). The approach began at the node the arm comes back to.
    if (approach_began_ > 0 && approach_began_ <= trail.size()) {
      carveApproachTrail(trail);
      const core::JointVector6 node = trail[approach_began_ - 1];
      from_node = (node - currentJoints()).cwiseAbs().maxCoeff() < 1e-3;
      if (!from_node) {
        WayOut out = outTheWayTheCupCameIn(trail);
        if (out.aborted) return aborted(out.reason);
        if (!out.refused.empty() && step_refused.empty()) step_refused = out.refused;
        if (out.at_node) {
          // Back in, the arm returns to the node: the points on the way out stay behind.
          backed.push_back(node);
          next = approach_began_ - 1;
          from_node = true;
        } else {
          backed.insert(backed.end(), out.retraced.begin(), out.retraced.end());
        }
      }
    }
    if (config_.place_fold_q) {
      // Fold in within the arm's own vertical plane (the pan kept: the way the arm reached in),
      // then turn folded: the stretched arm turning swept the wrist through the trunk behind
      // the fruit, which the wood map had not seen (hil_kill_coordinator on one core). A fold
      // refused where the arm stands (low apples: the forearm would meet the pedestal) is
      // tried again after each step back.
      // Of the ways into the fold (foldPostures) the first whose straight move the checker
      // passes is taken: the one straight move the short way round met the arm's own wrist
      // half-way (orchard_row seed 12: forearm_link touches wrist_2_link 39 % of the way), PLACE
      // stepped back the whole trail, 22 s, and turned stretched out. Over 5,600 random valid picks
      // (ground only) the configured fold's straight move was free from 61 %, the short way's
      // from 74 %, one of the postures' from 96 % (ArmSkillsFoldTest.*).
      const std::string fold_what = "folding in before the turn to the bin";
      // The drop the folded arm turns to: the fold's tool turned with the pan.
      const auto folded_drop = [&](const core::JointVector6& fold) {
        return turnedWithThePan(poses_.worldTTcp(fold), *config_.bin_drop_xyz, config_.world_T_base);
      };
      bool stopped_mid_fold = false;
      if (config_.place_turn_from_node && from_node) {
        // At the node, in front of the fruit: the drop posture the fold would turn to, reached
        // by one straight move when it is free (the fold and the turn in one, ~2.5 s less).
        updateOtherArm();
        updateWoodObstacles();
        const core::JointVector6 here = currentJoints();
        for (const core::JointVector6& p : foldPostures(*config_.place_fold_q, here, model_, config_.place_fold_leans)) {
          if (checker_.check(p) != planning::StateValidity::kValid) continue;
          Motion direct = moveToPose(folded_drop(p), "straight from the node " + what, planning::PathSearch::kStraightOnly);
          if (direct.aborted) return aborted(direct.reason);
          if (direct.planned) {
            // The way back is this move reversed; `folded` only says the arm turned folded.
            to_bin = std::move(direct);
            folded = p;
            turned_from_node = true;
          }
          break;
        }
      }
      while (!turned_from_node) {
        updateOtherArm();
        updateWoodObstacles();
        const core::JointVector6 here = currentJoints();
        const std::vector<core::JointVector6> postures = foldPostures(*config_.place_fold_q, here, model_, config_.place_fold_leans);
        // None free: the short way's own move says why (it is refused without moving).
        core::JointVector6 fold = postures.front();
        bool some_free = false;
        for (const core::JointVector6& p : postures) {
          if (checker_.check(p) == planning::StateValidity::kValid && checker_.checkMotion(here, p).valid) {
            fold = p;
            some_free = true;
            break;
          }
        }
        const Motion in = moveToJoints(fold, fold_what, planning::PathSearch::kStraightOnly);
        if (in.aborted) return aborted(in.reason);
        if (in.ok) {
          folded = fold;
          break;
        }
        if (fold_refused.empty()) {
          fold_refused = in.reason + (some_free || postures.size() < 2
                                          ? ""
                                          : " (and the other " + std::to_string(postures.size() - 1) + " ways into the fold)");
        }
        if (in.planned) {
          stopped_mid_fold = true;
          break;
        }
        if (!step_back()) break;
      }
      if (!aborted_why.empty()) return aborted(aborted_why);
      if (!folded && !turned_from_node && !stopped_mid_fold) {
        // No straight way into a fold here nor a step back: a detour into the first posture free
        // where it stands, then the folded turn. The fallback before, the stretched turn by a
        // detour to the bin, swept the held apple across the canopy (orchard_row seed 14 at
        // 5d60239: PLACE 35 lost its apple, and wrist_2 and wrist_1 knocked three more off). A
        // detour into the fold ends beside the pedestal, where every pick folds.
        updateOtherArm();
        updateWoodObstacles();
        for (const core::JointVector6& p : foldPostures(*config_.place_fold_q, currentJoints(), model_, config_.place_fold_leans)) {
          if (checker_.check(p) != planning::StateValidity::kValid) continue;
          const Motion in = moveToJoints(p, fold_what + " by a detour (no straight way in was free)");
          if (in.aborted) return aborted(in.reason);
          if (in.ok) {
            folded = p;
            if (in.path.size() > 2) into_fold.assign(in.path.begin() + 1, in.path.end() - 1);
          }
          break;
        }
      }
      if (folded && !turned_from_node) {
        to_bin = moveToPose(folded_drop(*folded), what, planning::PathSearch::kStraightOnly);
        if (!to_bin.planned && !to_bin.aborted) {
          // The fold's own orientation, as before the drop turned with the pan.
          Eigen::Isometry3d as_folded = poses_.worldTTcp(*folded);
          as_folded.translation() = *config_.bin_drop_xyz;
          to_bin = moveToPose(as_folded, what, planning::PathSearch::kStraightOnly);
        }
        if (!to_bin.planned && !to_bin.aborted) to_bin = moveToPose(drop, what, planning::PathSearch::kStraightOnly);
        if (!to_bin.planned && !to_bin.aborted) to_bin = moveToPose(drop, what);
      }
    }
    if (!folded) {
      // The straight turn from here; when it meets wood the camera saw, back out further until
      // it is free. A detour planned from in the canopy can swing a link through wood no camera
      // has seen, so it is the last resort.
      to_bin = moveToPose(drop, what, planning::PathSearch::kStraightOnly);
      if (!to_bin.planned && !to_bin.aborted && poseHasFreeSolution(drop)) {
        while (step_back()) {
          to_bin = moveToPose(drop, what, planning::PathSearch::kStraightOnly);
          if (to_bin.planned || to_bin.aborted) break;
        }
        if (!aborted_why.empty()) return aborted(aborted_why);
        if (!to_bin.planned && !to_bin.aborted) to_bin = moveToPose(drop, what);
      }
    }
  } else {
    to_bin = moveToJoints(config_.bin_q, "to the bin");
  }
  // Every result from here says why the arm turned unfolded, failures most of all: a stretched
  // turn is the one that sweeps the wrist through unseen wood.
  const std::string unfolded = folded || fold_refused.empty() ? "" : " (turned unfolded: " + fold_refused +
                                (step_refused.empty() ? "" : "; no step back: " + step_refused) + ")";
  const auto failed = [&](const std::string& reason) { return fail(reason + unfolded); };
  if (to_bin.aborted) return aborted(to_bin.reason);
  if (!to_bin.ok) {
    // An apple still in the cup stays there for the next PLACE; an empty cup left sucking picks
    // up the next apple it brushes (orchard_row seed 13: it carried one into an approach).
    if (const std::optional<GripperReading> g = driver_.gripper(); !(g && g->holding)) driver_.setVacuum(false);
    SkillOutcome o = failed(to_bin.reason);
    if (const std::optional<GripperReading> g = driver_.gripper()) o.holding_apple = g->holding;
    return o;
  }
  // An apple knocked off the cup on the way is not in the bin: say so, after going back.
  const std::optional<GripperReading> carried = driver_.gripper();
  const bool lost = carried && !carried->holding;
  driver_.setVacuum(false);
  carry(std::nullopt);
  if (!lost) {
    const std::optional<bool> released = waitForGripper(driver_, abort_, false, config_.grasp.grip_timeout_s);
    if (!released) return aborted("place: aborted while releasing");
    if (!*released) return failed("place: the gripper still reports holding " + std::to_string(config_.grasp.grip_timeout_s) +
                               " s after the vacuum was switched off");
  }
  // The coordinator expects the arm back at the node it left: the way it went, reversed. A
  // detour planned to the bin is retraced segment by segment: it was free in the world moments
  // ago, while a detour planned back into the canopy can meet wood no camera saw (orchard_row
  // seed 13: the arm, turned unfolded, came back by a new detour, ran into two branches and
  // stood stuck in a self-contact for the last 100 s).
  std::vector<core::JointVector6> detour;
  if (to_bin.path.size() > 2) detour.assign(to_bin.path.rbegin() + 1, to_bin.path.rend() - 1);
  // Over the bin with the way back owed (from_the_bin): the turn back to the fold is owed too,
  // and the next MOVE_ALONG may leave for its first waypoint from here. Turned from the node
  // there is no turn back to a fold to make, so with_next_move ends over the bin as well.
  const bool owe_from_the_bin =
      folded && !lost &&
      (config_.place_way_back == ArmConfig::PlaceWayBack::kFromTheBin ||
       (turned_from_node && config_.place_way_back == ArmConfig::PlaceWayBack::kWithNextMove));
  std::optional<WayBack> to_fold;
  if (folded) {
    to_fold = WayBack{detour, detour.size(), detour.size(), "back from the bin to the fold"};
    // Turned from the node in one move: back by that move reversed, into the node, space the arm
    // has just passed through. By the fold it never made, the two moves were new ones and were
    // refused often enough to be planned by RRT-Connect (orchard_row seed 12: 4-10 s each, twice
    // a run).
    if (!turned_from_node) to_fold->points.push_back(*folded);
    detour.clear();
  }
  if (to_fold && !owe_from_the_bin) {
    std::size_t ignored = 0;
    if (const Motion step = walkWayBack(*to_fold, ignored); !step.ok) return step.aborted ? aborted(step.reason) : failed(step.reason);
    to_fold.reset();
  }
  // Back at the node the approach began from, or else where PLACE began.
  WayBack way{detour, detour.size() + into_fold.size() + backed.size(), detour.size()};
  way.points.insert(way.points.end(), into_fold.rbegin(), into_fold.rend());
  way.points.insert(way.points.end(), backed.rbegin(), backed.rend());
  if (!from_node || backed.empty()) way.points.push_back(left);  // at the node from the start: `left` is the node
  const std::string where_back = from_node ? "the node the approach began from" : "where PLACE began";
  if (folded && !lost && config_.place_way_back != ArmConfig::PlaceWayBack::kAtOnce) {
    way_back_owed_ = std::move(way);
    owed_to_fold_ = std::move(to_fold);
    owed_at_ = currentJoints();
    SkillOutcome o;
    o.result = SkillResult::kSucceeded;
    o.reached_location = tcpNow();
    o.reason = std::string("released into the bin, ") + (owed_to_fold_ ? "left over it at " : "folded at ") +
               fmt(o.reached_location.value_or(Eigen::Vector3d::Zero())) + "; the way back to " + where_back + " (" +
               (owed_to_fold_ && !owed_to_fold_->points.empty() ? "the fold, then " : "") + std::to_string(way_back_owed_->points.size()) +
               " move(s)) goes with the next command" +
               (backed.size() > 1 ? " (backed out " + std::to_string(backed.size()) + " step(s) the way it came first" +
                                        (!fold_refused.empty() ? "; the fold was refused first: " + fold_refused : "") + ")"
                                  : "");
    return o;
  }
  std::size_t skipped = 0;
  if (const Motion in = walkWayBack(way, skipped); !in.ok) return in.aborted ? aborted(in.reason) : failed(in.reason);
  if (lost) {
    SkillOutcome o = failed("place: the apple was lost on the way to the bin (the gripper reported holding nothing at the "
                          "drop point); back at " + fmt(tcpNow().value_or(Eigen::Vector3d::Zero())));
    o.reached_location = tcpNow();
    return o;
  }
  SkillOutcome o;
  o.result = SkillResult::kSucceeded;
  o.reached_location = tcpNow();
  o.reason = "released into the bin, back at " + fmt(o.reached_location.value_or(Eigen::Vector3d::Zero())) +
             (backed.empty() ? "" : " (backed out " + std::to_string(backed.size()) + " step(s) the way it came first" +
                                        (skipped > 0 ? ", " + std::to_string(skipped) + " of them skipped on the way in" : "") +
                                        (folded && backed.size() > 1 && !fold_refused.empty() ? "; the fold was refused first: " + fold_refused : "") +
                                        ")") +
             (from_node ? ", at the node the approach began from" : "") +
             unfolded;
  return o;
}

SkillOutcome ArmSkills::retreat(const ArmTask&) {
  Eigen::Isometry3d goal = poses_.worldTTcp(currentJoints());
  goal.translation() -= goal.linear().col(2) * config_.grasp.retreat_m;
  const Motion m = moveToPose(goal, "retreat to " + fmt(goal.translation()));
  if (m.aborted) return aborted(m.reason);
  if (!m.ok) return fail(m.reason);
  SkillOutcome o;
  o.result = SkillResult::kSucceeded;
  o.reached_location = tcpNow();
  o.reason = "retreated " + std::to_string(config_.grasp.retreat_m) + " m";
  if (const auto g = driver_.gripper()) o.holding_apple = g->holding;
  return o;
}

std::optional<Eigen::Vector3d> ArmSkills::remeasureTarget(const Eigen::Vector3d& node, double stamp_s) {
  const double gate = config_.connect.remeasure_gate_m;
  if (!(gate > 0.0)) return std::nullopt;
  const std::optional<PerceivedFrame> seen = perception_.perceivedAfter(stamp_s, config_.motion.frame_timeout_s, abort_);
  if (!seen) return std::nullopt;
  std::optional<Eigen::Vector3d> nearest;
  double best = gate;
  for (const LocatedApple& apple : seen->apples) {
    // A pinhole range of a partly hidden apple is no better than the node's.
    if (apple.method != perception::LocalizationMethod::kDepth) continue;
    const double d = (apple.position_world - node).norm();
    if (d < best) {
      best = d;
      nearest = apple.position_world;
    }
  }
  return nearest;
}

SkillOutcome ArmSkills::connect(const ConnectTask& task, PathProposalResult& proposal) {
  task_id_ = task.id;
  timings_.clear();
  recoveries_.clear();
  proposal = PathProposalResult{};
  if (task.green_positions.empty() || task.green_positions.size() != task.green_ids.size()) {
    proposal.reason = "the request names no green nodes (or ids and positions differ in length)";
    return fail(proposal.reason);
  }
  updateOtherArm();
  const planning::HeuristicPositioning positioning(model_, world_T_root_, intrinsics_);
  const planning::PositioningResult ranked =
      positioning.rank(task.apple_position, task.green_positions, currentJoints(), {}, &checker_);
  if (ranked.candidates.empty()) {
    proposal.reason = "Heuristic Positioning found no viewpoint: " + ranked.reason;
    return fail(proposal.reason);
  }
  std::string tried;
  std::string remeasured_note;
  const std::size_t candidates =
      std::min(ranked.candidates.size(), static_cast<std::size_t>(std::max(1, config_.connect.max_candidates)));
  for (std::size_t c = 0; c < candidates; ++c) {
    const planning::PositioningCandidate& candidate = ranked.candidates[c];
    const std::string what = "candidate " + std::to_string(c + 1);
    const Motion m = moveToJoints(candidate.search_arm_joints, what);
    if (m.aborted) return aborted(m.reason);
    if (!m.ok) {
      tried += (tried.empty() ? "" : "; ") + m.reason;
      continue;
    }
    std::string reason;
    const auto frame = stillRawFrame(reason);
    if (!frame) {
      if (abort_.load()) return aborted(reason);
      tried += (tried.empty() ? "" : "; ") + what + ": " + reason;
      continue;
    }
    const CameraFrame& f = **frame;
    const Eigen::Isometry3d world_T_camera = poses_.worldTCamera(f.joints);
    const Eigen::Isometry3d camera_T_world = world_T_camera.inverse(Eigen::Isometry);
    const Eigen::Vector3d green = camera_T_world * task.green_positions[candidate.green_index];
    const std::optional<Eigen::Vector3d> remeasured = remeasureTarget(task.apple_position, f.stamp_s);
    if (abort_.load()) return aborted("aborted");
    if (remeasured) {
      std::ostringstream note;
      note.precision(3);
      note << std::fixed << ", apple re-measured " << (*remeasured - task.apple_position).norm() << " m from its node";
      remeasured_note = note.str();
    }
    const Eigen::Vector3d blue = camera_T_world * remeasured.value_or(task.apple_position);
    const double radius = positioning.config().node_radius_m;
    cv::Mat filled = fillDepthHoles(f.depth_mm, 4);
    (void)fillTargetAppleHoles(filled, f.intrinsics, blue, radius);
    // The apple's own skin is what the path goes to, not an obstacle of its goal: with the goal
    // 6 cm before a nominal 4 cm radius, a slightly larger apple or a centre a few millimetres
    // deep put its skin inside the gripper square's 5 cm clearance (orchard_row seeds 11-15:
    // 24 of 61 requests had candidates refused 'goal blocked for the gripper').
    (void)pushBackTargetApple(filled, f.intrinsics, blue, radius, kTargetSkinBandM, kTargetSkinGiveM);
    if (config_.connect.sky_depth_m > 0.0 && f.bgr.size() == filled.size()) {
      (void)markSkyFar(filled, f.bgr, config_.connect.sky_depth_m);
    }
    if (config_.connect.foliage_give_m > 0.0 && f.bgr.size() == filled.size()) {
      (void)pushBackFoliage(filled, f.bgr, config_.connect.foliage_give_m);
    }
    planning::DepthImage depth;
    depth.width = filled.cols;
    depth.height = filled.rows;
    depth.data.assign(filled.begin<std::uint16_t>(), filled.end<std::uint16_t>());
    const planning::InImageRrtConnect planner(f.intrinsics, depth);
    // The apple itself is occupied in the depth image: aim in front of its visible surface, so
    // far that its own skin lies about goal_skin_margin_m deeper than the goal's depth plus the
    // clearance (the depth the gripper square is checked against).
    const Eigen::Vector3d goal =
        blue - blue.normalized() * (radius + planner.config().clearance_m + config_.connect.goal_skin_margin_m);
    Eigen::Vector3d start = green;
    const double to_goal = (goal - green).norm();
    if (planner.check(green) != planning::StateCheck::kFree && to_goal > 1e-6) {
      // At most half way: beyond that the "start" would be the apple's neighbourhood.
      const double limit = std::min(config_.connect.start_search_m, 0.5 * to_goal);
      const Eigen::Vector3d direction = (goal - green) / to_goal;
      for (double d = 0.01; d <= limit + 1e-9; d += 0.01) {
        const Eigen::Vector3d p = green + direction * d;
        if (planner.check(p) == planning::StateCheck::kFree) {
          start = p;
          break;
        }
      }
    }
    const planning::InImagePlanResult plan = planner.plan(start, goal, static_cast<std::uint32_t>(task.id));
    if (connect_pictures_ && f.bgr.size() == filled.size()) {
      InImageAttempt attempt;
      attempt.green_camera = green;
      attempt.start_camera = start;
      attempt.goal_camera = goal;
      attempt.apple_camera = blue;
      attempt.apple_radius_m = radius;
      attempt.gripper_radius_m = planner.config().gripper_radius_m;
      attempt.clearance_m = planner.config().clearance_m;
      attempt.path_camera = plan.waypoints_camera;
      attempt.caption = "path request " + std::to_string(task.id) + ", " + what + ": " +
                        (plan.found ? "path of " + std::to_string(plan.waypoints_camera.size()) + " waypoint(s)"
                                    : "no path: " + plan.reason);
      connect_pictures_("connect_" + std::to_string(task.id) + "_" + std::to_string(c + 1),
                        drawInImageAttempt(f.bgr, filled, f.intrinsics, attempt));
    }
    if (!plan.found) {
      tried += (tried.empty() ? "" : "; ") + what + remeasured_note + ": In-Image RRT-Connect: " + plan.reason;
      continue;
    }
    proposal.found = true;
    proposal.start_node_id = task.green_ids[candidate.green_index];
    proposal.waypoints_world = planning::toWorld(plan.waypoints_camera, world_T_camera);
    if (start != green) {
      // The proposal begins at the green node: the cup leaves it straight for the free start.
      proposal.waypoints_world.insert(proposal.waypoints_world.begin(), task.green_positions[candidate.green_index]);
    }
    SkillOutcome o;
    o.result = SkillResult::kSucceeded;
    o.reached_location = tcpNow();
    std::ostringstream shifted;
    shifted.precision(2);
    if (start != green) shifted << std::fixed << ", started " << (start - green).norm() << " m towards the apple (the green node is hidden)";
    o.reason = "path of " + std::to_string(proposal.waypoints_world.size()) + " waypoint(s) from node " +
               std::to_string(proposal.start_node_id) + " via " + what + shifted.str() + remeasured_note;
    return o;
  }
  proposal.reason = "no candidate gave a path: " + tried;
  return fail(proposal.reason);
}

}  // namespace coharvest::control
