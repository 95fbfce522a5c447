#include "coharvest/sim/fault_injection.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "coharvest/sim/random.hpp"
#include "coharvest/sim/render_geometry.hpp"

namespace coharvest::sim {
namespace {

// Distinct salts keep the three decisions independent even for equal counters.
constexpr std::uint64_t kDropSalt = 0xD50F5A1EULL;
constexpr std::uint64_t kAppleSalt = 0xA9913E5ULL;
constexpr std::uint64_t kPixelSalt = 0x91CE15ULL;

std::string format(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

double uniformOf(std::uint64_t seed, std::uint64_t salt, std::uint64_t a, std::uint64_t b) {
  return unitFromBits(mix64(mix64(mix64(seed ^ salt) + a) + b));
}

}  // namespace

void CameraFaults::validate() const {
  if (!std::isfinite(drop_frame_probability) || drop_frame_probability < 0.0 || drop_frame_probability >= 1.0) {
    throw std::invalid_argument("--drop-frames is " + format(drop_frame_probability) +
                                "; give the probability of dropping each camera frame in [0, 1), e.g. 0.3");
  }
  if (!std::isfinite(depth_hole_probability) || depth_hole_probability < 0.0 || depth_hole_probability > 1.0) {
    throw std::invalid_argument("--depth-holes-on-apples is " + format(depth_hole_probability) +
                                "; give the probability that an apple in a frame loses its depth in [0, 1], e.g. 1");
  }
  if (!std::isfinite(depth_hole_fraction) || depth_hole_fraction <= 0.0 || depth_hole_fraction > 1.0) {
    throw std::invalid_argument("depth_hole_fraction is " + format(depth_hole_fraction) + "; it must lie in (0, 1]");
  }
}

bool dropsFrame(const CameraFaults& faults, std::size_t camera, std::uint64_t sequence_number) {
  if (!faults.dropsAny()) {
    return false;
  }
  return uniformOf(faults.seed, kDropSalt, camera, sequence_number) < faults.drop_frame_probability;
}

DepthHoleResult punchDepthHoles(const CameraFaults& faults, std::span<std::uint16_t> depth,
                                std::span<const std::uint32_t> object_id, std::uint64_t frame_key) {
  if (depth.size() != object_id.size()) {
    throw std::invalid_argument("punchDepthHoles: depth has " + std::to_string(depth.size()) +
                                " pixels but object_id has " + std::to_string(object_id.size()));
  }
  DepthHoleResult result;
  if (!faults.holesAny()) {
    return result;
  }
  // A frame shows a handful of apples: a short list beats a map, and apple pixels come in runs,
  // so the last lookup is usually the answer.
  struct Decision {
    std::uint32_t id;
    bool holed;
  };
  std::vector<Decision> decisions;
  std::size_t last = 0;  // index into decisions; valid once decisions is not empty
  for (std::size_t i = 0; i < depth.size(); ++i) {
    const std::uint32_t id = object_id[i];
    if (objectCategory(id) != ObjectCategory::kApple) {
      continue;
    }
    if (decisions.empty() || decisions[last].id != id) {
      last = decisions.size();
      for (std::size_t d = 0; d < decisions.size(); ++d) {
        if (decisions[d].id == id) {
          last = d;
          break;
        }
      }
      if (last == decisions.size()) {
        const bool holed =
            uniformOf(faults.seed, kAppleSalt, frame_key, objectIndex(id)) < faults.depth_hole_probability;
        decisions.push_back({id, holed});
        ++result.apples_seen;
        result.apples_holed += holed ? 1 : 0;
      }
    }
    if (!decisions[last].holed || depth[i] == 0) {
      continue;
    }
    if (uniformOf(faults.seed, kPixelSalt, frame_key, i) < faults.depth_hole_fraction) {
      depth[i] = 0;
      ++result.pixels_zeroed;
    }
  }
  return result;
}

}  // namespace coharvest::sim
