// coharvest_sim: the simulated orchard, two UR5 arms and their wrist D435s.
//
// Streaming (the default): the simulated arms and cameras over Fast DDS (coharvest::sim_node).
// Offline modes (no middleware): --render-dataset writes a detector training set, --snapshot
// writes both cameras' frames.
#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>

#include "coharvest/core/d435_camera_model.hpp"
#include "coharvest/core/errors.hpp"
#include "coharvest/core/resource_paths.hpp"
#include "coharvest/core/robot_model.hpp"
#include "coharvest/sim/dataset.hpp"
#include "coharvest/sim/orchard_geometry.hpp"
#include "coharvest/sim/rgbd_renderer.hpp"
#include "coharvest/sim/scene.hpp"
#include "coharvest/sim/sim_node.hpp"
#include "coharvest/sim/tree_generator.hpp"
#include "coharvest/transport/participant.hpp"

namespace {

using namespace coharvest;

/// Exit code of usage and configuration errors (a bad flag, scene, camera or profile).
constexpr int kUsageError = 2;

volatile std::sig_atomic_t stop_signal = 0;
volatile std::sig_atomic_t pause_toggles = 0;
extern "C" void onStopSignal(int) { stop_signal = 1; }
extern "C" void onPauseSignal(int) { pause_toggles = pause_toggles + 1; }

/// --profile: a shipped profile's name, or a profile file.
std::filesystem::path resolveProfile(const std::string& value) {
  if (value.empty()) {
    return transport::resolveProfileFileFromEnvironment("");
  }
  if (value == "localhost") return core::findDataFile(transport::kLocalhostProfile);
  if (value == "field") return core::findDataFile(transport::kFieldProfile);
  if (value == "discovery_server") return core::findDataFile(transport::kDiscoveryServerProfile);
  try {
    return transport::resolveProfileFile(value, "");
  } catch (const core::InputError&) {
    throw core::InputError("--profile '" + value +
                           "' is neither a shipped profile (localhost, field, discovery_server) nor an existing "
                           "Fast DDS profile file");
  }
}

int stream(const sim::SceneDescription& scene, const core::RobotModel& model, const core::D435CameraModel& camera,
           sim::SimNodeOptions options, const std::string& profile, bool bench) {
  options.profile_file = resolveProfile(profile);
  sim::SimNode node(scene, model, camera, options, std::cout);
  std::signal(SIGINT, onStopSignal);
  std::signal(SIGTERM, onStopSignal);
  std::signal(SIGUSR1, onPauseSignal);
  std::sig_atomic_t toggles_seen = 0;
  sim::SimNodeControls controls;
  controls.stop_requested = [] { return stop_signal != 0; };
  controls.toggle_requested = [&toggles_seen] {
    if (pause_toggles == toggles_seen) return false;
    toggles_seen = pause_toggles;
    return true;
  };
  const sim::SimNodeSummary summary = node.run(controls);
  if (bench) {
    const double wall = summary.wall_time_s > 0.0 ? summary.wall_time_s : 1.0;
    std::cout << "coharvest_sim bench: scene " << scene.name << ", " << summary.sim_time_s << " s of sim time in "
              << summary.wall_time_s << " s wall: real-time factor " << summary.realTimeFactor() << ", "
              << static_cast<double>(summary.frames_published) / 2.0 / wall << " frames/s per camera ("
              << summary.frames_published << " frames of both cameras at " << options.camera_hz
              << " Hz sim time), loop waited " << summary.render_wait_s << " s for the renderer" << std::endl;
  }
  std::cout << "coharvest_sim: stopped at sim t=" << summary.sim_time_s << " s" << std::endl;
  return 0;
}

void writeTree(const sim::Tree& tree, const std::string& file) {
  std::ofstream out(file);
  if (!out) throw core::InputError("--dump-tree: cannot write '" + file + "'");
  out.precision(5);
  out << std::fixed;
  const auto xyz = [&](const Eigen::Vector3d& p) { out << "[" << p.x() << ", " << p.y() << ", " << p.z() << "]"; };
  out << "{\"wood\": [";
  for (std::size_t i = 0; i < tree.wood.size(); ++i) {
    out << (i == 0 ? "\n  " : ",\n  ") << "{\"a\": ";
    xyz(tree.wood[i].a);
    out << ", \"b\": ";
    xyz(tree.wood[i].b);
    out << ", \"radius\": " << tree.wood[i].radius_m << "}";
  }
  out << "],\n \"apples\": [";
  for (std::size_t i = 0; i < tree.apples.size(); ++i) {
    out << (i == 0 ? "\n  " : ",\n  ") << "{\"centre\": ";
    xyz(tree.apples[i].centre);
    out << ", \"radius\": " << tree.apples[i].radius_m << "}";
  }
  out << "]}\n";
  if (!out) throw core::InputError("--dump-tree: writing '" + file + "' failed");
  std::cout << "coharvest_sim: wrote " << tree.wood.size() << " wood segments and " << tree.apples.size()
            << " apples to " << file << "\n";
}

void writeSnapshot(const sim::SceneDescription& scene, const core::RobotModel& model,
                   const core::D435CameraModel& camera, const std::filesystem::path& directory) {
  std::error_code error;
  std::filesystem::create_directories(directory, error);
  if (error) {
    throw core::InputError("snapshot directory '" + directory.string() + "' cannot be created: " + error.message());
  }
  const sim::Tree tree = sim::buildTree(scene);
  const sim::RenderScene static_scene = sim::makeStaticScene(scene, tree);
  std::vector<sim::RenderPrimitive> moving;
  for (const sim::Apple& apple : tree.apples) {
    sim::appendApple(moving, apple, apple.centre, true);
  }
  std::array<Eigen::VectorXd, 2> q;
  for (const sim::ArmRole role : sim::kArmRoles) {
    const auto r = static_cast<std::size_t>(role == sim::ArmRole::kGrasp ? 0 : 1);
    q[r] = Eigen::Map<const Eigen::VectorXd>(scene.arm(role).initial_q.data(), 6);
    sim::appendArm(moving, model, scene.arm(role).world_T_base, q[r], static_cast<int>(r));
  }
  sim::RgbdRenderer renderer(camera);
  for (const sim::ArmRole role : sim::kArmRoles) {
    const auto r = static_cast<std::size_t>(role == sim::ArmRole::kGrasp ? 0 : 1);
    const Eigen::Isometry3d pose = sim::armCameraPose(model, scene.arm(role).world_T_base, q[r]);
    const sim::RenderedFrame frame = renderer.render(static_scene, moving, pose, sim::SensorEffects{}, r + 1);
    const core::CameraIntrinsics& k = frame.intrinsics;
    const std::string stem = (directory / std::string(sim::armRoleName(role))).string();
    const cv::Mat bgr(k.height, k.width, CV_8UC3, const_cast<std::uint8_t*>(frame.bgr.data()));
    const cv::Mat depth(k.height, k.width, CV_16UC1, const_cast<std::uint16_t*>(frame.depth.data()));
    if (!cv::imwrite(stem + "_color.png", bgr) || !cv::imwrite(stem + "_depth.png", depth)) {
      throw core::InputError("cannot write PNGs under '" + directory.string() + "'");
    }
    std::cout << "coharvest_sim: wrote " << stem << "_color.png and " << stem << "_depth.png\n";
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"coharvest_sim: a simulated apple orchard with two UR5 arms (Search arm, Grasp arm) and their "
               "wrist RealSense D435 cameras"};
  app.set_version_flag("--version", "coharvest_sim 0.1.0");
  std::string scene_file;
  std::optional<std::uint64_t> seed;
  std::string dataset_dir;
  int count = 100;
  int images_per_tree = 10;
  std::string snapshot_dir;
  std::string camera_file;
  sim::SimNodeOptions stream_options;
  std::string profile;
  app.add_option("--scene", scene_file, "scene YAML (shipped: sim/scenes/orchard_row.yaml, paper_two_apples.yaml)")
      ->required();
  app.add_option("--seed", seed, "tree seed; replaces the scene's tree.seed");
  auto* dataset = app.add_option("--render-dataset", dataset_dir,
                                 "write a YOLO training set to DIR (images/, labels/, depth/, cameras.json, hidden.txt)");
  app.add_option("--count", count, "images to write in dataset mode")->check(CLI::PositiveNumber)->needs(dataset);
  app.add_option("--images-per-tree", images_per_tree, "dataset mode: a new tree (next seed) after this many images")
      ->check(CLI::PositiveNumber)
      ->needs(dataset);
  app.add_option("--snapshot", snapshot_dir, "write each camera's frame at the scene's initial joint positions to DIR");
  app.add_option("--camera", camera_file, "camera YAML (default: D435 colour 640x480 with aligned depth)");
  std::string tree_file;
  app.add_option("--dump-tree", tree_file,
                 "write the scene's tree (its wood as capsules a-b with a radius, its apples as spheres, world "
                 "frame, metres) to FILE as JSON, for checking what the arms map against the truth");
  auto* group = app.add_option_group("streaming", "streaming mode (the default without --render-dataset/--snapshot)");
  group->add_option("--rtf", stream_options.real_time_factor,
                    "real-time factor: 1 real time, > 1 faster, 0 as fast as possible (rendering may hold it lower)")
      ->capture_default_str();
  group->add_option("--camera-hz", stream_options.camera_hz, "frames per second of sim time of each wrist camera; 0: none")
      ->capture_default_str();
  group->add_option("--domain", stream_options.domain_id, "DDS domain id")
      ->capture_default_str()
      ->check(CLI::Range(0, transport::kMaxDomainId));
  group->add_option("--profile", profile,
                    "Fast DDS profile: localhost | field | discovery_server | FILE (default: $COHARVEST_DDS_PROFILE, "
                    "else localhost)");
  group->add_option("--duration-s", stream_options.duration_s, "stop after this much sim time (0: until SIGINT/SIGTERM)")
      ->capture_default_str();
  group->add_flag("--paused", stream_options.start_paused, "start with sim time stopped (SIGUSR1 toggles pause)");
  auto* drop_frames =
      group->add_option("--drop-frames", stream_options.faults.drop_frame_probability,
                        "fault injection: drop each camera frame with probability P in [0, 1) (seeded by --seed; "
                        "dropped frames keep their sequence_number, so receivers see the gaps)")
          ->capture_default_str();
  auto* depth_holes =
      group->add_option("--depth-holes-on-apples", stream_options.faults.depth_hole_probability,
                        "fault injection: for each apple in a frame, with probability P in [0, 1] zero the depth of "
                        "90 % of its pixels (the localizer must then fall back to the pinhole model)")
          ->capture_default_str();
  bool bench = false;
  group->add_flag("--bench", bench,
                  "benchmark: stream as fast as possible (--rtf 0) for --duration-s (default 20) and report the "
                  "real-time factor reached with the cameras at --camera-hz");
  app.footer(
      "Streaming publishes rt/<arm>/camera/rgbd, joint_states (125 Hz), gripper_state (20 Hz), rt/sim/clock (50 Hz), "
      "rt/sim/ground_truth (5 Hz and on changes), rt/sim/heartbeat, and takes rt/<arm>/joint_command (POSITION), "
      "joint_trajectory and gripper_command; stamps are sim time. SIGINT/SIGTERM stop it.\n"
      "Exit codes: 0 ok, 2 bad usage or configuration (the message names the file, line and field or the "
      "option), 1 any other failure.");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    const int code = app.exit(error);
    return code == 0 ? 0 : kUsageError;
  }
  try {
    const bool streaming = dataset_dir.empty() && snapshot_dir.empty() && tree_file.empty();
    const sim::SceneDescription scene = sim::loadSceneFile(scene_file, seed);
    const core::RobotModel model = core::RobotModel::fromUrdfFile(core::findDataFile("models/ur5/ur5.urdf"));
    const core::D435CameraModel camera =
        camera_file.empty() ? core::D435CameraModel::color640x480() : core::D435CameraModel::fromYamlFile(camera_file);
    if (!streaming && (drop_frames->count() > 0 || depth_holes->count() > 0)) {
      throw core::InputError(
          "--drop-frames and --depth-holes-on-apples apply to streaming mode only; drop --render-dataset/--snapshot "
          "or the fault options");
    }
    if (streaming) {
      stream_options.world.render_seed = seed.value_or(scene.tree.seed);
      stream_options.faults.seed = stream_options.world.render_seed;
      if (bench) {
        stream_options.real_time_factor = 0.0;
        if (stream_options.duration_s == 0.0) stream_options.duration_s = 20.0;
      }
      return stream(scene, model, camera, stream_options, profile, bench);
    }
    if (!tree_file.empty()) {
      writeTree(sim::buildTree(scene), tree_file);
    }
    if (!snapshot_dir.empty()) {
      writeSnapshot(scene, model, camera, snapshot_dir);
    }
    if (!dataset_dir.empty()) {
      sim::DatasetOptions options;
      options.directory = dataset_dir;
      options.count = count;
      options.seed = seed.value_or(scene.tree.seed);
      options.images_per_tree = images_per_tree;
      const sim::DatasetSummary summary = sim::writeDataset(scene, model, camera, options, &std::cout);
      std::cout << "coharvest_sim: wrote " << summary.images << " images to " << dataset_dir << " ("
                << summary.labelled_apples << " labelled apples, " << summary.hidden_apples
                << " seen less than 25 % and listed in hidden.txt, " << summary.rejected_poses
                << " unreachable poses resampled)\n";
    }
    return 0;
  } catch (const core::InputError& error) {
    std::cerr << "coharvest_sim: " << error.what() << "\n";
    return kUsageError;
  } catch (const std::invalid_argument& error) {
    std::cerr << "coharvest_sim: " << error.what() << "\n";
    return kUsageError;
  } catch (const std::exception& error) {
    std::cerr << "coharvest_sim: unexpected error: " << error.what() << "\n";
  }
  return 1;
}
