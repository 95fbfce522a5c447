#include "coharvest/control/in_image_picture.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace coharvest::control {
namespace {

std::optional<cv::Point> pixelOf(const Eigen::Vector3d& p, const core::CameraIntrinsics& k) {
  if (!p.allFinite() || p.z() <= 1e-6) return std::nullopt;
  return cv::Point(static_cast<int>(std::lround(k.fx * p.x() / p.z() + k.cx)),
                   static_cast<int>(std::lround(k.fy * p.y() / p.z() + k.cy)));
}

// The planner's square: half width ceil(max(fx, fy) * r / z) pixels (InImageRrtConnect).
void drawGripperSquare(cv::Mat& image, const Eigen::Vector3d& p, const core::CameraIntrinsics& k, double radius_m,
                       const cv::Scalar& colour) {
  const auto centre = pixelOf(p, k);
  if (!centre) return;
  const int half = static_cast<int>(std::ceil(std::max(k.fx, k.fy) * radius_m / p.z()));
  cv::rectangle(image, *centre - cv::Point(half, half), *centre + cv::Point(half, half), colour, 1);
  cv::drawMarker(image, *centre, colour, cv::MARKER_CROSS, 9, 1);
}

std::vector<std::string> wrap(const std::string& text, std::size_t width) {
  std::vector<std::string> lines;
  std::size_t at = 0;
  while (at < text.size()) {
    std::size_t end = std::min(text.size(), at + width);
    if (end < text.size()) {
      const std::size_t space = text.rfind(' ', end);
      if (space != std::string::npos && space > at) end = space;
    }
    lines.push_back(text.substr(at, end - at));
    at = end;
    while (at < text.size() && text[at] == ' ') ++at;
  }
  return lines;
}

}  // namespace

cv::Mat drawInImageAttempt(const cv::Mat& bgr, const cv::Mat& depth_mm, const core::CameraIntrinsics& intrinsics,
                           const InImageAttempt& attempt) {
  if (bgr.type() != CV_8UC3 || depth_mm.type() != CV_16UC1 || bgr.size() != depth_mm.size()) {
    throw std::invalid_argument("drawInImageAttempt: needs a CV_8UC3 colour image and a CV_16UC1 depth image of one "
                                "size (" + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) + " colour, " +
                                std::to_string(depth_mm.cols) + "x" + std::to_string(depth_mm.rows) + " depth)");
  }
  cv::Mat image = bgr.clone();
  const double blocking_mm = 1000.0 * (attempt.goal_camera.z() + attempt.clearance_m);
  for (int v = 0; v < image.rows; ++v) {
    const auto* depth = depth_mm.ptr<std::uint16_t>(v);
    auto* px = image.ptr<cv::Vec3b>(v);
    for (int u = 0; u < image.cols; ++u) {
      if (depth[u] == 0) {
        px[u] = cv::Vec3b(static_cast<std::uint8_t>((px[u][0] + 255) / 2), static_cast<std::uint8_t>(px[u][1] / 2),
                          static_cast<std::uint8_t>((px[u][2] + 255) / 2));
      } else if (depth[u] < blocking_mm) {
        px[u] = cv::Vec3b(static_cast<std::uint8_t>(px[u][0] / 2), static_cast<std::uint8_t>(px[u][1] / 2),
                          static_cast<std::uint8_t>((px[u][2] + 255) / 2));
      }
    }
  }
  if (const auto apple = pixelOf(attempt.apple_camera, intrinsics)) {
    const int r = static_cast<int>(std::lround(intrinsics.fx * attempt.apple_radius_m / attempt.apple_camera.z()));
    cv::circle(image, *apple, std::max(2, r), {255, 64, 0}, 2);
  }
  if (const auto green = pixelOf(attempt.green_camera, intrinsics)) {
    cv::circle(image, *green, 5, {0, 200, 0}, cv::FILLED);
  }
  drawGripperSquare(image, attempt.start_camera, intrinsics, attempt.gripper_radius_m, {255, 255, 255});
  drawGripperSquare(image, attempt.goal_camera, intrinsics, attempt.gripper_radius_m, {255, 255, 0});
  for (std::size_t i = 1; i < attempt.path_camera.size(); ++i) {
    const auto a = pixelOf(attempt.path_camera[i - 1], intrinsics);
    const auto b = pixelOf(attempt.path_camera[i], intrinsics);
    if (a && b) cv::line(image, *a, *b, {0, 255, 255}, 2);
  }
  int y = 16;
  for (const std::string& line : wrap(attempt.caption, 95)) {
    cv::putText(image, line, {5, y}, cv::FONT_HERSHEY_SIMPLEX, 0.38, {0, 0, 0}, 3);
    cv::putText(image, line, {5, y}, cv::FONT_HERSHEY_SIMPLEX, 0.38, {255, 255, 255}, 1);
    y += 14;
    if (y > image.rows - 4) break;
  }
  return image;
}

}  // namespace coharvest::control
