# Finds coharvest's dependencies. Each failure names the Debian package that provides the
# dependency and the script that installs all of them, instead of CMake's generic message.
#
# Dependencies are looked up by the layer that needs them (coharvest_require_<layer>()), so a
# layer that has no code yet does not make the configure step demand its packages.

# Layers find their packages in their own folders; make the imported targets visible to the
# test and app folders too (CMake >= 3.24).
set(CMAKE_FIND_PACKAGE_TARGETS_GLOBAL ON)

set(_COHARVEST_INSTALL_HINT
  "Install every dependency with: sudo ${PROJECT_SOURCE_DIR}/deploy/install-deps.sh")

# coharvest_find_package(<find_package args...> DEBIAN <debian package>)
macro(coharvest_find_package name)
  cmake_parse_arguments(_chfp "" "DEBIAN" "" ${ARGN})
  find_package(${name} ${_chfp_UNPARSED_ARGUMENTS} QUIET)
  if(NOT ${name}_FOUND)
    message(FATAL_ERROR
      "coharvest: dependency '${name}' not found (Debian package: ${_chfp_DEBIAN}).\n"
      "${_COHARVEST_INSTALL_HINT}")
  endif()
endmacro()

# coharvest_pkg_check(<prefix> <module> DEBIAN <debian package>)  ->  PkgConfig::<prefix>
macro(coharvest_pkg_check prefix module)
  cmake_parse_arguments(_chpc "" "DEBIAN" "" ${ARGN})
  if(NOT TARGET PkgConfig::${prefix})
    pkg_check_modules(${prefix} QUIET IMPORTED_TARGET GLOBAL ${module})
    if(NOT ${prefix}_FOUND)
      message(FATAL_ERROR
        "coharvest: pkg-config module '${module}' not found (Debian package: ${_chpc_DEBIAN}).\n"
        "${_COHARVEST_INSTALL_HINT}")
    endif()
  endif()
endmacro()

# coharvest_find_program(<var> <program> DEBIAN <debian package>)
macro(coharvest_find_program var program)
  cmake_parse_arguments(_chpr "" "DEBIAN" "" ${ARGN})
  find_program(${var} ${program})
  if(NOT ${var})
    message(FATAL_ERROR
      "coharvest: program '${program}' not found (Debian package: ${_chpr_DEBIAN}).\n"
      "${_COHARVEST_INSTALL_HINT}")
  endif()
endmacro()

find_package(PkgConfig QUIET)
if(NOT PKG_CONFIG_FOUND)
  message(FATAL_ERROR "coharvest: pkg-config not found (Debian package: pkg-config).\n${_COHARVEST_INSTALL_HINT}")
endif()

macro(coharvest_require_core)
  coharvest_find_package(Eigen3 3.3 NO_MODULE DEBIAN libeigen3-dev)       # Eigen3::Eigen
  coharvest_find_package(urdfdom DEBIAN liburdfdom-dev)                   # no version file: no version argument
  coharvest_find_package(yaml-cpp DEBIAN libyaml-cpp-dev)                 # yaml-cpp
endmacro()

macro(coharvest_require_planning)
  coharvest_require_core()
  # OMPL's config is variables only and puts /usr/include on its include path, which breaks
  # #include_next as -isystem: wrap just its own directory and libraries in one imported target.
  coharvest_find_package(ompl DEBIAN "libompl-dev libboost-filesystem-dev libboost-system-dev libboost-serialization-dev")
  if(NOT TARGET coharvest_ompl)
    add_library(coharvest_ompl INTERFACE IMPORTED GLOBAL)
    set_target_properties(coharvest_ompl PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${OMPL_INCLUDE_DIR}"
      INTERFACE_LINK_LIBRARIES "${OMPL_LIBRARIES}")
  endif()
  coharvest_find_package(fcl 0.7 DEBIAN libfcl-dev)                       # fcl (brings ccd, octomap); not pkg-config
endmacro()

macro(coharvest_require_reporting)
  coharvest_find_package(OpenCV 4 COMPONENTS core imgproc imgcodecs DEBIAN libopencv-dev)  # opencv_*
endmacro()

macro(coharvest_require_coordination)
  coharvest_find_package(ZLIB DEBIAN zlib1g-dev)                          # ZLIB::ZLIB (the journal's CRC-32)
endmacro()

macro(coharvest_require_control)
  coharvest_require_planning()
  coharvest_require_perception()
  find_package(Threads REQUIRED)                                          # Threads::Threads (the inference worker)
endmacro()

macro(coharvest_require_transport)
  coharvest_find_package(fastcdr DEBIAN libfastcdr-dev)                   # fastcdr (no namespace)
  coharvest_find_package(fastrtps 2.9 DEBIAN libfastrtps-dev)             # fastrtps; there is no fastdds package in 2.x
  coharvest_find_program(COHARVEST_FASTDDSGEN fastddsgen DEBIAN fastddsgen)
  coharvest_pkg_check(LCM lcm DEBIAN "liblcm-dev libglib2.0-dev")         # PkgConfig::LCM (its .pc requires glib)
  coharvest_find_program(COHARVEST_LCM_GEN lcm-gen DEBIAN liblcm-bin)
  coharvest_find_package(spdlog DEBIAN libspdlog-dev)                     # spdlog::spdlog
  coharvest_find_package(nlohmann_json 3 DEBIAN nlohmann-json3-dev)       # nlohmann_json::nlohmann_json (message_json)
endmacro()

macro(coharvest_require_perception)
  coharvest_require_core()
  coharvest_find_package(OpenCV 4 COMPONENTS core imgproc imgcodecs dnn DEBIAN libopencv-dev)  # opencv_*
endmacro()

macro(coharvest_require_sim)
  coharvest_require_core()
  coharvest_pkg_check(ODE ode DEBIAN libode-dev)                          # PkgConfig::ODE (double precision)
  coharvest_find_package(OpenCV 4 COMPONENTS core imgcodecs DEBIAN libopencv-dev)  # opencv_core, opencv_imgcodecs
  coharvest_find_package(nlohmann_json 3 DEBIAN nlohmann-json3-dev)       # nlohmann_json::nlohmann_json
endmacro()

macro(coharvest_require_apps)
  coharvest_find_package(CLI11 DEBIAN libcli11-dev)                       # CLI11::CLI11
  coharvest_find_package(nlohmann_json 3 DEBIAN nlohmann-json3-dev)       # nlohmann_json::nlohmann_json
  coharvest_find_package(spdlog DEBIAN libspdlog-dev)                     # spdlog::spdlog
endmacro()

macro(coharvest_require_tests)
  coharvest_find_package(GTest DEBIAN libgtest-dev)                       # GTest::gtest_main
  include(GoogleTest)
endmacro()

macro(coharvest_require_benchmarks)
  coharvest_find_package(benchmark DEBIAN libbenchmark-dev)               # benchmark::benchmark
endmacro()
