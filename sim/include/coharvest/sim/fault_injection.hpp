#pragma once

// Camera faults the simulator can inject for the scenario tests (issue 8): frames lost on the
// way (a USB/DDS hiccup) and depth holes on the fruit (the D435's stereo matcher fails on a
// glossy, textureless apple skin). Pure and seeded: whether a frame is dropped or an apple is
// holed depends only on the seed and the frame's identity, never on timing, so a scenario
// replays identically and a test can predict every decision.

#include <cstddef>
#include <cstdint>
#include <span>

namespace coharvest::sim {

struct CameraFaults {
  /// --drop-frames: each camera frame is dropped with this probability, in [0, 1). A dropped
  /// frame still takes its sequence_number, so receivers see the gap.
  double drop_frame_probability = 0.0;
  /// --depth-holes-on-apples: for each apple seen in a frame, with this probability (in [0, 1])
  /// the depth of `depth_hole_fraction` of its pixels is zeroed.
  double depth_hole_probability = 0.0;
  /// Share of a holed apple's pixels whose depth goes. 0.9 leaves 10 %: the masked-depth
  /// localizer needs 20 % of its mask with depth, so it must fall back to the pinhole model.
  double depth_hole_fraction = 0.9;
  std::uint64_t seed = 0;

  /// Throws std::invalid_argument naming the option (--drop-frames, --depth-holes-on-apples)
  /// or field, its value and the valid range.
  void validate() const;
  [[nodiscard]] bool dropsAny() const { return drop_frame_probability > 0.0; }
  [[nodiscard]] bool holesAny() const { return depth_hole_probability > 0.0; }
};

/// Whether the frame `sequence_number` (from 1) of camera `camera` (0 Grasp, 1 Search) is
/// dropped: a counter-based hash of (seed, camera, sequence number) below the probability.
[[nodiscard]] bool dropsFrame(const CameraFaults& faults, std::size_t camera, std::uint64_t sequence_number);

struct DepthHoleResult {
  int apples_seen = 0;            ///< distinct apples with at least one pixel in the frame
  int apples_holed = 0;           ///< of those, the ones whose depth was punched
  std::size_t pixels_zeroed = 0;  ///< pixels that had depth and now have none
};

/// Punches the depth holes of one frame in place. `object_id` holds the renderer's per-pixel
/// ids (makeObjectId), the same size as `depth`; `frame_key` identifies the frame (its render
/// seed), so that each frame draws its own apples and pixels. Throws std::invalid_argument
/// when the sizes differ.
DepthHoleResult punchDepthHoles(const CameraFaults& faults, std::span<std::uint16_t> depth,
                                std::span<const std::uint32_t> object_id, std::uint64_t frame_key);

}  // namespace coharvest::sim
