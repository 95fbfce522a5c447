#include "coharvest/control/in_image_picture.hpp"

#include <stdexcept>

#include <gtest/gtest.h>

namespace coharvest::control {
namespace {

const core::CameraIntrinsics kIntrinsics{160, 120, 150.0, 150.0, 80.0, 60.0};

struct Scene {
  cv::Mat bgr{120, 160, CV_8UC3, cv::Scalar(100, 100, 100)};
  cv::Mat depth{120, 160, CV_16UC1, cv::Scalar(2000)};
  InImageAttempt attempt;
  Scene() {
    attempt.apple_camera = {0.0, 0.0, 0.8};
    attempt.goal_camera = {0.0, 0.0, 0.7};
    attempt.start_camera = {-0.2, 0.0, 0.7};
    attempt.green_camera = {-0.25, 0.0, 0.7};
    attempt.gripper_radius_m = 0.01;
  }
};

TEST(InImagePictureTest, TintsUnknownAndBlockingDepthAndLeavesTheRestAsItWas) {
  Scene s;
  s.depth(cv::Rect(140, 100, 10, 10)).setTo(0);    // no depth: unknown
  s.depth(cv::Rect(10, 100, 10, 10)).setTo(600);   // nearer than goal 0.7 + clearance 0.05
  s.depth(cv::Rect(40, 100, 10, 10)).setTo(760);   // behind that: not blocking
  const cv::Mat picture = drawInImageAttempt(s.bgr, s.depth, kIntrinsics, s.attempt);
  ASSERT_EQ(picture.size(), s.bgr.size());
  ASSERT_EQ(picture.type(), CV_8UC3);
  const cv::Vec3b unknown = picture.at<cv::Vec3b>(105, 145);
  EXPECT_GT(unknown[0], 150);  // magenta: blue and red up, green down
  EXPECT_GT(unknown[2], 150);
  EXPECT_LT(unknown[1], 60);
  const cv::Vec3b blocking = picture.at<cv::Vec3b>(105, 15);
  EXPECT_GT(blocking[2], 150);  // red
  EXPECT_LT(blocking[0], 60);
  EXPECT_EQ(picture.at<cv::Vec3b>(105, 45), cv::Vec3b(100, 100, 100));
  // The input is not drawn on.
  EXPECT_EQ(s.bgr.at<cv::Vec3b>(105, 145), cv::Vec3b(100, 100, 100));
}

TEST(InImagePictureTest, DrawsThePathAndTheGoalSquareWhereThePlannerPutsThem) {
  Scene s;
  s.attempt.path_camera = {{-0.2, 0.1, 0.7}, {0.2, 0.1, 0.7}};  // row v = 60 + 150 * 0.1 / 0.7 = 81.4
  const cv::Mat picture = drawInImageAttempt(s.bgr, s.depth, kIntrinsics, s.attempt);
  EXPECT_EQ(picture.at<cv::Vec3b>(81, 100), cv::Vec3b(0, 255, 255));  // yellow, between the ends
  EXPECT_EQ(picture.at<cv::Vec3b>(90, 100), cv::Vec3b(100, 100, 100));
  // Goal square: half width ceil(150 * 0.01 / 0.7) = 3 px round pixel (80, 60), cyan.
  EXPECT_EQ(picture.at<cv::Vec3b>(63, 80), cv::Vec3b(255, 255, 0));
  EXPECT_EQ(picture.at<cv::Vec3b>(60, 83), cv::Vec3b(255, 255, 0));
}

TEST(InImagePictureTest, RefusesImagesOfDifferentSizes) {
  Scene s;
  const cv::Mat small(60, 80, CV_16UC1, cv::Scalar(1000));
  EXPECT_THROW((void)drawInImageAttempt(s.bgr, small, kIntrinsics, s.attempt), std::invalid_argument);
  const cv::Mat float_depth(120, 160, CV_32FC1, cv::Scalar(1.0));
  EXPECT_THROW((void)drawInImageAttempt(s.bgr, float_depth, kIntrinsics, s.attempt), std::invalid_argument);
}

}  // namespace
}  // namespace coharvest::control
