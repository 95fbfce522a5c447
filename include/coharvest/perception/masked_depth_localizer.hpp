#pragma once

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/perception/apple_mask.hpp"
#include "coharvest/perception/detection.hpp"

namespace coharvest::perception {

/// One RGB-D frame as the localizer needs it: colour, depth aligned to colour (rs-align), the
/// camera, and where the camera was when the frame was taken.
struct RgbdFrame {
  cv::Mat bgr;    ///< CV_8UC3, the camera model's colour size
  cv::Mat depth;  ///< CV_16U in the camera model's depth units (0 = no depth), same size; may be empty
  core::D435CameraModel camera;
  /// Colour optical frame (z forward, x right, y down) in the world, at the frame's timestamp.
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
};

enum class LocalizationMethod {
  kDepth,    ///< masked depth pushed to the apple centre (the seed paper's pipeline)
  kPinhole,  ///< z = f * D / w from the box size and a known or nominal diameter
};

[[nodiscard]] const char* toString(LocalizationMethod method);

struct MaskedDepthLocalizerConfig {
  AppleMaskConfig mask;
  /// Diameter assumed when neither depth nor the apple node gives one. Typical apples measure
  /// 65-90 mm (e.g. US Apple Association size grades; 75 mm is a mid-size dessert apple).
  double nominal_diameter_m = 0.075;
  double min_diameter_m = 0.04;  ///< estimates are clamped to [min, max]
  double max_diameter_m = 0.12;
  /// Depth is trusted with at least this many valid masked pixels ...
  int min_depth_pixels = 25;
  /// ... covering at least this share of the mask ...
  double min_depth_fraction = 0.2;
  /// ... whose centre estimates spread (1.4826 x MAD) no wider than
  /// max(max_spread_floor_m, max_spread_sigmas x the camera's sigma(z)).
  double max_spread_floor_m = 0.012;
  double max_spread_sigmas = 4.0;
  /// Centre estimates beyond this many robust standard deviations from their median are dropped.
  double outlier_sigmas = 3.0;
  /// When colour did not separate the apple (the mask is the shape prior), at least this share
  /// of the masked depth pixels must lie within 2.5 sigma(z) of the fitted sphere; fewer means a
  /// leaf or branch in front is mixed in.
  double min_inlier_fraction_without_colour = 0.8;
  /// At most this many masked depth pixels (a regular subsample) enter the fit.
  int max_fit_points = 2000;
  /// Pixels whose lateral distance from the centre ray exceeds this share of the radius are not
  /// used: near the silhouette the surface is steep and a small lateral error is a large depth error.
  double max_lateral_fraction = 0.85;

  /// Throws std::invalid_argument naming the field and its valid range.
  void validate() const;
};

/// Where one detected apple is.
/// Why the pinhole model placed an apple: depth missing on it, or present but not one sphere's
/// (a leaf or branch in front, background through a gap). The second kind is the occluded apple,
/// whose box is clipped, so its pinhole range is the worse one (orchard_row: 15 cm median error).
enum class PinholeReason : std::uint8_t {
  kNone,               ///< placed by depth
  kNoDepth,            ///< no depth image, or too few valid depth pixels on the mask
  kInconsistentDepth,  ///< enough depth, but it does not fit one sphere of the box's size
};
[[nodiscard]] const char* toString(PinholeReason reason);

struct AppleLocalization {
  LocalizationMethod method = LocalizationMethod::kPinhole;
  PinholeReason pinhole_reason = PinholeReason::kNone;
  Eigen::Vector3d position_world = Eigen::Vector3d::Zero();   ///< apple centre, metres
  Eigen::Vector3d position_camera = Eigen::Vector3d::Zero();  ///< apple centre in the colour optical frame
  double diameter_m = 0.0;
  /// 0-1, higher is better: depth results rank above pinhole ones; a ranking, not a calibrated probability.
  double confidence = 0.0;
  int mask_pixels = 0;
  int depth_pixels = 0;  ///< masked pixels with valid depth on the fitted sphere (of at most max_fit_points)
  double depth_spread_m = 0.0;  ///< robust spread of the per-pixel centre estimates (depth method)
  bool colour_separated = false;
};

/// The seed paper's localization: for each box, an apple mask by colour (apple_mask.hpp), the
/// masked aligned depth, and the apple centre found behind the visible surface.
///
/// First estimate: the centre on the ray through the mask centroid. Every masked pixel with
/// valid depth gives a surface point p; with radius R the centre's range t along the unit ray r
/// solves |p - t r| = R, i.e. t = p.r + sqrt(R^2 - |p - (p.r) r|^2): each pixel is pushed to the
/// centre by the depth of the sphere behind it, not by a flat R, which would leave the estimate
/// short by about 0.3 R (the median visible point of a sphere lies R / sqrt(2) in front of its
/// centre). The median over pixels, after outlier rejection, is the first centre. Then a robust
/// (Huber-weighted) least-squares fit of a sphere of radius R to the surface points moves the
/// centre in all three axes, so a mask that misses the shadow side or part of a leaf-covered apple
/// does not bias it sideways. R comes from the box and the centre (SphereBoxGeometry), iterated.
/// With too few valid pixels or too wide a spread, the pinhole model with the apple node's
/// diameter (or the nominal one) is used instead.
class MaskedDepthLocalizer {
 public:
  explicit MaskedDepthLocalizer(const MaskedDepthLocalizerConfig& config = {});

  /// `prior_diameter_m`: the apple node's estimate, used by the pinhole fallback. Throws
  /// std::invalid_argument for a frame whose images do not match its camera, or a box with no
  /// pixels in the image.
  [[nodiscard]] AppleLocalization localize(const RgbdFrame& frame, const PixelBox& box,
                                           std::optional<double> prior_diameter_m = std::nullopt) const;

  [[nodiscard]] std::vector<AppleLocalization> localizeAll(const RgbdFrame& frame,
                                                           const std::vector<Detection>& detections) const;

  [[nodiscard]] const MaskedDepthLocalizerConfig& config() const { return config_; }

 private:
  [[nodiscard]] AppleLocalization pinhole(const RgbdFrame& frame, const PixelBox& box, const AppleMask& mask,
                                          std::optional<double> prior_diameter_m, PinholeReason reason) const;

  MaskedDepthLocalizerConfig config_;
};

/// What a tight box around a sphere's silhouette says about the sphere, exactly for a pinhole
/// camera: the box's left and right edges span planes through the camera's y axis that touch the
/// sphere, so in the x-z plane the centre lies on their bisector (angle phi_c) at distance
/// R / sin(half the angle between them); the top and bottom edges likewise in the y-z plane. No
/// small-angle or on-axis approximation (a max(w, h) rule overestimates an off-axis apple, whose
/// silhouette stretches radially by up to 1 / cos^2 of the off-axis angle).
struct SphereBoxGeometry {
  bool x_valid = false;  ///< left and right edges are the silhouette's, not the image border
  bool y_valid = false;
  double tan_x = 0.0;       ///< centre direction: x / z (bisector of the left and right edge planes)
  double tan_y = 0.0;       ///< y / z
  double sin_half_x = 0.0;  ///< sin of half the angle between the left and right edge planes
  double sin_half_y = 0.0;

  /// Radius of a sphere centred at `centre` (camera frame) that the box fits; uses the valid axes
  /// (both when neither or both are valid).
  [[nodiscard]] double radiusFor(const Eigen::Vector3d& centre) const;
  /// Centre of a sphere of `radius` that the box fits. An axis cut by the border takes its
  /// direction from `fallback_direction` (a ray, e.g. through the mask centroid).
  [[nodiscard]] Eigen::Vector3d centreFor(double radius, const Eigen::Vector3d& fallback_direction) const;
};

/// A box edge within `border_px` of the image border counts as cut by it.
[[nodiscard]] SphereBoxGeometry sphereBoxGeometry(const PixelBox& box, const core::CameraIntrinsics& intrinsics,
                                                  double border_px = 1.0);

/// The colour optical frame in the world from the joint state the frame was taken at:
/// world_T_base x FK(q) of `camera_frame` in `base_frame`.
[[nodiscard]] Eigen::Isometry3d cameraPoseInWorld(const core::RobotModel& model, const Eigen::VectorXd& q,
                                                  const Eigen::Isometry3d& world_T_base,
                                                  std::string_view camera_frame = "camera_color_optical_frame",
                                                  std::string_view base_frame = "base");

}  // namespace coharvest::perception
