#pragma once

// Human-readable views of coharvest messages for tools (`coharvest topic echo`): every field by
// its IDL name, enums by their IDL enumerator name. Camera images are summarized (byte and
// pixel counts, depth range), never dumped: a 640x480 frame is 1.5 MB of numbers nobody reads.

#include <string>

#include <nlohmann/json.hpp>

#include "coharvest/transport/message_traits.hpp"

namespace coharvest::transport {

#define COHARVEST_DECLARE_TO_JSON(Name) \
  [[nodiscard]] nlohmann::ordered_json toJson(const coharvest_msgs::msg::Name& message)

COHARVEST_DECLARE_TO_JSON(RgbdFrame);
COHARVEST_DECLARE_TO_JSON(Detections);
COHARVEST_DECLARE_TO_JSON(AppleObservations);
COHARVEST_DECLARE_TO_JSON(JointState);
COHARVEST_DECLARE_TO_JSON(JointCommand);
COHARVEST_DECLARE_TO_JSON(JointTrajectory);
COHARVEST_DECLARE_TO_JSON(ArmCommand);
COHARVEST_DECLARE_TO_JSON(ArmStatus);
COHARVEST_DECLARE_TO_JSON(PathRequest);
COHARVEST_DECLARE_TO_JSON(PathProposal);
COHARVEST_DECLARE_TO_JSON(GraphDelta);
COHARVEST_DECLARE_TO_JSON(GraphSnapshot);
COHARVEST_DECLARE_TO_JSON(FsmState);
COHARVEST_DECLARE_TO_JSON(Heartbeat);
COHARVEST_DECLARE_TO_JSON(SimClock);
COHARVEST_DECLARE_TO_JSON(SimGroundTruth);
COHARVEST_DECLARE_TO_JSON(GripperCommand);
COHARVEST_DECLARE_TO_JSON(GripperState);
COHARVEST_DECLARE_TO_JSON(EmergencyStop);

#undef COHARVEST_DECLARE_TO_JSON

/// Block-style YAML of a JSON value, in the layout of `ros2 topic echo`: one "key: value" per
/// line, nested mappings indented by two spaces, sequences of scalars in flow style
/// ("[0.1, 0.2]"), strings double-quoted (JSON escapes are valid YAML). Ends with a newline.
[[nodiscard]] std::string toYaml(const nlohmann::ordered_json& value);

}  // namespace coharvest::transport
