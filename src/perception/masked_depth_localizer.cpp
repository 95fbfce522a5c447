#include "coharvest/perception/masked_depth_localizer.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>

namespace coharvest::perception {
namespace {

double medianOf(std::vector<double> values) {
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid), values.end());
  double median = values[mid];
  if (values.size() % 2 == 0) {
    median = 0.5 * (median + *std::max_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid)));
  }
  return median;
}

// 1.4826 x median absolute deviation: the standard deviation for Gaussian data.
double robustSigma(const std::vector<double>& values, double median) {
  std::vector<double> deviations;
  deviations.reserve(values.size());
  for (const double v : values) {
    deviations.push_back(std::abs(v - median));
  }
  return 1.4826 * medianOf(std::move(deviations));
}

Eigen::Vector3d unitRay(const core::D435CameraModel& camera, double x, double y) {
  // PixelBox coordinates put pixel centres at +0.5; the camera model at integers.
  return camera.backProject(x - 0.5, y - 0.5, 1.0).normalized();
}

// True when the sphere fit's inliers lie on a plane at least as tightly as on the sphere: a
// leaf that the colour mask took for the apple is flat, an apple's visible cap is curved (a
// plane misses a cap of lateral radius 0.7 R by about 0.1 R rms, 4 mm on a 75 mm apple).
bool fitsAPlaneBetter(const std::vector<Eigen::Vector3d>& near, double sphere_spread) {
  if (near.size() < 10) {
    return false;
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : near) {
    mean += p;
  }
  mean /= static_cast<double>(near.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : near) {
    covariance += (p - mean) * (p - mean).transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  const Eigen::Vector3d normal = solver.eigenvectors().col(0);  // smallest eigenvalue
  std::vector<double> distances;
  distances.reserve(near.size());
  for (const Eigen::Vector3d& p : near) {
    distances.push_back((p - mean).dot(normal));
  }
  return robustSigma(distances, medianOf(distances)) <= sphere_spread;
}

void checkFrame(const RgbdFrame& frame) {
  const core::CameraIntrinsics& k = frame.camera.intrinsics();
  if (frame.bgr.type() != CV_8UC3 || frame.bgr.cols != k.width || frame.bgr.rows != k.height) {
    throw std::invalid_argument("RgbdFrame.bgr must be CV_8UC3 of the camera's " + std::to_string(k.width) + "x" +
                                std::to_string(k.height) + "; it is " + std::to_string(frame.bgr.cols) + "x" +
                                std::to_string(frame.bgr.rows) + " of type " + std::to_string(frame.bgr.type()));
  }
  if (!frame.depth.empty() &&
      (frame.depth.type() != CV_16UC1 || frame.depth.cols != k.width || frame.depth.rows != k.height)) {
    throw std::invalid_argument("RgbdFrame.depth must be empty or CV_16UC1 of the camera's " + std::to_string(k.width) +
                                "x" + std::to_string(k.height) + " (depth aligned to colour); it is " +
                                std::to_string(frame.depth.cols) + "x" + std::to_string(frame.depth.rows) +
                                " of type " + std::to_string(frame.depth.type()));
  }
}

}  // namespace

const char* toString(LocalizationMethod method) { return method == LocalizationMethod::kDepth ? "depth" : "pinhole"; }

const char* toString(PinholeReason reason) {
  switch (reason) {
    case PinholeReason::kNone:
      return "none";
    case PinholeReason::kNoDepth:
      return "no_depth";
    case PinholeReason::kInconsistentDepth:
      return "inconsistent_depth";
  }
  return "unknown";
}

void MaskedDepthLocalizerConfig::validate() const {
  mask.validate();
  const auto require = [](bool ok, const char* field, double value, const char* range) {
    if (!ok) {
      throw std::invalid_argument(std::string("MaskedDepthLocalizerConfig.") + field + " is " + std::to_string(value) +
                                  "; it must lie in " + range);
    }
  };
  require(min_diameter_m > 0.0 && min_diameter_m < max_diameter_m, "min_diameter_m", min_diameter_m,
          "(0, max_diameter_m)");
  require(max_diameter_m <= 0.5, "max_diameter_m", max_diameter_m, "(min_diameter_m, 0.5]");
  require(nominal_diameter_m >= min_diameter_m && nominal_diameter_m <= max_diameter_m, "nominal_diameter_m",
          nominal_diameter_m, "[min_diameter_m, max_diameter_m]");
  require(min_depth_pixels >= 3, "min_depth_pixels", min_depth_pixels, "[3, inf)");
  require(min_depth_fraction >= 0.0 && min_depth_fraction <= 1.0, "min_depth_fraction", min_depth_fraction, "[0, 1]");
  require(max_spread_floor_m > 0.0, "max_spread_floor_m", max_spread_floor_m, "(0, inf)");
  require(max_spread_sigmas > 0.0, "max_spread_sigmas", max_spread_sigmas, "(0, inf)");
  require(outlier_sigmas >= 1.0, "outlier_sigmas", outlier_sigmas, "[1, inf)");
  require(min_inlier_fraction_without_colour >= 0.0 && min_inlier_fraction_without_colour <= 1.0,
          "min_inlier_fraction_without_colour", min_inlier_fraction_without_colour, "[0, 1]");
  require(max_fit_points >= 100, "max_fit_points", max_fit_points, "[100, inf)");
  require(max_lateral_fraction > 0.1 && max_lateral_fraction <= 1.0, "max_lateral_fraction", max_lateral_fraction,
          "(0.1, 1]");
}

MaskedDepthLocalizer::MaskedDepthLocalizer(const MaskedDepthLocalizerConfig& config) : config_(config) {
  config_.validate();
}

SphereBoxGeometry sphereBoxGeometry(const PixelBox& box, const core::CameraIntrinsics& k, double border_px) {
  SphereBoxGeometry g;
  g.x_valid = box.x1 > border_px && box.x2 < k.width - border_px;
  g.y_valid = box.y1 > border_px && box.y2 < k.height - border_px;
  // Edge angles of the planes through the optical centre; camera pixel u = x - 0.5 (see PixelBox).
  const double left = std::atan((box.x1 - 0.5 - k.cx) / k.fx);
  const double right = std::atan((box.x2 - 0.5 - k.cx) / k.fx);
  const double top = std::atan((box.y1 - 0.5 - k.cy) / k.fy);
  const double bottom = std::atan((box.y2 - 0.5 - k.cy) / k.fy);
  g.tan_x = std::tan(0.5 * (left + right));
  g.tan_y = std::tan(0.5 * (top + bottom));
  g.sin_half_x = std::sin(0.5 * (right - left));
  g.sin_half_y = std::sin(0.5 * (bottom - top));
  return g;
}

double SphereBoxGeometry::radiusFor(const Eigen::Vector3d& c) const {
  const double from_x = std::hypot(c.x(), c.z()) * sin_half_x;
  const double from_y = std::hypot(c.y(), c.z()) * sin_half_y;
  if (x_valid != y_valid) {
    return x_valid ? from_x : from_y;
  }
  return 0.5 * (from_x + from_y);
}

Eigen::Vector3d SphereBoxGeometry::centreFor(double radius, const Eigen::Vector3d& fallback_direction) const {
  const double fallback_tan_x = fallback_direction.x() / fallback_direction.z();
  const double fallback_tan_y = fallback_direction.y() / fallback_direction.z();
  // In the x-z plane the centre is R / sin_half_x from the optical centre along the bisector.
  const double z_x = radius / sin_half_x * std::cos(std::atan(tan_x));
  const double z_y = radius / sin_half_y * std::cos(std::atan(tan_y));
  double z = 0.5 * (z_x + z_y);
  if (x_valid != y_valid) {
    z = x_valid ? z_x : z_y;
  }
  return Eigen::Vector3d((x_valid ? tan_x : fallback_tan_x) * z, (y_valid ? tan_y : fallback_tan_y) * z, z);
}

AppleLocalization MaskedDepthLocalizer::pinhole(const RgbdFrame& frame, const PixelBox& box, const AppleMask& mask,
                                                std::optional<double> prior_diameter_m, PinholeReason reason) const {
  const double diameter =
      std::clamp(prior_diameter_m.value_or(config_.nominal_diameter_m), config_.min_diameter_m, config_.max_diameter_m);
  const SphereBoxGeometry geometry = sphereBoxGeometry(box, frame.camera.intrinsics());
  AppleLocalization out;
  out.method = LocalizationMethod::kPinhole;
  out.pinhole_reason = reason;
  out.position_camera = geometry.centreFor(0.5 * diameter, unitRay(frame.camera, box.centreX(), box.centreY()));
  out.position_world = frame.world_T_camera * out.position_camera;
  out.diameter_m = diameter;
  out.mask_pixels = mask.pixels;
  out.colour_separated = mask.colour_separated;
  // Below every depth result: the distance is only as good as the diameter guess.
  out.confidence = (prior_diameter_m ? 0.35 : 0.2) * (mask.colour_separated ? 1.0 : 0.8);
  return out;
}

AppleLocalization MaskedDepthLocalizer::localize(const RgbdFrame& frame, const PixelBox& box,
                                                 std::optional<double> prior_diameter_m) const {
  checkFrame(frame);
  if (prior_diameter_m && !(std::isfinite(*prior_diameter_m) && *prior_diameter_m > 0.0)) {
    throw std::invalid_argument("prior diameter is " + std::to_string(*prior_diameter_m) +
                                " m; it must be a positive number of metres");
  }
  const AppleMask mask = segmentApple(frame.bgr, box, config_.mask);
  if (frame.depth.empty()) {
    return pinhole(frame, box, mask, prior_diameter_m, PinholeReason::kNoDepth);
  }
  const core::D435CameraModel& camera = frame.camera;
  const SphereBoxGeometry geometry = sphereBoxGeometry(box, camera.intrinsics());
  const double min_radius = 0.5 * config_.min_diameter_m;
  const double max_radius = 0.5 * config_.max_diameter_m;
  const auto box_radius = [&](const Eigen::Vector3d& centre) {
    return std::clamp(geometry.radiusFor(centre), min_radius, max_radius);
  };

  std::vector<Eigen::Vector3d> surface;
  surface.reserve(static_cast<std::size_t>(mask.pixels));
  for (int y = 0; y < mask.roi.height; ++y) {
    const auto* mask_row = mask.mask.ptr<uchar>(y);
    const auto* depth_row = frame.depth.ptr<std::uint16_t>(mask.roi.y + y);
    for (int x = 0; x < mask.roi.width; ++x) {
      if (mask_row[x] == 0) {
        continue;
      }
      const int u = mask.roi.x + x;
      if (const std::optional<double> z = camera.decodeDepth(depth_row[u])) {
        surface.push_back(camera.backProject(u, mask.roi.y + y, *z));
      }
    }
  }
  const auto valid = static_cast<int>(surface.size());
  if (valid < config_.min_depth_pixels || valid < config_.min_depth_fraction * mask.pixels) {
    return pinhole(frame, box, mask, prior_diameter_m, PinholeReason::kNoDepth);
  }
  // A regular subsample bounds the cost for near apples (10^4 pixels at 0.4 m); a few thousand
  // points already average the noise far below the error targets.
  if (surface.size() > static_cast<std::size_t>(config_.max_fit_points)) {
    const std::size_t stride = surface.size() / static_cast<std::size_t>(config_.max_fit_points) + 1;
    std::vector<Eigen::Vector3d> kept;
    kept.reserve(surface.size() / stride + 1);
    for (std::size_t i = 0; i < surface.size(); i += stride) {
      kept.push_back(surface[i]);
    }
    surface = std::move(kept);
  }
  const auto fit_points = static_cast<int>(surface.size());

  // 1. Along the ray through the mask centroid.
  const Eigen::Vector3d ray = unitRay(camera, mask.centroid_x, mask.centroid_y);
  std::vector<double> ranges;
  ranges.reserve(surface.size());
  for (const Eigen::Vector3d& p : surface) {
    ranges.push_back(p.dot(ray));
  }
  // Start from the median visible point, R / sqrt(2) in front of the centre for a full disc.
  const double median_range = medianOf(ranges);
  double radius = box_radius(median_range * ray);
  double range = median_range + radius / std::sqrt(2.0);
  for (int iteration = 0; iteration < 3; ++iteration) {
    radius = box_radius(range * ray);
    std::vector<double> centres;
    centres.reserve(surface.size());
    const double max_lateral = config_.max_lateral_fraction * radius;
    for (const Eigen::Vector3d& p : surface) {
      const double along = p.dot(ray);
      const double lateral_sq = (p - along * ray).squaredNorm();
      if (lateral_sq <= max_lateral * max_lateral) {
        centres.push_back(along + std::sqrt(radius * radius - lateral_sq));
      }
    }
    if (static_cast<int>(centres.size()) < config_.min_depth_pixels) {
      return pinhole(frame, box, mask, prior_diameter_m, PinholeReason::kInconsistentDepth);
    }
    const double median = medianOf(centres);
    // Never reject tighter than the sensor's own noise: with few pixels the MAD can be tiny.
    const double limit = config_.outlier_sigmas * std::max(robustSigma(centres, median), camera.depthNoiseStd(median));
    std::vector<double> inliers;
    inliers.reserve(centres.size());
    for (const double c : centres) {
      if (std::abs(c - median) <= limit) {
        inliers.push_back(c);
      }
    }
    if (static_cast<int>(inliers.size()) < config_.min_depth_pixels) {
      return pinhole(frame, box, mask, prior_diameter_m, PinholeReason::kInconsistentDepth);
    }
    range = medianOf(inliers);
  }
  const Eigen::Vector3d along_ray = range * ray;

  // 2. Robust fit of a sphere of the box's radius to the surface points (Gauss-Newton with
  // Huber weights on the residuals |p - c| - R).
  Eigen::Vector3d centre = along_ray;
  std::vector<Eigen::Vector3d> inlier_points;
  std::vector<double> last_inliers;
  int used = 0;
  for (int iteration = 0; iteration < 8; ++iteration) {
    radius = box_radius(centre);
    std::vector<double> residuals;
    residuals.reserve(surface.size());
    for (const Eigen::Vector3d& p : surface) {
      residuals.push_back((p - centre).norm() - radius);
    }
    const double median = medianOf(residuals);
    const double sigma = std::max(robustSigma(residuals, median), camera.depthNoiseStd(centre.z()));
    const double reject = config_.outlier_sigmas * sigma;
    const double huber = 1.5 * sigma;
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    std::vector<double> inlier_residuals;
    inlier_residuals.reserve(residuals.size());
    inlier_points.clear();
    for (std::size_t i = 0; i < surface.size(); ++i) {
      const double r = residuals[i];
      if (std::abs(r) > reject) {
        continue;  // a leaf in front, background behind
      }
      inlier_residuals.push_back(r);
      inlier_points.push_back(surface[i]);
      const Eigen::Vector3d offset = surface[i] - centre;
      const double length = offset.norm();
      if (length < 1e-9) {
        continue;
      }
      const Eigen::Vector3d jacobian = -offset / length;  // d r / d c
      const double weight = std::abs(r) <= huber ? 1.0 : huber / std::abs(r);
      normal += weight * jacobian * jacobian.transpose();
      rhs -= weight * jacobian * r;
    }
    used = static_cast<int>(inlier_residuals.size());
    if (used < config_.min_depth_pixels) {
      return pinhole(frame, box, mask, prior_diameter_m, PinholeReason::kInconsistentDepth);
    }
    last_inliers = std::move(inlier_residuals);
    const Eigen::Vector3d step = normal.ldlt().solve(rhs);
    if (!step.allFinite()) {
      break;
    }
    centre += step;
    if (step.norm() < 2e-5) {
      break;
    }
  }
  const double spread = robustSigma(last_inliers, medianOf(last_inliers));
  // A fit that wandered off (a mask of mostly background, a flat leaf) is not trusted.
  if (!centre.allFinite() || (centre - along_ray).norm() > radius) {
    centre = along_ray;
  }
  const double max_spread =
      std::max(config_.max_spread_floor_m, config_.max_spread_sigmas * camera.depthNoiseStd(centre.z()));
  // Without a colour mask (the ellipse stands in), a leaf or branch in front shows up as many
  // points off the sphere, farther than the sensor's noise explains; then the depth cannot say
  // which surface is the apple.
  bool mixed_surfaces = false;
  if (!mask.colour_separated) {
    const double tolerance = 2.5 * std::max(camera.depthNoiseStd(centre.z()), 1e-3);
    int on_sphere = 0;
    for (const Eigen::Vector3d& p : surface) {
      on_sphere += std::abs((p - centre).norm() - radius) <= tolerance ? 1 : 0;
    }
    mixed_surfaces = on_sphere < config_.min_inlier_fraction_without_colour * fit_points;
  }
  if (spread > max_spread || mixed_surfaces || fitsAPlaneBetter(inlier_points, spread)) {
    return pinhole(frame, box, mask, prior_diameter_m, PinholeReason::kInconsistentDepth);
  }
  AppleLocalization out;
  out.method = LocalizationMethod::kDepth;
  out.position_camera = centre;
  out.position_world = frame.world_T_camera * centre;
  out.diameter_m = 2.0 * box_radius(centre);
  out.mask_pixels = mask.pixels;
  out.depth_pixels = used;
  out.depth_spread_m = spread;
  out.colour_separated = mask.colour_separated;
  const double coverage = std::min(1.0, static_cast<double>(valid) / (0.6 * std::max(1, mask.pixels)));
  out.confidence = (0.5 + 0.5 * coverage * (1.0 - spread / max_spread)) * (mask.colour_separated ? 1.0 : 0.8);
  return out;
}

std::vector<AppleLocalization> MaskedDepthLocalizer::localizeAll(const RgbdFrame& frame,
                                                                 const std::vector<Detection>& detections) const {
  std::vector<AppleLocalization> out;
  out.reserve(detections.size());
  for (const Detection& detection : detections) {
    out.push_back(localize(frame, detection.box));
  }
  return out;
}

Eigen::Isometry3d cameraPoseInWorld(const core::RobotModel& model, const Eigen::VectorXd& q,
                                    const Eigen::Isometry3d& world_T_base, std::string_view camera_frame,
                                    std::string_view base_frame) {
  return world_T_base * model.pose(q, camera_frame, base_frame);
}

}  // namespace coharvest::perception
