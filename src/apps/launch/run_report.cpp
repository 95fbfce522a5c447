#include "run_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <numeric>
#include <sstream>
#include <utility>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "coharvest/core/errors.hpp"

namespace coharvest::apps::launch {

namespace {

double seconds(const m::Time& t) { return static_cast<double>(t.sec()) + static_cast<double>(t.nanosec()) * 1e-9; }

std::string fixed(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, value);
  return buffer;
}

std::string htmlEscape(const std::string& text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// A stable colour per state name, so the same state looks the same in every run.
cv::Scalar stateColour(const std::string& state) {
  static const std::map<std::string, cv::Scalar> known{
      {"IDLE", {200, 200, 200}},          {"SCANNING", {230, 160, 60}},        {"SELECTING_TARGET", {180, 180, 120}},
      {"SELECTING_BLUE", {180, 180, 120}}, {"TRAVERSING", {80, 170, 80}},       {"REGISTERING", {200, 120, 200}},
      {"APPROACHING", {40, 120, 230}},     {"VERIFYING", {60, 200, 230}},       {"PLACING", {40, 40, 200}},
      {"WAITING_FOR_WORK", {235, 235, 235}}, {"RECOVERING", {0, 140, 255}},     {"OFFLINE", {60, 60, 60}},
      {"EMERGENCY_STOPPED", {0, 0, 140}},  {"FINISHED", {120, 220, 120}},      {"CONNECTING", {200, 80, 40}}};
  const auto it = known.find(state);
  if (it != known.end()) return it->second;
  const std::size_t h = std::hash<std::string>{}(state);
  return {static_cast<double>(h & 0xFFU), static_cast<double>((h >> 8) & 0xFFU), static_cast<double>((h >> 16) & 0xFFU)};
}

std::string roleName(m::ArmRole role) { return role == m::ARM_ROLE_GRASP ? "grasp" : "search"; }

nlohmann::ordered_json ratio(std::size_t numerator, std::size_t denominator) {
  return denominator > 0U ? nlohmann::ordered_json(static_cast<double>(numerator) / static_cast<double>(denominator))
                          : nlohmann::ordered_json(nullptr);
}

}  // namespace

nlohmann::ordered_json percentiles(std::vector<double> values) {
  nlohmann::ordered_json j;
  j["count"] = values.size();
  if (values.empty()) {
    for (const char* key : {"p50", "p90", "max", "mean"}) j[key] = nullptr;
    return j;
  }
  std::sort(values.begin(), values.end());
  // Nearest rank: an actual sample, so a p90 of few samples is never an invented value.
  auto rank = [&](double p) {
    const auto index = static_cast<std::size_t>(std::ceil(p * static_cast<double>(values.size())));
    return values[std::clamp<std::size_t>(index, 1U, values.size()) - 1U];
  };
  j["p50"] = rank(0.5);
  j["p90"] = rank(0.9);
  j["max"] = values.back();
  j["mean"] = std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
  return j;
}

void RunMonitor::onClock(const m::SimClock& clock) {
  sim_time_s_ = seconds(clock.stamp());
  rtf_ = clock.real_time_factor();
}

int RunMonitor::reachableApplesPicked() const {
  return static_cast<int>(std::count_if(in_bin_.begin(), in_bin_.end(), [&](std::uint64_t id) {
    const auto apple = true_apples_.find(id);
    return apple != true_apples_.end() && apple->second.reachable;
  }));
}

void RunMonitor::onGroundTruth(const m::SimGroundTruth& truth) {
  const double now = seconds(truth.stamp());
  if (!sim_time_s_ || now > *sim_time_s_) sim_time_s_ = now;
  apples_total_ = static_cast<int>(truth.apples().size());
  apples_reachable_ = 0;
  apples_dropped_ = 0;
  for (const m::GroundTruthApple& apple : truth.apples()) {
    if (apple.reachable_by_grasp_arm()) ++apples_reachable_;
    TrueApple& known = true_apples_[apple.id()];
    known.reachable = apple.reachable_by_grasp_arm();
    // Arms see apples where they hang; a grasped one travels with the cup and is no target.
    if (apple.state() == m::APPLE_TRUTH_STATE_HANGING && !apple.picked()) {
      known.x = apple.position().x();
      known.y = apple.position().y();
      known.z = apple.position().z();
    }
    if (apple.in_bin()) {
      if (in_bin_.insert(apple.id()).second) {
        // A cycle: from the harvest's start (the coordinator's first state) or the last pick.
        const double from = in_bin_.size() == 1U ? harvest_start_s_.value_or(0.0) : last_pick_s_;
        cycle_times_s_.push_back(std::max(0.0, now - from));
        last_pick_s_ = now;
      }
    } else if (apple.state() == m::APPLE_TRUTH_STATE_DROPPED) {
      ++apples_dropped_;
    }
  }
  search_collisions_ = truth.search_collisions();
  grasp_collisions_ = truth.grasp_collisions();
}

void RunMonitor::onFsmState(const m::FsmState& state) {
  const std::string& full = state.state();
  const std::size_t colon = full.find(':');
  const std::string arm = colon == std::string::npos ? std::string("coordinator") : full.substr(0, colon);
  const std::string name = colon == std::string::npos ? full : full.substr(colon + 1);
  const double t = seconds(state.stamp());
  if (!harvest_start_s_) harvest_start_s_ = t;
  if (current_[arm] == name) return;
  current_[arm] = name;
  timeline_.push_back({arm, name, t});
  if (name == "SCANNING") pending_moment_[arm] = "scan_start";
  if (arm == "grasp" && name == "APPROACHING") pending_moment_[arm] = "approach_start";
}

void RunMonitor::onObservations(const m::AppleObservations& observations) {
  const std::string arm = roleName(observations.observing_arm());
  const double delay = simTime() - seconds(observations.stamp());
  if (clockSeen()) observation_delay_s_[arm].push_back(delay);
  for (const m::AppleObservation& apple : observations.apples()) {
    observed_.push_back({arm, apple.position().x(), apple.position().y(), apple.position().z(), delay});
  }
}

void RunMonitor::enableSnapshots(const std::filesystem::path& dir, int max) {
  snapshot_dir_ = dir;
  snapshot_max_ = std::max(0, max);
}

void RunMonitor::onFrame(const std::string& arm, const m::RgbdFrame& frame) {
  if (!snapshotsWanted() || pending_moment_.count(arm) == 0U) return;  // copying frames costs: only when needed
  if (frame.width() == 0U || frame.height() == 0U ||
      frame.bgr8().size() != static_cast<std::size_t>(frame.width()) * frame.height() * 3U) {
    return;
  }
  Frame kept{frame.sequence_number(), seconds(frame.stamp()), static_cast<int>(frame.width()),
             static_cast<int>(frame.height()), frame.bgr8()};
  const auto waiting = detections_waiting_.find(arm);
  if (waiting != detections_waiting_.end() && waiting->second.frame_sequence() == kept.sequence) {
    const m::Detections detections = waiting->second;
    detections_waiting_.erase(waiting);
    saveSnapshot(arm, pending_moment_[arm], kept, detections);
    return;
  }
  std::deque<Frame>& recent = frames_[arm];
  recent.push_back(std::move(kept));
  while (recent.size() > 6U) recent.pop_front();
}

void RunMonitor::onDetections(const std::string& arm, const m::Detections& detections) {
  if (clockSeen()) detection_delay_s_[arm].push_back(simTime() - seconds(detections.stamp()));
  if (!snapshotsWanted() || pending_moment_.count(arm) == 0U) return;
  std::deque<Frame>& recent = frames_[arm];
  for (const Frame& frame : recent) {
    if (frame.sequence == detections.frame_sequence()) {
      const Frame copy = frame;
      saveSnapshot(arm, pending_moment_[arm], copy, detections);
      return;
    }
  }
  // The frame is on another topic and may come later: wait for it (the newest detections win).
  detections_waiting_[arm] = detections;
}

void RunMonitor::saveSnapshot(const std::string& arm, const std::string& moment_ref, const Frame& frame,
                              const m::Detections& detections) {
  const std::string moment = moment_ref;  // callers pass pending_moment_'s own entry, erased below
  pending_moment_.erase(arm);
  frames_.erase(arm);
  detections_waiting_.erase(arm);
  cv::Mat image = cv::Mat(frame.height, frame.width, CV_8UC3, const_cast<std::uint8_t*>(frame.bgr.data())).clone();
  const double sx = detections.image_width() > 0U ? frame.width / static_cast<double>(detections.image_width()) : 1.0;
  const double sy = detections.image_height() > 0U ? frame.height / static_cast<double>(detections.image_height()) : 1.0;
  for (const m::Detection& d : detections.detections()) {
    const cv::Point a(static_cast<int>(d.x_min() * sx), static_cast<int>(d.y_min() * sy));
    const cv::Point b(static_cast<int>(d.x_max() * sx), static_cast<int>(d.y_max() * sy));
    cv::rectangle(image, a, b, {0, 255, 255}, 2);
    cv::putText(image, fixed(d.score(), 2), {a.x, std::max(12, a.y - 4)}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                {0, 255, 255}, 1);
  }
  cv::putText(image, arm + " " + moment + " t=" + fixed(frame.stamp_s, 2) + " s, " +
                         std::to_string(detections.detections().size()) + " detection(s)",
              {6, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1);
  const std::string file = "camera_" + std::to_string(snapshots_.size() + 1U) + "_" + arm + "_" + moment + ".png";
  if (!cv::imwrite((snapshot_dir_ / file).string(), image)) {
    snapshot_max_ = 0;  // a report without pictures beats a run that stops for one
    return;
  }
  snapshots_.push_back({file, arm, moment, frame.stamp_s, detections.detections().size()});
}

void RunMonitor::onGraspCommand(const m::ArmCommand& command) { grasp_commands_[command.command_id()] = command.type(); }

void RunMonitor::onGraspStatus(const m::ArmStatus& status) {
  // A false pick: the arm reported a successful grasp, and its vacuum sensor holds nothing.
  if (status.result() != m::COMMAND_RESULT_SUCCEEDED) return;
  const auto it = grasp_commands_.find(status.active_command_id());
  if (it == grasp_commands_.end() || it->second != m::ARM_COMMAND_TYPE_APPROACH_AND_GRASP) return;
  if (!judged_.insert(status.active_command_id()).second) return;
  if (!status.holding_apple()) ++false_picks_;
}

std::string RunMonitor::currentStates() const {
  std::string out;
  for (const auto& [arm, state] : current_) out += (out.empty() ? "" : " ") + arm + ":" + state;
  return out;
}

std::string RunMonitor::progressLine(double wall_s) const {
  std::string line = "sim " + (sim_time_s_ ? fixed(*sim_time_s_, 1) + " s" : std::string("(no clock yet)"));
  const int others = applesPicked() - reachableApplesPicked();
  line += ", rtf " + fixed(rtf_, 2) + " | picked " + std::to_string(reachableApplesPicked()) + "/" +
          std::to_string(apples_reachable_) + " reachable" + (others > 0 ? " +" + std::to_string(others) + " other(s)" : "") +
          " (" + std::to_string(apples_total_) + " apples, " + std::to_string(apples_dropped_) + " dropped)";
  const std::string states = currentStates();
  if (!states.empty()) line += " | " + states;
  line += " | wall " + fixed(wall_s, 0) + " s";
  return line;
}

nlohmann::ordered_json RunMonitor::toJson(const Meta& meta) const {
  nlohmann::ordered_json j;
  j["scene"] = meta.scene;
  j["seed"] = meta.seed ? nlohmann::ordered_json(*meta.seed) : nlohmann::ordered_json(nullptr);
  j["apples_total"] = apples_total_;
  j["apples_reachable"] = apples_reachable_;
  j["apples_picked"] = applesPicked();
  j["apples_picked_reachable"] = reachableApplesPicked();
  j["apples_dropped"] = apples_dropped_;
  j["false_picks"] = false_picks_;
  j["pick_rate_of_reachable"] =
      apples_reachable_ > 0 ? nlohmann::ordered_json(static_cast<double>(reachableApplesPicked()) / apples_reachable_)
                            : nlohmann::ordered_json(nullptr);
  j["cycle_times_s"] = cycle_times_s_;
  j["mean_cycle_s"] = cycle_times_s_.empty()
                          ? nlohmann::ordered_json(nullptr)
                          : nlohmann::ordered_json(std::accumulate(cycle_times_s_.begin(), cycle_times_s_.end(), 0.0) /
                                                   static_cast<double>(cycle_times_s_.size()));
  j["sim_time_s"] = simTime();
  j["wall_time_s"] = meta.wall_time_s;
  j["real_time_factor"] = meta.wall_time_s > 0.0 ? simTime() / meta.wall_time_s : 0.0;
  j["collisions"] = collisions();
  j["search_collisions"] = search_collisions_;
  j["grasp_collisions"] = grasp_collisions_;
  j["exit_reason"] = meta.exit_reason;
  j["domain"] = meta.domain;
  j["restarts"] = meta.restarts;
  j["crashes"] = meta.crashes;
  // Detection quality against ground truth, over every apple either arm published.
  std::size_t true_positives = 0;
  std::map<std::string, std::size_t> per_arm_total;
  std::map<std::string, std::size_t> per_arm_tp;
  std::map<std::string, std::set<std::uint64_t>> per_arm_found;
  std::set<std::uint64_t> found;
  std::vector<double> errors;
  for (const SeenApple& seen : observed_) {
    ++per_arm_total[seen.arm];
    double best = std::numeric_limits<double>::infinity();
    std::uint64_t best_id = 0;
    for (const auto& [id, apple] : true_apples_) {
      const double d = std::hypot(seen.x - apple.x, seen.y - apple.y, seen.z - apple.z);
      if (d < best) {
        best = d;
        best_id = id;
      }
    }
    if (best <= kDetectionMatchRadiusM) {
      ++true_positives;
      ++per_arm_tp[seen.arm];
      errors.push_back(best);
      found.insert(best_id);
      per_arm_found[seen.arm].insert(best_id);
    }
  }
  auto reachableFound = [&](const std::set<std::uint64_t>& ids) {
    return static_cast<std::size_t>(std::count_if(ids.begin(), ids.end(), [&](std::uint64_t id) {
      const auto it = true_apples_.find(id);
      return it != true_apples_.end() && it->second.reachable;
    }));
  };
  const auto reachable = static_cast<std::size_t>(std::max(0, apples_reachable_));
  j["detection_match_radius_m"] = kDetectionMatchRadiusM;
  j["observations_total"] = observed_.size();
  j["observations_true_positive"] = true_positives;
  j["detection_precision"] = ratio(true_positives, observed_.size());
  j["apples_observed"] = found.size();
  j["apples_reachable_observed"] = reachableFound(found);
  // Recall's denominator is the reachable apples (the sim does not say which were visible).
  j["detection_recall_of_reachable"] = ratio(reachableFound(found), reachable);
  const nlohmann::ordered_json localization = percentiles(errors);
  j["localization_error_p50_m"] = localization["p50"];
  j["localization_error_p90_m"] = localization["p90"];
  j["localization_error_max_m"] = localization["max"];
  j["localization_error_m"] = localization;
  nlohmann::ordered_json per_arm = nlohmann::ordered_json::object();
  for (const char* name : {"grasp", "search"}) {
    const std::string arm(name);
    per_arm[arm] = {{"observations", per_arm_total[arm]},
                    {"true_positive", per_arm_tp[arm]},
                    {"precision", ratio(per_arm_tp[arm], per_arm_total[arm])},
                    {"recall_of_reachable", ratio(reachableFound(per_arm_found[arm]), reachable)}};
  }
  j["detection_per_arm"] = per_arm;
  // Latencies the bus shows: capture stamp to the launcher's receipt, in sim time (resolution:
  // the sim clock's publication period). Per-stage times inside the arms are not published.
  nlohmann::ordered_json latency = nlohmann::ordered_json::object();
  for (const char* name : {"grasp", "search"}) {
    const std::string arm(name);
    latency["frame_to_observations_received_" + arm] = percentiles(observation_delay_s_.count(arm) != 0U ? observation_delay_s_.at(arm) : std::vector<double>{});
    latency["frame_to_detections_received_" + arm] = percentiles(detection_delay_s_.count(arm) != 0U ? detection_delay_s_.at(arm) : std::vector<double>{});
  }
  j["perception_latency_sim_s"] = latency;
  // How long each FSM state lasted (sim s): the coordinator-level stage latencies.
  std::map<std::string, std::vector<double>> durations;
  std::map<std::string, const FsmSegment*> open;
  for (const FsmSegment& segment : timeline_) {
    const auto previous = open.find(segment.arm);
    if (previous != open.end()) {
      durations[previous->second->arm + ":" + previous->second->state].push_back(segment.start_s - previous->second->start_s);
    }
    open[segment.arm] = &segment;
  }
  nlohmann::ordered_json stages = nlohmann::ordered_json::object();
  for (auto& [state, values] : durations) stages[state] = percentiles(values);
  j["fsm_state_durations_sim_s"] = stages;
  nlohmann::ordered_json snapshots = nlohmann::ordered_json::array();
  for (const CameraSnapshot& snap : snapshots_) {
    snapshots.push_back({{"file", snap.file}, {"arm", snap.arm}, {"moment", snap.moment}, {"stamp_s", snap.stamp_s},
                         {"detections", snap.detections}});
  }
  j["camera_snapshots"] = snapshots;
  nlohmann::ordered_json timeline = nlohmann::ordered_json::array();
  for (const FsmSegment& s : timeline_) timeline.push_back({{"arm", s.arm}, {"state", s.state}, {"start_s", s.start_s}});
  j["fsm_timeline"] = timeline;
  return j;
}

void writeTimelinePng(const std::vector<FsmSegment>& timeline, double end_s, const std::filesystem::path& path) {
  const int width = 1000;
  const int left = 90;
  const int right = 20;
  const int band = 36;
  std::vector<std::string> arms;
  std::vector<std::string> states;
  for (const FsmSegment& s : timeline) {
    if (std::find(arms.begin(), arms.end(), s.arm) == arms.end()) arms.push_back(s.arm);
    if (std::find(states.begin(), states.end(), s.state) == states.end()) states.push_back(s.state);
  }
  const double start_s = timeline.empty() ? 0.0 : timeline.front().start_s;
  const double span = std::max(1e-3, end_s - start_s);
  const int legend_rows = static_cast<int>((states.size() + 3) / 4);
  const int height = 40 + static_cast<int>(arms.size()) * (band + 12) + 30 + legend_rows * 20 + 10;
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(image, "FSM states over sim time (s)", {10, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {0, 0, 0}, 1);
  auto x_of = [&](double t) { return left + static_cast<int>((t - start_s) / span * (width - left - right)); };
  for (std::size_t a = 0; a < arms.size(); ++a) {
    const int top = 40 + static_cast<int>(a) * (band + 12);
    cv::putText(image, arms[a], {10, top + band / 2 + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {0, 0, 0}, 1);
    std::vector<const FsmSegment*> mine;
    for (const FsmSegment& s : timeline) {
      if (s.arm == arms[a]) mine.push_back(&s);
    }
    for (std::size_t i = 0; i < mine.size(); ++i) {
      const double until = i + 1 < mine.size() ? mine[i + 1]->start_s : end_s;
      const int x0 = x_of(mine[i]->start_s);
      const int x1 = std::max(x0 + 1, x_of(until));
      cv::rectangle(image, {x0, top}, {x1, top + band}, stateColour(mine[i]->state), cv::FILLED);
    }
    cv::rectangle(image, {left, top}, {width - right, top + band}, {0, 0, 0}, 1);
  }
  const int axis_y = 40 + static_cast<int>(arms.size()) * (band + 12);
  for (int k = 0; k <= 5; ++k) {
    const double t = start_s + span * k / 5.0;
    cv::putText(image, fixed(t, 1), {x_of(t) - 12, axis_y + 12}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1);
  }
  for (std::size_t i = 0; i < states.size(); ++i) {
    const int x = 10 + static_cast<int>(i % 4) * 245;
    const int y = axis_y + 30 + static_cast<int>(i / 4) * 20;
    cv::rectangle(image, {x, y - 10}, {x + 14, y + 2}, stateColour(states[i]), cv::FILLED);
    cv::putText(image, states[i], {x + 20, y}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1);
  }
  if (!cv::imwrite(path.string(), image)) {
    throw core::InputError("coharvest_launch: cannot write '" + path.string() + "' (is the directory writable?)");
  }
}

void writeReportHtml(const nlohmann::ordered_json& report, const std::filesystem::path& dir) {
  std::ofstream out(dir / "report.html");
  out << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>coharvest run: "
      << htmlEscape(report.value("scene", "")) << "</title>\n"
      << "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
         "td,th{border:1px solid #ccc;padding:4px 10px;text-align:left}img{max-width:100%;border:1px solid #ddd}"
         "</style></head><body>\n";
  out << "<h1>coharvest run</h1>\n<table>\n";
  for (const auto& [key, value] : report.items()) {
    if (key == "fsm_timeline" || key == "camera_snapshots") continue;
    out << "<tr><th>" << htmlEscape(key) << "</th><td>" << htmlEscape(value.dump()) << "</td></tr>\n";
  }
  out << "</table>\n";
  const std::vector<std::pair<std::string, std::string>> pictures{
      {"graph.png", "The final graph (red: registered by the Grasp arm, blue: seen only by the Search arm, green: "
                    "waypoints and apples verified empty)"},
      {"timeline.png", "Both arms' FSM states over sim time"}};
  for (const auto& [file, caption] : pictures) {
    if (!std::filesystem::exists(dir / file)) continue;
    out << "<h2>" << htmlEscape(caption) << "</h2>\n<img src=\"" << file << "\" alt=\"" << file << "\">\n";
  }
  if (report.contains("camera_snapshots") && report["camera_snapshots"].is_array() &&
      !report["camera_snapshots"].empty()) {
    out << "<h2>Camera frames with detection boxes at key moments</h2>\n";
    for (const auto& snap : report["camera_snapshots"]) {
      const std::string file = snap.value("file", "");
      if (file.empty() || !std::filesystem::exists(dir / file)) continue;
      out << "<figure><img src=\"" << htmlEscape(file) << "\" alt=\"" << htmlEscape(file) << "\"><figcaption>"
          << htmlEscape(snap.value("arm", "") + " arm, " + snap.value("moment", "") + ", frame at " +
                        fixed(snap.value("stamp_s", 0.0), 2) + " s, " +
                        std::to_string(snap.value("detections", 0)) + " detection(s)")
          << "</figcaption></figure>\n";
    }
  }
  std::vector<std::string> connect_pictures;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(dir / "connect", error)) {
    if (entry.path().extension() == ".png") connect_pictures.push_back(entry.path().filename().string());
  }
  if (!connect_pictures.empty()) {
    // connect_<request>_<candidate>: in the order the Search arm made them.
    std::sort(connect_pictures.begin(), connect_pictures.end(), [](const std::string& a, const std::string& b) {
      return std::make_pair(a.size(), a) < std::make_pair(b.size(), b);
    });
    out << "<h2>The Search arm's In-Image RRT-Connect attempts</h2>\n<p>Each is the frame it planned on: magenta "
           "has no depth (never free), red lies nearer than the goal's depth plus the clearance, blue is the lone "
           "apple, green its green node; the white and cyan squares are the gripper at the start and the goal; "
           "yellow is the path found.</p>\n";
    for (const std::string& file : connect_pictures) {
      out << "<figure><img src=\"connect/" << htmlEscape(file) << "\" alt=\"" << htmlEscape(file)
          << "\"><figcaption>" << htmlEscape(file) << "</figcaption></figure>\n";
    }
  }
  out << "<p>Logs of every process are in <code>logs/</code>; the machine-readable figures in "
         "<code>report.json</code>.</p>\n</body></html>\n";
}

namespace {

// report.json holds nulls where a figure is unknown (no clock, no picks): say "?" rather than 0.
std::string number(const nlohmann::ordered_json& report, const char* key, int digits) {
  const auto it = report.find(key);
  if (it == report.end() || !it->is_number()) return "?";
  return it->is_number_integer() || it->is_number_unsigned() ? std::to_string(it->get<long long>())
                                                             : fixed(it->get<double>(), digits);
}

std::string exitReasonInWords(const std::string& reason) {
  if (reason == "finished") return "finished: every reachable apple picked or proven unpickable";
  if (reason == "timeout") return "timeout: the sim-time limit (--timeout-s) was reached";
  if (reason == "wall_timeout") return "wall_timeout: the wall-time limit (--wall-timeout-s) was reached";
  if (reason == "interrupted") return "interrupted (Ctrl-C or SIGTERM)";
  if (reason.rfind("crash:", 0) == 0) return reason + " (its log is in logs/)";
  if (reason.rfind("config_error:", 0) == 0) return reason + " (it refused its configuration; see its log in logs/)";
  return reason.empty() ? std::string("?") : reason;
}

}  // namespace

std::string runSummary(const nlohmann::ordered_json& report, const std::filesystem::path& dir) {
  std::string rate;
  const auto rate_it = report.find("pick_rate_of_reachable");
  if (rate_it != report.end() && rate_it->is_number()) rate = " (" + fixed(100.0 * rate_it->get<double>(), 0) + " %)";
  std::string out = "run summary\n";
  out += "  apples:     " + number(report, "apples_picked_reachable", 0) + " picked of " +
         number(report, "apples_reachable", 0) + " reachable" + rate + ", " + number(report, "apples_picked", 0) +
         " in the bin, " + number(report, "apples_total", 0) + " on the tree; " +
         number(report, "apples_dropped", 0) + " dropped, " + number(report, "false_picks", 0) + " false pick(s), " +
         number(report, "picks_via_search_path", 0) + " via the Search arm's path\n";
  out += "  collisions: " + number(report, "collisions", 0) + " (Search arm " + number(report, "search_collisions", 0) +
         ", Grasp arm " + number(report, "grasp_collisions", 0) + ")\n";
  out += "  time:       sim " + number(report, "sim_time_s", 1) + " s, wall " + number(report, "wall_time_s", 1) +
         " s (real-time factor " + number(report, "real_time_factor", 2) + "), mean cycle " +
         number(report, "mean_cycle_s", 1) + " s per apple\n";
  const auto crashes = report.find("crashes");
  if (crashes != report.end() && crashes->is_array() && !crashes->empty()) {
    std::string list;
    for (const auto& crash : *crashes) {
      list += (list.empty() ? "" : "; ") + (crash.is_string() ? crash.get<std::string>() : crash.dump());
    }
    out += "  crashes:    " + list + "\n";
  }
  const auto reason = report.find("exit_reason");
  const std::string reason_text = reason != report.end() && reason->is_string() ? reason->get<std::string>() : "";
  out += "  ended:      " + exitReasonInWords(reason_text) + "\n";
  out += "  report:     " + (dir / "report.html").string() + " (numbers in report.json, logs in logs/)\n";
  return out;
}

}  // namespace coharvest::apps::launch
