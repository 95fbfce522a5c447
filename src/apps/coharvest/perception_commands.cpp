#include "perception_commands.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "coharvest/control/wood_map.hpp"
#include "coharvest/core/errors.hpp"
#include "coharvest/core/resource_paths.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/perception/detection_metrics.hpp"
#include "coharvest/perception/masked_depth_localizer.hpp"
#include "coharvest/perception/yolo_detector.hpp"

#include "cli_values.hpp"

namespace coharvest::apps {
namespace {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

constexpr const char* kShippedCfg = "models/yolo/apple.cfg";

struct DetectorOptions {
  std::string model;
  std::string weights;
  int input_size = 0;
  float confidence = 0.25F;
  float nms = 0.45F;
  int threads = 0;
  std::string backend = "cpu";
  bool strict_cfg = false;
  bool json = false;
};

void addDetectorOptions(CLI::App& command, DetectorOptions& o) {
  command.add_option(
      "--model", o.model,
      "Darknet .cfg (weights beside it, same stem) or .onnx (default: the shipped models/yolo/apple.cfg)");
  command.add_option("--weights", o.weights, "Darknet .weights when not beside the .cfg");
  command.add_option("--input-size", o.input_size,
                     "square network input in pixels, a multiple of 32 (default: the cfg's; required for ONNX)");
  command.add_option("--conf", o.confidence, "minimum box score, 0-1")->capture_default_str();
  command.add_option("--nms", o.nms, "NMS IoU threshold, (0, 1]")->capture_default_str();
  command.add_option("--threads", o.threads, "OpenCV threads (0: OpenCV's default)")->capture_default_str();
  command.add_option("--backend", o.backend, "cpu, cuda or cuda-fp16")->capture_default_str();
  command.add_flag("--strict-cfg", o.strict_cfg,
                   "refuse a cfg whose [yolo] sections lack thresh=0 / nms_threshold=0 instead of overriding them");
  command.add_flag("--json", o.json, "print JSON instead of text");
}

fs::path shippedModel() {
  try {
    return core::findDataFile(kShippedCfg);
  } catch (const core::InputError& error) {
    throw core::InputError(std::string("the shipped detector model is not there yet (") + error.what() +
                           "); train it with models/training/ (see models/yolo/README.md) or pass --model PATH.cfg");
  }
}

perception::YoloDetector makeDetector(const DetectorOptions& o, float confidence) {
  perception::YoloDetectorConfig config;
  config.model = o.model.empty() ? shippedModel() : fs::path(o.model);
  config.weights = o.weights;
  if (o.input_size != 0) {
    config.letterbox.input_width = o.input_size;
    config.letterbox.input_height = o.input_size;
  }
  config.confidence_threshold = confidence;
  config.nms_iou_threshold = o.nms;
  config.threads = o.threads;
  config.strict_cfg = o.strict_cfg;
  try {
    config.backend = perception::parseDnnBackend(o.backend);
    perception::YoloDetector detector(config);
    for (const std::string& warning : detector.warnings()) {
      std::cerr << "coharvest: warning: " << warning << "\n";
    }
    return detector;
  } catch (const std::invalid_argument& error) {
    throw UsageError(error.what());
  }
}

cv::Mat readColour(const fs::path& path) {
  cv::Mat image = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (image.empty()) {
    throw core::InputError("cannot read image '" + path.string() + "' (missing, or not a format OpenCV reads)");
  }
  return image;
}

ordered_json boxJson(const perception::Detection& d) {
  const auto r = [](double v) { return std::round(v * 100.0) / 100.0; };
  return ordered_json::array({r(d.box.x1), r(d.box.y1), r(d.box.x2), r(d.box.y2), std::round(d.score * 1e4) / 1e4});
}

void drawDetections(cv::Mat& image, const std::vector<perception::Detection>& detections) {
  for (const perception::Detection& d : detections) {
    const cv::Point top_left(static_cast<int>(std::lround(d.box.x1)), static_cast<int>(std::lround(d.box.y1)));
    const cv::Point bottom_right(static_cast<int>(std::lround(d.box.x2)) - 1,
                                 static_cast<int>(std::lround(d.box.y2)) - 1);
    cv::rectangle(image, top_left, bottom_right, cv::Scalar(255, 255, 0), 2);
    std::ostringstream label;
    label << std::fixed << std::setprecision(2) << d.score;
    cv::putText(image, label.str(), top_left + cv::Point(2, -4), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(255, 255, 0), 1);
  }
}

fs::path drawPath(const std::string& draw, const fs::path& image, std::size_t count) {
  if (count == 1) {
    return draw;
  }
  // Several images: OUT.png becomes OUT_<image stem>.png for each.
  const fs::path out(draw);
  return out.parent_path() / (out.stem().string() + "_" + image.stem().string() + out.extension().string());
}

int runDetect(const DetectorOptions& o, const std::vector<std::string>& images, const std::string& draw) {
  perception::YoloDetector detector = makeDetector(o, o.confidence);
  ordered_json list = ordered_json::array();
  for (const std::string& name : images) {
    cv::Mat image = readColour(name);
    const perception::DetectionResult result = detector.detect(image);
    if (o.json) {
      ordered_json boxes = ordered_json::array();
      for (const perception::Detection& d : result.detections) {
        boxes.push_back(boxJson(d));
      }
      list.push_back(ordered_json{{"image", name}, {"boxes", boxes}});
    } else {
      std::cout << name << ": " << result.detections.size() << " apple(s)\n";
      for (const perception::Detection& d : result.detections) {
        std::cout << std::fixed << std::setprecision(1) << "  [" << d.box.x1 << ", " << d.box.y1 << ", " << d.box.x2
                  << ", " << d.box.y2 << "] score " << std::setprecision(3) << d.score << "\n";
      }
    }
    if (!draw.empty()) {
      drawDetections(image, result.detections);
      const fs::path out = drawPath(draw, name, images.size());
      if (!cv::imwrite(out.string(), image)) {
        throw core::InputError("cannot write '" + out.string() + "'");
      }
    }
  }
  if (o.json) {
    std::cout << list.dump() << "\n";
  }
  return 0;
}

std::vector<fs::path> imagesIn(const fs::path& dir) {
  std::error_code error;
  if (!fs::is_directory(dir, error)) {
    throw core::InputError("image folder '" + dir.string() + "' does not exist");
  }
  std::vector<fs::path> images;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (entry.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp")) {
      images.push_back(entry.path());
    }
  }
  std::sort(images.begin(), images.end());
  if (images.empty()) {
    throw core::InputError("image folder '" + dir.string() + "' holds no .png/.jpg/.jpeg/.bmp images");
  }
  return images;
}

std::string readText(const fs::path& path) {
  std::ifstream file(path, std::ios::binary);
  std::ostringstream text;
  text << file.rdbuf();
  return text.str();
}

int runEvaluate(const DetectorOptions& o, const std::string& images_dir, const std::string& labels_dir, double iou) {
  // Average precision needs the whole score range: detect with a near-zero threshold and apply
  // --conf only for precision, recall and mean IoU.
  perception::YoloDetector detector = makeDetector(o, 0.001F);
  std::vector<perception::ImageEvaluation> evaluations;
  double seconds = 0.0;
  for (const fs::path& path : imagesIn(images_dir)) {
    const cv::Mat image = readColour(path);
    const auto start = std::chrono::steady_clock::now();
    perception::DetectionResult result = detector.detect(image);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    perception::ImageEvaluation evaluation;
    evaluation.predictions = std::move(result.detections);
    const fs::path label = fs::path(labels_dir) / (path.stem().string() + ".txt");
    std::error_code error;
    if (fs::is_regular_file(label, error)) {  // no label file: an image without apples (YOLO convention)
      evaluation.ground_truth = perception::parseYoloLabels(readText(label), image.cols, image.rows, label.string());
    }
    evaluations.push_back(std::move(evaluation));
  }
  const perception::DetectionMetrics m = perception::evaluateDetections(evaluations, iou, o.confidence);
  const double fps = seconds > 0.0 ? m.images / seconds : 0.0;
  if (o.json) {
    const ordered_json out{{"images", m.images},
                           {"ground_truth", m.ground_truth},
                           {"predictions", m.predictions},
                           {"true_positives", m.true_positives},
                           {"false_positives", m.false_positives},
                           {"false_negatives", m.false_negatives},
                           {"precision", m.precision},
                           {"recall", m.recall},
                           {"map50", m.average_precision},
                           {"mean_iou", m.mean_iou},
                           {"fps", fps},
                           {"iou_threshold", iou},
                           {"score_threshold", o.confidence}};
    std::cout << out.dump() << "\n";
    return 0;
  }
  std::cout << std::fixed << std::setprecision(4) << m.images << " images, " << m.ground_truth << " labelled apples, "
            << m.predictions << " detections at score >= " << o.confidence << "\n"
            << "  precision " << m.precision << "  recall " << m.recall << "  (TP " << m.true_positives << ", FP "
            << m.false_positives << ", FN " << m.false_negatives << ")\n"
            << "  mAP@" << std::setprecision(2) << iou << " " << std::setprecision(4) << m.average_precision
            << "  mean IoU of matches " << m.mean_iou << "\n"
            << "  " << std::setprecision(1) << fps << " frames/s (preprocessing + forward + NMS, "
            << (o.threads > 0 ? std::to_string(o.threads) : std::string("default")) << " threads)\n";
  return 0;
}

// ---- localize ------------------------------------------------------------------------------

Eigen::Isometry3d matrixPose(const nlohmann::json& value, const std::string& where) {
  if (!value.is_array() || value.size() != 4) {
    throw core::InputError(where + " must be a 4x4 row-major matrix [[r00, r01, r02, x], ..., [0, 0, 0, 1]]");
  }
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    if (!value[static_cast<std::size_t>(r)].is_array() || value[static_cast<std::size_t>(r)].size() != 4) {
      throw core::InputError(where + " row " + std::to_string(r) + " must hold 4 numbers");
    }
    for (int c = 0; c < 4; ++c) {
      m(r, c) = value[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)].get<double>();
    }
  }
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = m.topLeftCorner<3, 3>();
  pose.translation() = m.topRightCorner<3, 1>();
  if ((pose.linear().transpose() * pose.linear() - Eigen::Matrix3d::Identity()).norm() > 1e-4) {
    throw core::InputError(where + " has a rotation part that is not a rotation matrix");
  }
  return pose;
}

Eigen::Isometry3d positionRotationPose(const nlohmann::json& value, const std::string& where) {
  const auto vector = [&](const char* key, std::size_t n) {
    if (!value.contains(key) || !value[key].is_array() || value[key].size() != n) {
      throw core::InputError(where + "." + key + " must be a list of " + std::to_string(n) + " numbers");
    }
    return value[key].get<std::vector<double>>();
  };
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  const std::vector<double> p = vector("position", 3);
  pose.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
  if (value.contains("quaternion_wxyz")) {
    const std::vector<double> q = vector("quaternion_wxyz", 4);
    pose.linear() = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  } else if (value.contains("quaternion_xyzw")) {
    const std::vector<double> q = vector("quaternion_xyzw", 4);
    pose.linear() = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
  } else if (value.contains("rotation")) {
    const nlohmann::json& r = value["rotation"];
    ordered_json m = ordered_json::array();
    for (std::size_t i = 0; i < 3; ++i) {
      m.push_back(ordered_json::array({r.at(i).at(0), r.at(i).at(1), r.at(i).at(2), p[i]}));
    }
    m.push_back(ordered_json::array({0.0, 0.0, 0.0, 1.0}));
    return matrixPose(nlohmann::json::parse(m.dump()), where);
  } else {
    throw core::InputError(where + " needs 'quaternion_wxyz', 'quaternion_xyzw' or 'rotation' (3x3) beside 'position'");
  }
  return pose;
}

Eigen::Isometry3d poseField(const nlohmann::json& value, const std::string& where) {
  return value.is_array() ? matrixPose(value, where) : positionRotationPose(value, where);
}

struct FrameEntry {
  fs::path colour;
  fs::path depth;
  nlohmann::json camera;
  std::string where;
};

/// The frames in FRAME_DIR: a simulator dataset (images/, depth/, cameras.json with one entry per
/// image) or a single frame (color.png, depth.png, camera.json).
std::vector<FrameEntry> framesIn(const fs::path& dir, const std::string& only) {
  std::error_code error;
  std::vector<FrameEntry> frames;
  const fs::path cameras = dir / "cameras.json";
  const fs::path single = dir / "camera.json";
  const auto parse = [](const fs::path& path) {
    try {
      return nlohmann::json::parse(readText(path));
    } catch (const nlohmann::json::exception& e) {
      throw core::InputError("'" + path.string() + "' is not valid JSON: " + e.what());
    }
  };
  if (fs::is_regular_file(cameras, error)) {
    const nlohmann::json root = parse(cameras);
    // coharvest_sim --render-dataset lists its frames under "images"; hand-made files may say "frames".
    const nlohmann::json list = !root.is_object()          ? root
                                : root.contains("frames") ? root["frames"]
                                : root.contains("images") ? root["images"]
                                                          : root;
    const auto add = [&](const std::string& image, const nlohmann::json& entry, const std::string& where) {
      const fs::path name(image);
      if (!only.empty() && name.filename().string() != only && name.stem().string() != only) {
        return;
      }
      frames.push_back(
          FrameEntry{dir / "images" / name.filename(), dir / "depth" / (name.stem().string() + ".png"), entry, where});
    };
    if (list.is_array()) {
      for (std::size_t i = 0; i < list.size(); ++i) {
        const std::string where = cameras.string() + " entry " + std::to_string(i);
        if (!list[i].contains("image")) {
          throw core::InputError(where + " has no \"image\" (the file name under images/)");
        }
        add(list[i]["image"].get<std::string>(), list[i], where);
      }
    } else if (list.is_object()) {
      for (const auto& [image, entry] : list.items()) {
        add(image, entry, cameras.string() + " entry '" + image + "'");
      }
    } else {
      throw core::InputError(cameras.string() + " must hold a list of per-image entries or an object keyed by image");
    }
    if (frames.empty()) {
      throw core::InputError(cameras.string() + " lists no image" + (only.empty() ? "" : " named '" + only + "'"));
    }
  } else if (fs::is_regular_file(single, error)) {
    frames.push_back(FrameEntry{dir / "color.png", dir / "depth.png", parse(single), single.string()});
  } else {
    throw core::InputError("frame folder '" + dir.string() +
                           "' has neither cameras.json (simulator dataset: images/, depth/, cameras.json) nor "
                           "camera.json (one frame: color.png, depth.png, camera.json)");
  }
  return frames;
}

perception::RgbdFrame loadFrame(const FrameEntry& entry, const core::RobotModel& ur5) {
  const nlohmann::json& c = entry.camera;
  core::D435Parameters parameters;
  try {
    parameters.color =
        core::CameraIntrinsics{c.at("width").get<int>(), c.at("height").get<int>(), c.at("fx").get<double>(),
                               c.at("fy").get<double>(), c.at("cx").get<double>(),  c.at("cy").get<double>()};
  } catch (const nlohmann::json::exception&) {
    throw core::InputError(entry.where + " needs numbers width, height, fx, fy, cx, cy (colour intrinsics, pixels)");
  }
  parameters.validate(entry.where);
  perception::RgbdFrame frame{readColour(entry.colour), cv::Mat(), core::D435CameraModel(parameters),
                              Eigen::Isometry3d::Identity()};
  std::error_code error;
  if (fs::is_regular_file(entry.depth, error)) {
    frame.depth = cv::imread(entry.depth.string(), cv::IMREAD_UNCHANGED);
    if (frame.depth.type() != CV_16UC1) {
      throw core::InputError("depth image '" + entry.depth.string() + "' must be a 16-bit single-channel PNG (mm)");
    }
  } else {
    std::cerr << "coharvest: warning: no depth image '" << entry.depth.string() << "'; pinhole localization only\n";
  }
  try {
    if (c.contains("world_T_camera")) {
      frame.world_T_camera = poseField(c["world_T_camera"], entry.where + ".world_T_camera");
    } else if (c.contains("camera_pose")) {
      frame.world_T_camera = poseField(c["camera_pose"], entry.where + ".camera_pose");
    } else if (c.contains("camera_pose_world")) {  // the simulator's dataset entries
      frame.world_T_camera = poseField(c["camera_pose_world"], entry.where + ".camera_pose_world");
    } else if (c.contains("joint_positions")) {
      // The pose of the instant the frame was taken: FK of its joint state.
      const std::vector<double> q = c["joint_positions"].get<std::vector<double>>();
      if (static_cast<int>(q.size()) != ur5.dof()) {
        throw core::InputError(entry.where + ".joint_positions has " + std::to_string(q.size()) +
                               " values; the UR5 has " + std::to_string(ur5.dof()));
      }
      const Eigen::Isometry3d world_T_base = c.contains("world_T_base")
                                                 ? poseField(c["world_T_base"], entry.where + ".world_T_base")
                                                 : Eigen::Isometry3d::Identity();
      frame.world_T_camera =
          perception::cameraPoseInWorld(ur5, Eigen::Map<const Eigen::VectorXd>(q.data(), 6), world_T_base);
    } else {
      throw core::InputError(
          entry.where + " needs the camera pose: world_T_camera or camera_pose, or joint_positions (+ world_T_base)");
    }
  } catch (const nlohmann::json::exception& e) {
    throw core::InputError(entry.where + ": malformed pose: " + e.what());
  }
  return frame;
}

int runLocalize(const DetectorOptions& o, const std::string& frame_dir, const std::string& only) {
  perception::YoloDetector detector = makeDetector(o, o.confidence);
  const core::RobotModel ur5 = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  const perception::MaskedDepthLocalizer localizer;
  ordered_json list = ordered_json::array();
  for (const FrameEntry& entry : framesIn(frame_dir, only)) {
    const perception::RgbdFrame frame = loadFrame(entry, ur5);
    const perception::DetectionResult detections = detector.detect(frame.bgr);
    const std::vector<perception::AppleLocalization> apples = localizer.localizeAll(frame, detections.detections);
    ordered_json items = ordered_json::array();
    if (!o.json) {
      std::cout << entry.colour.string() << ": " << apples.size() << " apple(s)\n";
    }
    for (std::size_t i = 0; i < apples.size(); ++i) {
      const perception::AppleLocalization& a = apples[i];
      const auto r = [](double v) { return std::round(v * 1e4) / 1e4; };
      if (o.json) {
        items.push_back(ordered_json{
            {"box", boxJson(detections.detections[i])},
            {"position", {r(a.position_world.x()), r(a.position_world.y()), r(a.position_world.z())}},
            {"position_camera", {r(a.position_camera.x()), r(a.position_camera.y()), r(a.position_camera.z())}},
            {"diameter", r(a.diameter_m)},
            {"confidence", r(a.confidence)},
            {"method", perception::toString(a.method)},
            {"pinhole_reason", perception::toString(a.pinhole_reason)}});
      } else {
        std::cout << std::fixed << std::setprecision(4) << "  world [" << a.position_world.x() << ", "
                  << a.position_world.y() << ", " << a.position_world.z() << "] m, diameter " << std::setprecision(1)
                  << 1e3 * a.diameter_m << " mm, " << perception::toString(a.method) << ", confidence "
                  << std::setprecision(2) << a.confidence << "\n";
      }
    }
    list.push_back(ordered_json{{"image", entry.colour.string()}, {"apples", items}});
  }
  if (o.json) {
    std::cout << list.dump() << "\n";
  }
  return 0;
}

/// One piece of the true tree's wood: a capsule from a to b (`coharvest_sim --dump-tree`).
struct TrueWood {
  Eigen::Vector3d a;
  Eigen::Vector3d b;
  double radius = 0.0;
};

std::vector<TrueWood> readTreeWood(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw core::InputError("cannot open the tree file '" + path.string() + "' (write one with coharvest_sim --dump-tree FILE)");
  nlohmann::json tree;
  try {
    tree = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw core::InputError("tree file '" + path.string() + "' is not JSON: " + e.what());
  }
  if (!tree.contains("wood") || !tree["wood"].is_array()) {
    throw core::InputError("tree file '" + path.string() + "' has no \"wood\" list (coharvest_sim --dump-tree writes one)");
  }
  std::vector<TrueWood> wood;
  for (std::size_t i = 0; i < tree["wood"].size(); ++i) {
    const nlohmann::json& w = tree["wood"][i];
    try {
      const auto point = [&](const char* key) {
        const std::vector<double> v = w.at(key).get<std::vector<double>>();
        if (v.size() != 3) throw core::InputError("");
        return Eigen::Vector3d(v[0], v[1], v[2]);
      };
      wood.push_back({point("a"), point("b"), w.at("radius").get<double>()});
    } catch (const std::exception&) {
      throw core::InputError("tree file '" + path.string() + "': wood[" + std::to_string(i) +
                             "] needs a and b (3 numbers each, m) and radius (m)");
    }
  }
  return wood;
}

int runEvalWoodMap(const std::string& frame_dir, const std::string& tree_file, double voxel_m, double twig_width_m, bool json) {
  const std::vector<TrueWood> truth = readTreeWood(tree_file);
  control::WoodMapConfig config;
  config.voxel_size_m = voxel_m;
  config.twig_max_width_m = twig_width_m;
  try {
    config.validate();
  } catch (const std::invalid_argument& e) {
    throw core::InputError(std::string("--voxel-m / --twig-width-m: ") + e.what());
  }
  control::WoodMap map(config);
  const core::RobotModel ur5 = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
  std::size_t frames = 0;
  for (const FrameEntry& entry : framesIn(frame_dir, "")) {
    const perception::RgbdFrame frame = loadFrame(entry, ur5);
    if (frame.depth.empty()) continue;
    // The labelled boxes stand for the detector's: the map leaves apples' pixels out.
    std::vector<perception::PixelBox> apples;
    if (entry.camera.contains("apples") && entry.camera["apples"].is_array()) {
      for (const nlohmann::json& a : entry.camera["apples"]) {
        if (!a.contains("box_px")) continue;
        const std::vector<double> b = a["box_px"].get<std::vector<double>>();
        if (b.size() == 4) apples.push_back({b[0], b[1], b[2], b[3]});
      }
    }
    (void)map.insertFrame(frame.bgr, frame.depth, frame.camera.intrinsics(), frame.world_T_camera, apples);
    ++frames;
  }
  // Each voxel by the true wood nearest its centre: how thick that is, or none within 3 cm.
  constexpr double kNoWoodM = 0.03;
  struct Row {
    std::string name;
    double below_radius_m;
    std::size_t voxels = 0;
    std::size_t twigs = 0;
  };
  std::vector<Row> rows{{"r <= 6 mm (fruiting twigs)", 0.0061}, {"r 6-10 mm", 0.0101}, {"r 10-20 mm", 0.0201},
                        {"r > 20 mm (scaffolds, trunk)", 1e9}, {"no wood within 3 cm", -1.0}};
  for (const Eigen::Vector3d& v : map.map().voxelCentres()) {
    double gap = std::numeric_limits<double>::infinity();
    double radius = 0.0;
    for (const TrueWood& w : truth) {
      const Eigen::Vector3d ab = w.b - w.a;
      const double t = ab.squaredNorm() > 0.0 ? std::clamp((v - w.a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
      const double d = (v - (w.a + t * ab)).norm() - w.radius;
      if (d < gap) {
        gap = d;
        radius = w.radius;
      }
    }
    Row& row = gap > kNoWoodM ? rows.back()
                              : *std::find_if(rows.begin(), rows.end() - 1, [&](const Row& r) { return radius <= r.below_radius_m; });
    ++row.voxels;
    row.twigs += map.twig(v) ? 1 : 0;
  }
  if (json) {
    ordered_json out{{"frames", frames}, {"voxels", map.size()}, {"voxel_m", voxel_m}, {"twig_width_m", twig_width_m}};
    ordered_json list = ordered_json::array();
    for (const Row& r : rows) list.push_back(ordered_json{{"truth", r.name}, {"voxels", r.voxels}, {"called_twig", r.twigs}});
    out["by_truth"] = list;
    std::cout << out.dump() << "\n";
    return 0;
  }
  std::cout << frames << " frame(s), " << map.size() << " voxel(s) of " << 100.0 * voxel_m << " cm";
  if (twig_width_m > 0.0) std::cout << "; twigs: at most " << 1000.0 * twig_width_m << " mm wide, along a line";
  std::cout << "\n";
  for (const Row& r : rows) {
    std::cout << "  " << std::left << std::setw(30) << r.name << std::right << std::setw(7) << r.voxels << " voxel(s)";
    if (twig_width_m > 0.0) {
      std::cout << ", " << r.twigs << " called twig (" << std::fixed << std::setprecision(0)
                << (r.voxels > 0 ? 100.0 * r.twigs / r.voxels : 0.0) << " %)" << std::defaultfloat;
    }
    std::cout << "\n";
  }
  return 0;
}

}  // namespace

void addPerceptionCommands(CLI::App& app, CommandAction& action) {
  auto detect_options = std::make_shared<DetectorOptions>();
  auto images = std::make_shared<std::vector<std::string>>();
  auto draw = std::make_shared<std::string>();
  CLI::App* detect = app.add_subcommand("detect", "find apples in images with the YOLO detector");
  detect->add_option("images", *images, "images to run on (PNG, JPEG, ...)")->required();
  detect->add_option("--draw", *draw, "write the image with its boxes here (several images: OUT_<stem>.png)");
  addDetectorOptions(*detect, *detect_options);
  detect->footer("--json prints [{\"image\": path, \"boxes\": [[x1, y1, x2, y2, score], ...]}, ...] in pixels.");
  detect->callback([&action, detect_options, images, draw] {
    action = [detect_options, images, draw] { return runDetect(*detect_options, *images, *draw); };
  });

  auto localize_options = std::make_shared<DetectorOptions>();
  auto frame = std::make_shared<std::string>();
  auto only = std::make_shared<std::string>();
  CLI::App* localize = app.add_subcommand("localize", "detect and localize apples in 3-D in a saved RGB-D frame");
  localize->add_option("--frame", *frame, "frame folder (see below)")->required();
  localize->add_option("--image", *only, "in a dataset folder, only this image (file name or stem)");
  addDetectorOptions(*localize, *localize_options);
  localize->footer(
      "FRAME_DIR is a simulator dataset (images/*.png, depth/*.png uint16 mm, cameras.json) or one frame (color.png, "
      "depth.png, camera.json). Each camera entry: width, height, fx, fy, cx, cy and the camera pose as world_T_camera "
      "(4x4 row-major) or camera_pose {position, quaternion_wxyz | quaternion_xyzw | rotation}, or joint_positions "
      "(UR5, rad) with world_T_base. Positions are the apple centres in the world, metres.");
  localize->callback([&action, localize_options, frame, only] {
    action = [localize_options, frame, only] { return runLocalize(*localize_options, *frame, *only); };
  });

  auto eval_options = std::make_shared<DetectorOptions>();
  auto images_dir = std::make_shared<std::string>();
  auto labels_dir = std::make_shared<std::string>();
  auto iou = std::make_shared<double>(0.5);
  CLI::App* eval =
      app.add_subcommand("eval-detector", "precision, recall, mAP@0.5, mean IoU and frame rate of a detector");
  eval->add_option("--images", *images_dir, "folder of images")->required();
  eval->add_option("--labels", *labels_dir, "folder of YOLO labels <image stem>.txt (none: no apples)")->required();
  eval->add_option("--iou", *iou, "IoU a detection needs to match a label")->capture_default_str();
  addDetectorOptions(*eval, *eval_options);
  eval->footer("Precision, recall and mean IoU count detections scoring >= --conf; mAP uses every score.");
  auto wood_frames = std::make_shared<std::string>();
  auto wood_tree = std::make_shared<std::string>();
  auto wood_voxel = std::make_shared<double>(0.01);
  auto twig_width = std::make_shared<double>(0.012);
  auto wood_json = std::make_shared<bool>(false);
  CLI::App* wood = app.add_subcommand(
      "eval-wood-map", "the Grasp arm's wood map of a set of RGB-D frames against the true tree: where its voxels lie, which it calls twigs");
  wood->add_option("--frames", *wood_frames, "frame folder, as localize reads it (coharvest_sim --render-dataset)")->required();
  wood->add_option("--tree", *wood_tree, "the true tree (coharvest_sim --dump-tree FILE, the same scene and seed)")->required();
  wood->add_option("--voxel-m", *wood_voxel, "voxel edge, m (grasp_arm_orchard_row.yaml: 0.01)")->capture_default_str();
  wood->add_option("--twig-width-m", *twig_width, "widest wood a twig may look, m (0: tell no twigs)")->capture_default_str();
  wood->add_flag("--json", *wood_json, "one JSON object");
  wood->footer(
      "Each voxel is counted by the true wood nearest its centre (capsule surface): by that piece's radius, or as none "
      "within 3 cm (a reading that is no wood). A dataset's labelled boxes stand for the detector's.");
  wood->callback([&action, wood_frames, wood_tree, wood_voxel, twig_width, wood_json] {
    action = [wood_frames, wood_tree, wood_voxel, twig_width, wood_json] {
      return runEvalWoodMap(*wood_frames, *wood_tree, *wood_voxel, *twig_width, *wood_json);
    };
  });
  eval->callback([&action, eval_options, images_dir, labels_dir, iou] {
    action = [eval_options, images_dir, labels_dir, iou] {
      return runEvaluate(*eval_options, *images_dir, *labels_dir, *iou);
    };
  });
}

}  // namespace coharvest::apps
