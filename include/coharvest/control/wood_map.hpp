#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/perception/detection.hpp"
#include "coharvest/planning/joint_space_planner.hpp"
#include "coharvest/planning/occupancy_map.hpp"

namespace coharvest::control {

/// Which sRGB pixels are bark, by hue, saturation and value (HSV of the 8-bit image, H in
/// degrees). Bark, real or simulated, is a dull brown-grey of moderate brightness: its hue lies
/// in the orange-brown band with red the largest channel; leaves are green-dominant (hue beyond
/// the band), apples are saturated reds and yellows, the arms and posts are near-grey, the sky
/// is bright. The defaults were measured on rendered orchard frames (see wood_map.cpp).
struct WoodColourRule {
  double min_hue_deg = 5.0;    ///< R >= G >= B and hue within [min, max]: orange-brown
  double max_hue_deg = 48.0;
  double min_saturation = 0.12;  ///< below: grey (the arms, posts, overcast highlights)
  double max_saturation = 0.50;  ///< above: fruit, the orange bin
  double min_value = 0.06;       ///< below: too dark to tell a colour
  double max_value = 0.62;       ///< above: sunlit fruit, the sky, highlights
  /// Bark in the crown's shadow is so dark that sensor noise scrambles its hue: at or below this
  /// value a pixel counts as wood when red is its largest channel (green not dominant, as in any
  /// shadowed leaf) and it is not saturated. 0 turns this off.
  double dark_value = 0.16;

  /// Throws std::invalid_argument naming the field and the valid range.
  void validate() const;
  [[nodiscard]] bool isWood(std::uint8_t b, std::uint8_t g, std::uint8_t r) const;
};

struct WoodMapConfig {
  double voxel_size_m = 0.02;   ///< edge of a voxel (and of the FCL octree's leaves), m
  double min_depth_m = 0.2;     ///< nearer readings are below the D435's MinZ
  double max_depth_m = 1.2;     ///< farther ones are out of the Grasp arm's reach (and the next row)
  /// Each detected apple's box grows by this fraction of its width (height) on every side before
  /// its pixels are left out: a box hugs the visible fruit, the stem and the shadowed rim sit
  /// just outside it.
  double apple_box_growth = 0.1;
  /// Voxels within this distance (m) of the apple being approached are not obstacles for that
  /// approach: its stem and the branch it hangs on are right there, and the cup must reach it.
  double target_clearance_m = 0.06;
  /// Wood at most this wide (m) where the frames show it widest, on a voxel whose neighbourhood
  /// is a line, not a surface, is a twig (see WoodMap::twig). 0: no voxel is a twig. The
  /// simulator's fruiting twigs are 8-12 mm thick, its scaffold branches 16-44 mm at their base;
  /// an 8 mm twig 15 cm out from where it grows gives ~1.6 kN/m (Euler-Bernoulli, E 9 GPa),
  /// a 34 mm branch there ~65 kN/m.
  double twig_max_width_m = 0.0;
  /// Twig voxels within this distance (m) of addTo's `twigs_around` are no obstacle.
  double twig_clearance_m = 0.0;
  int pixel_stride = 2;          ///< every n-th pixel in u and v (2: 1/4 of a 640x480 frame)
  /// A voxel enters the map only when one frame puts at least this many wood readings in it.
  int min_frame_hits = 3;
  std::size_t max_voxels = 200'000;
  WoodColourRule colour;

  /// Throws std::invalid_argument naming the field and the valid range.
  void validate() const;
};

/// What one frame added.
struct WoodInsertion {
  std::size_t wood_pixels = 0;      ///< sampled pixels of wood colour with a depth in range
  std::size_t apple_pixels = 0;     ///< of those, left out for lying in a (grown) apple box
  std::size_t new_voxels = 0;
};

/// The tree's wood as the Grasp arm's still frames have measured it: an OccupancyMap holding
/// only wood-coloured pixels with a depth in range, outside every detected apple. Leaves are
/// left out on purpose: the cup pushes through foliage, and a map of every leaf would leave no
/// free approach (the seed paper's arm pushes through them too). Plain values in and out.
class WoodMap {
 public:
  /// Throws std::invalid_argument for an invalid config.
  explicit WoodMap(WoodMapConfig config = {});

  [[nodiscard]] const WoodMapConfig& config() const { return config_; }

  /// Fuses one still frame: `bgr` CV_8UC3 and `depth_mm` CV_16UC1 (mm along the optical axis,
  /// 0 = none), both intrinsics-sized; `world_T_camera` the optical frame at capture; `apples`
  /// the frame's detections. Throws std::invalid_argument when the images and the intrinsics
  /// disagree.
  WoodInsertion insertFrame(const cv::Mat& bgr, const cv::Mat& depth_mm, const core::CameraIntrinsics& intrinsics,
                            const Eigen::Isometry3d& world_T_camera, const std::vector<perception::PixelBox>& apples);

  /// Removes the voxels that the arm's links at `q` (the model's collision shapes, each grown
  /// by `margin_m`) overlap: where the arm stands is not wood (a reading there was a leaf it
  /// pushed aside, or noise), and the planner must be able to leave the pose it is in.
  /// Returns the number of voxels removed.
  std::size_t carveArm(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root, const Eigen::VectorXd& q,
                       double margin_m);
  /// Removes the voxels whose centres lie within `radius_m` of `centre` (world): what the arm
  /// holds is where it is, as the links are. Returns the number removed.
  std::size_t carveBall(const Eigen::Vector3d& centre, double radius_m);
  /// The same along a joint path the arm has travelled (straight segments between the given
  /// postures), sampled no coarser than `max_step_rad` in any joint: the links swept it, so it
  /// is not wood either. Throws std::invalid_argument unless max_step_rad > 0.
  std::size_t carveSweep(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root,
                         const std::vector<Eigen::VectorXd>& path, double margin_m, double max_step_rad);

  /// Appends the voxel centres, less those within config().target_clearance_m of
  /// `clear_around` (when given) and the twigs within config().twig_clearance_m of
  /// `twigs_around` (when given; their number goes to `twigs_left_out` when that is not null),
  /// to `obstacles` at the map's resolution (see planning::OccupancyMap::addTo). Returns the
  /// number appended.
  std::size_t addTo(planning::WorldObstacles& obstacles, const std::optional<Eigen::Vector3d>& clear_around,
                    const std::optional<Eigen::Vector3d>& twigs_around = std::nullopt,
                    std::size_t* twigs_left_out = nullptr) const;

  /// The widest the wood in the voxel holding `world` has looked in any frame (m): twice the
  /// distance from its pixel to the nearest pixel that is not wood or lies at another depth,
  /// at its depth. Empty for a voxel not in the map or when twigs are not told
  /// (config().twig_max_width_m = 0).
  [[nodiscard]] std::optional<double> visibleWidth(const Eigen::Vector3d& world) const;
  /// Whether the voxel holding `world` is a twig's: it and every mapped voxel beside it (26
  /// neighbours) looked at most config().twig_max_width_m wide, and the mapped voxels within
  /// 6 cm (at least two voxels) of it lie along a line (the second principal spread of their
  /// centres at most 6 mm; the trunk's face spreads 1.5 cm or more, at its edges too). A wide
  /// branch or the trunk partly hidden by leaves shows narrow strips: the width alone would
  /// call them twigs, and even so 5-13 % of the voxels on 2-4 cm branches pass at 12 mm
  /// (rendered orchard frames against the truth tree).
  [[nodiscard]] bool twig(const Eigen::Vector3d& world) const;

  [[nodiscard]] std::size_t size() const { return map_.size(); }
  [[nodiscard]] bool empty() const { return map_.empty(); }
  /// Changes whenever the set of voxels does: rebuild the checker's octree only when it moved.
  [[nodiscard]] std::uint64_t revision() const { return revision_; }
  [[nodiscard]] bool occupied(const Eigen::Vector3d& world) const { return map_.occupied(world); }
  [[nodiscard]] const planning::OccupancyMap& map() const { return map_; }

 private:
  std::size_t carvePostures(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root,
                            const std::vector<Eigen::VectorXd>& postures, double margin_m);
  /// Keeps the voxels whose centres `keep` accepts; returns how many went.
  std::size_t keepOnly(const std::function<bool(const Eigen::Vector3d&)>& keep);

  WoodMapConfig config_;
  planning::OccupancyMap map_;
  /// visibleWidth per voxel key (only while twig_max_width_m > 0).
  std::unordered_map<std::uint64_t, float> widths_;
  std::uint64_t revision_ = 0;
};

/// What stopped a move that the plan called free, as far as the joints tell: the arm stands
/// still at `stalled`, short of `commanded`. A contact on a link resists only the joints inboard
/// of it, so the joints beyond it reach their goals: the most distal joint still more than
/// `short_rad` (and more than a quarter of the largest error) short of its goal moves the links
/// that met it. (A push along a joint's axis leaves that joint unloaded: the cup pressed
/// head-on reads as a stop at wrist_2, and only wrist_2_link is marked then; near the apple
/// approached the callers drop the marks anyway.) No camera shows what stopped them when it is
/// behind the links: the wrist camera looks ahead of the cup, past the upper arm and forearm.
struct StallContact {
  int joint = -1;                  ///< the most distal joint short of its goal; -1: none is
  std::vector<std::string> links;  ///< the links that joint moves (with those fixed to them)
  /// Centres, on a grid of the given voxel size, of what those links would have filled going on
  /// from `stalled` towards `commanded`, to `beyond_m` past it but no more than 2 `beyond_m` on,
  /// with the leading `beyond_m` of where they stand: where the thing that stopped them is, or
  /// springs back to (a bent branch).
  std::vector<Eigen::Vector3d> voxels;
};

/// Throws std::invalid_argument unless short_rad, voxel_m and beyond_m are > 0 and the joint
/// vectors have the model's size.
[[nodiscard]] StallContact stallContact(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root,
                                        const Eigen::VectorXd& stalled, const Eigen::VectorXd& commanded,
                                        double short_rad, double voxel_m, double beyond_m);

/// The arm's collision shapes placed at one posture (the model must outlive it): for testing
/// many points against the same posture.
class ArmVolume {
 public:
  ArmVolume(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root, const Eigen::VectorXd& q);
  /// Whether `p` (world) lies within `margin_m` of any of the shapes.
  [[nodiscard]] bool contains(const Eigen::Vector3d& p, double margin_m) const;

 private:
  struct Placed {
    const core::CollisionShape* shape;
    Eigen::Isometry3d world_T_shape;
    double reach;  ///< bounding radius about the shape's origin
  };
  std::vector<Placed> placed_;
};

/// Whether `p` (world) lies within `margin_m` of any collision shape of the arm at `q`: one
/// point, ArmVolume for many.
[[nodiscard]] bool nearArm(const core::RobotModel& model, const Eigen::Isometry3d& world_T_root, const Eigen::VectorXd& q,
                           const Eigen::Vector3d& p, double margin_m);

/// The 8-bit mask (255 = wood colour) of a CV_8UC3 image under `rule`: for tools and tests.
[[nodiscard]] cv::Mat woodColourMask(const cv::Mat& bgr, const WoodColourRule& rule);

/// Which sRGB pixels are foliage: green the largest channel by `min_green_ratio` over red and
/// over blue, or, in shade (no channel above `max_shade_level`), green at least red and
/// `min_shade_green_over_blue` times blue: the olive of a leaf seen edge-on or in its own shadow.
/// Leaves (linear albedo about 0.06/0.15/0.04 in the simulator, sRGB green ~1.5x red) pass;
/// yellow-green fruit (sRGB green ~1.1-1.2x red, and bright), bark, grey and sky do not.
struct FoliageColourRule {
  double min_green_ratio = 1.25;
  int max_shade_level = 119;
  double min_shade_green_over_blue = 1.2;
  [[nodiscard]] bool isFoliage(std::uint8_t b, std::uint8_t g, std::uint8_t r) const;
};

/// Moves the depth of every foliage-coloured pixel `give_m` further from the camera (pixels
/// without depth stay without): a vacuum cup pushes through leaves, as the wood map assumes,
/// so a path planned on the depth image may pass that far into foliage but no further (wood
/// or fruit behind a leaf is unseen). `bgr` (CV_8UC3) and `depth_mm` (CV_16UC1) must be the
/// same size (depth aligned to colour). Returns the number of pixels moved.
int pushBackFoliage(cv::Mat& depth_mm, const cv::Mat& bgr, double give_m, const FoliageColourRule& rule = {});

/// Which sRGB pixels are sky: bright grey-white (every channel at least `min_grey_level`: an
/// overcast or washed-out sky) or bright blue (blue at least `min_blue_level` and more than red by
/// `min_blue_over_red`: a clear one). The arms' grey (~180 in the simulator), bark, leaves and
/// fruit are neither.
struct SkyColourRule {
  int min_grey_level = 200;
  int min_blue_level = 190;
  int min_blue_over_red = 30;
  [[nodiscard]] bool isSky(std::uint8_t b, std::uint8_t g, std::uint8_t r) const;
};

/// Gives every sky-coloured pixel without depth the depth `far_m`: the D435 reports nothing for
/// the sky (beyond its range, and without texture to match), and an In-Image planner that
/// reads that as unknown finds no path through the open gaps in a canopy. Pixels with depth
/// keep it. Same size rules as pushBackFoliage. Returns the number of pixels set.
int markSkyFar(cv::Mat& depth_mm, const cv::Mat& bgr, double far_m, const SkyColourRule& rule = {});

/// Depth holes on the lone blue apple's own disc (a dark or glossy skin the camera cannot
/// range, or the sim's depth-hole fault) read as the apple's front surface at its estimated
/// place (`apple_camera` in the camera's optical frame, `radius_m`): the detection says the
/// apple is there, and unknown pixels are never free to In-Image RRT-Connect, so a hole there
/// would hide every start in front of the apple. Returns the number of pixels filled.
int fillTargetAppleHoles(cv::Mat& depth_mm, const core::CameraIntrinsics& intrinsics, const Eigen::Vector3d& apple_camera,
                         double radius_m);

/// Pixels on the same disc whose depth lies from `band_m` in front of the apple's nominal
/// front surface (z - radius) to `give_m` behind it are the apple's own skin, the surface the
/// path goes to: they read `give_m` behind that front surface. Nearer pixels (a leaf well in
/// front), farther ones and holes keep their depth. Throws std::invalid_argument for a depth
/// image that is not CV_16UC1 or a negative band or give. Returns the number of pixels moved.
int pushBackTargetApple(cv::Mat& depth_mm, const core::CameraIntrinsics& intrinsics, const Eigen::Vector3d& apple_camera,
                        double radius_m, double band_m, double give_m);

}  // namespace coharvest::control
