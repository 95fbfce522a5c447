#pragma once

#include <CLI/CLI.hpp>

#include "kinematics_commands.hpp"

namespace coharvest::apps {

/// `coharvest graph` (inspect and export an apple graph journal file: summary, --json, --dot,
/// --png), `coharvest plan-in-image` (In-Image RRT-Connect on one depth image) and
/// `coharvest plan-joints` (a collision-checked, timed joint move).
void addPlanningCommands(CLI::App& app, CommandAction& action);

}  // namespace coharvest::apps
