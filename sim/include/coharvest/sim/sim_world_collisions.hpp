#pragma once

#include <compare>
#include <map>
#include <string>

namespace coharvest::sim {

/// An arm link and what it touches, as the ground truth names them.
struct ContactPair {
  int arm = 0;        ///< kArmRoles index
  int link = -1;      ///< RobotModel link index
  std::string other;  ///< "trunk", "branch N", "ground", "bin", "<arm> arm <link>"
  auto operator<=>(const ContactPair&) const = default;
};

/// Turns per-step contacts into collisions: a pair's contacts belong to one episode until the
/// pair has been apart for longer than the quiet gap. A link grinding along a branch makes and
/// breaks contact every few steps; counted per contact it read as hundreds of collisions.
class CollisionEpisodes {
 public:
  /// Throws std::invalid_argument unless quiet_gap_s > 0.
  explicit CollisionEpisodes(double quiet_gap_s = 0.25);

  /// `pair` touches at sim time `time_s` (non-decreasing per pair). True when this begins a
  /// new episode: the first contact of the pair, or the first after a gap > quiet_gap_s.
  bool touch(const ContactPair& pair, double time_s);
  [[nodiscard]] int episodes() const { return episodes_; }
  [[nodiscard]] double quietGap() const { return quiet_gap_s_; }

 private:
  double quiet_gap_s_;
  std::map<ContactPair, double> last_touch_s_;
  int episodes_ = 0;
};

}  // namespace coharvest::sim
