// Perception speed: the whole detector (letterbox, forward, decode, NMS) per frame with 1 and 2
// OpenCV threads, and the masked-depth localizer per box.
//
// BM_ShippedDetector times the shipped model (models/yolo/apple.cfg + apple.weights, found like
// `coharvest detect` finds it) at its cfg's input size on a committed reference render: the
// figure the arms get. BM_Detector times yolov4-tiny topologies (width 0.25 and 0.5, two heads,
// 1 class) with RANDOM weights at other sizes: forward time does not depend on the weight values,
// so it shows what a wider or smaller model would cost before one is trained. GFLOPs are counted
// from the cfg (2 x multiply-adds of every convolution).
// Run a Release build:  build/perception-release/bin/bench_perception
#include <unistd.h>

#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <system_error>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "coharvest/core/resource_paths.hpp"
#include "coharvest/perception/masked_depth_localizer.hpp"
#include "coharvest/perception/yolo_detector.hpp"

#include "../unit/perception/darknet_test_support.hpp"
#include "../unit/perception/synthetic_apple_scene.hpp"

namespace {

using namespace coharvest;
namespace ts = coharvest::perception::test_support;

// The random-weight models go to a folder of this process only, removed at exit, so two bench
// processes at once (one per arm, as the arms run) never read each other's half-written files.
class ScratchFolder {
 public:
  ScratchFolder() {
    const std::filesystem::path base = std::filesystem::temp_directory_path();
    const std::string stem = "coharvest_bench_perception_" + std::to_string(::getpid()) + "_";
    // A folder left by a killed run whose pid came round again is not reused: create_directory
    // reports false for an existing one.
    for (int attempt = 0;; ++attempt) {
      const std::filesystem::path candidate = base / (stem + std::to_string(attempt));
      if (std::filesystem::create_directory(candidate)) {
        path_ = candidate;
        return;
      }
    }
  }
  ~ScratchFolder() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  ScratchFolder(const ScratchFolder&) = delete;
  ScratchFolder& operator=(const ScratchFolder&) = delete;

  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

const std::filesystem::path& scratchFolder() {
  static const ScratchFolder folder;
  return folder.path();
}

std::filesystem::path writeModel(double width, int input) {
  const std::filesystem::path& dir = scratchFolder();
  const std::string stem = "tiny_w" + std::to_string(static_cast<int>(width * 100)) + "_" + std::to_string(input);
  const std::filesystem::path cfg = dir / (stem + ".cfg");
  const std::string text = ts::yolov4TinyCfg(width, input);
  ts::writeText(cfg, text);
  const perception::DarknetModelInfo info =
      perception::analyzeDarknetCfg(perception::parseDarknetCfg(text, cfg.string()), cfg.string());
  perception::writeDarknetWeights(dir / (stem + ".weights"), ts::defaultHeader(), ts::randomWeights(info, 1));
  return cfg;
}

// Args: width x 100, input size, threads.
void BM_Detector(benchmark::State& state) {
  const double width = static_cast<double>(state.range(0)) / 100.0;
  const int input = static_cast<int>(state.range(1));
  perception::YoloDetectorConfig config;
  config.model = writeModel(width, input);
  config.threads = static_cast<int>(state.range(2));
  perception::YoloDetector detector(config);
  // A rendered orchard frame: with random weights the box count is arbitrary, so NMS time is
  // whatever these weights give (capped at max_detections).
  const core::D435CameraModel camera = core::D435CameraModel::color640x480();
  const ts::RenderedApple frame = ts::renderApple(ts::AppleScene{}, camera);
  (void)detector.detect(frame.bgr);  // first run allocates and initialises layers
  std::size_t boxes = 0;
  for (auto _ : state) {
    const perception::DetectionResult result = detector.detect(frame.bgr);
    boxes = result.detections.size();
    benchmark::DoNotOptimize(boxes);
  }
  state.counters["GFLOPs"] = detector.darknetInfo()->gflops;
  state.counters["threads"] = static_cast<double>(config.threads);
  state.counters["boxes"] = static_cast<double>(boxes);
  state.counters["FPS"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["GFLOP/s"] = benchmark::Counter(
      detector.darknetInfo()->gflops * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Detector)
    ->ArgNames({"width%", "input", "threads"})
    ->Args({25, 320, 1})
    ->Args({25, 320, 2})
    ->Args({25, 416, 1})
    ->Args({25, 416, 2})
    ->Args({50, 320, 1})
    ->Args({50, 320, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

// The reference render with the most apples (6 boxes at 416), so NMS has real work. Reference
// PNGs are 320x240; scaled up to the D435 colour frame the arms feed, the letterbox does the
// same 640x480 -> 416x312 downscale as on the arm.
constexpr const char* kShippedCfg = "models/yolo/apple.cfg";
constexpr const char* kShippedBenchImage = "models/yolo/reference/sim_backlit.png";

// Arg: OpenCV threads.
void BM_ShippedDetector(benchmark::State& state) {
  perception::YoloDetectorConfig config;
  config.threads = static_cast<int>(state.range(0));
  cv::Mat frame;
  std::optional<perception::YoloDetector> detector;
  try {
    config.model = core::findDataFile(kShippedCfg);
    const std::filesystem::path image_path = core::findDataFile(kShippedBenchImage);
    const cv::Mat image = cv::imread(image_path.string(), cv::IMREAD_COLOR);
    if (image.empty()) {
      throw core::InputError("cannot decode '" + image_path.string() + "' as an image");
    }
    const core::D435CameraModel camera = core::D435CameraModel::color640x480();
    cv::resize(image, frame, cv::Size(camera.intrinsics().width, camera.intrinsics().height), 0.0, 0.0,
               cv::INTER_LINEAR);
    detector.emplace(config);
  } catch (const std::exception& error) {
    const std::string message = std::string("shipped model not benchmarked: ") + error.what() +
                                " (train it with models/training/, see models/yolo/README.md)";
    state.SkipWithError(message.c_str());
    return;
  }
  (void)detector->detect(frame);  // first run allocates and initialises layers
  std::size_t boxes = 0;
  for (auto _ : state) {
    const perception::DetectionResult result = detector->detect(frame);
    boxes = result.detections.size();
    benchmark::DoNotOptimize(boxes);
  }
  const double gflops = detector->darknetInfo()->gflops;
  state.counters["GFLOPs"] = gflops;
  state.counters["input"] = static_cast<double>(detector->letterbox().input_width);
  state.counters["threads"] = static_cast<double>(config.threads);
  state.counters["boxes"] = static_cast<double>(boxes);
  state.counters["FPS"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["GFLOP/s"] =
      benchmark::Counter(gflops * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ShippedDetector)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

// Arg: apple distance in mm.
void BM_LocalizerPerBox(benchmark::State& state) {
  const core::D435CameraModel camera = core::D435CameraModel::color640x480();
  ts::AppleScene scene;
  scene.centre_camera = Eigen::Vector3d(0.03, -0.02, static_cast<double>(state.range(0)) / 1000.0);
  const ts::RenderedApple rendered = ts::renderApple(scene, camera);
  const perception::RgbdFrame frame{rendered.bgr, rendered.depth, camera, Eigen::Isometry3d::Identity()};
  const perception::MaskedDepthLocalizer localizer;
  for (auto _ : state) {
    const perception::AppleLocalization result = localizer.localize(frame, rendered.box);
    benchmark::DoNotOptimize(result.position_world);
  }
  state.counters["box_px"] = rendered.box.width();
}
BENCHMARK(BM_LocalizerPerBox)->ArgName("distance_mm")->Arg(400)->Arg(700)->Arg(1000)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
