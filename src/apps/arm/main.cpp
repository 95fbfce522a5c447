// coharvest_arm: one process per arm (--role grasp|search). See arm_node.hpp.
#include <atomic>
#include <csignal>
#include <iostream>

#include <CLI/CLI.hpp>

#include "coharvest/control/arm_config.hpp"
#include "coharvest/core/errors.hpp"

#include "arm_node.hpp"

namespace {

std::atomic<bool> g_stop{false};

void onSignal(int) { g_stop.store(true); }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "coharvest_arm: one arm of the two-arm harvester (Grasp or Search) as its own process: camera ingest, YOLO "
      "inference on the newest frame, localization into world observations, and a control thread that executes the "
      "coordinator's commands (scan, move along waypoints, approach and grasp, verify, place, retreat, stop) over the "
      "arm driver (sim: coharvest_sim over DDS)"};
  std::string role;
  std::string config_file;
  std::string scene_file;
  coharvest::apps::ArmNodeOptions options;
  app.add_option("--role", role, "grasp or search")->required()->check(CLI::IsMember({"grasp", "search"}));
  app.add_option("--config", config_file, "arm config YAML (deploy/config/grasp_arm.yaml, search_arm.yaml)")
      ->required();
  app.add_option("--scene", scene_file,
                 "simulator scene YAML: take the arm's base pose and initial joints from its arms.<role> block");
  app.add_option("--domain", options.domain_id, "DDS domain id")->capture_default_str()->check(CLI::Range(0, 232));
  app.add_option("--profile,--dds-profile", options.dds_profile,
                 "Fast DDS profile XML (default: $COHARVEST_DDS_PROFILE, else the shipped localhost profile)");
  app.add_option("--connect-timeout", options.connect_timeout_s,
                 "wall seconds to wait for the simulator's joint states before giving up")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--connect-pictures", options.connect_picture_dir,
                 "Search arm: write a picture of each In-Image RRT-Connect attempt (the frame it planned on, the "
                 "gripper's squares, unknown and blocking depth, the path) into this directory");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    const int code = app.exit(error);
    return code == 0 ? 0 : 2;
  }

  try {
    options.config = coharvest::control::loadArmConfig(config_file);
    if (!scene_file.empty()) coharvest::control::applyScene(options.config, scene_file);
    if (coharvest::control::toString(options.config.role) != role) {
      throw coharvest::core::InputError(config_file + ": field 'role' is '" +
                                        coharvest::control::toString(options.config.role) +
                                        "' but --role is '" + role + "'; pass the config of the " + role + " arm");
    }
  } catch (const coharvest::core::InputError& error) {
    std::cerr << "coharvest_arm: " << error.what() << "\n";
    return 2;
  }

  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  try {
    coharvest::apps::ArmNode node(std::move(options));
    return node.run(g_stop);
  } catch (const coharvest::core::InputError& error) {
    std::cerr << "coharvest_arm: " << error.what() << "\n";
    return 2;
  } catch (const std::invalid_argument& error) {
    std::cerr << "coharvest_arm: " << error.what() << "\n";
    return 2;
  } catch (const std::exception& error) {
    std::cerr << "coharvest_arm: " << error.what() << "\n";
    return 1;
  }
}
