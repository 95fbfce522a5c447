# One way to declare each kind of coharvest target, so that layout, warnings, aliases and the
# layer boundary are the same everywhere.
#
#   coharvest_add_library(<name> LAYER <layer> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
#   coharvest_add_executable(<name> SOURCES ... [DEPS ...])
#   coharvest_add_test(<name> SOURCES ... [DEPS ...] [LABELS ...])
#   coharvest_add_benchmark(<name> SOURCES ... [DEPS ...])
#
# The pure core (layers core, perception, planning, coordination) must stay testable with
# plain values: those libraries may not link Fast DDS, fastcdr, LCM or the generated message
# code. The helper refuses such a dependency when it is declared, and a deferred check at the
# end of configuration walks every core library's link closure, so a later
# target_link_libraries() cannot sneak one in either.

set(COHARVEST_CORE_LAYERS core perception planning coordination control)
set(COHARVEST_FORBIDDEN_IN_CORE_REGEX
  "(fastrtps|fastdds|fastcdr|(^|[^a-z]|lib)lcm([^a-z]|types|$)|coharvest_msgs|coharvest::msgs|coharvest_transport|coharvest::transport|coharvest_drivers|coharvest::drivers)")

function(coharvest_apply_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Woverloaded-virtual
    $<$<BOOL:${COHARVEST_WERROR}>:-Werror>
    # GCC 12 reports a bogus -Wrestrict inside std::string's operator+ at -O2/-O3
    # (GCC bug 105329, fixed in 13); Debian 12's compiler is 12.2.
    $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-restrict>)
endfunction()

function(_coharvest_refuse_in_core target layer)
  foreach(dep IN LISTS ARGN)
    string(TOLOWER "${dep}" dep_lower)
    if(dep_lower MATCHES "${COHARVEST_FORBIDDEN_IN_CORE_REGEX}")
      message(FATAL_ERROR
        "coharvest: core-layer library '${target}' (layer '${layer}') refuses to link '${dep}'.\n"
        "The core layers (${COHARVEST_CORE_LAYERS}) never depend on Fast DDS, fastcdr, LCM or "
        "generated message code; put message conversions in the transport layer instead.")
    endif()
  endforeach()
endfunction()

function(coharvest_add_library name)
  cmake_parse_arguments(arg "" "LAYER" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  if(NOT arg_LAYER)
    message(FATAL_ERROR "coharvest_add_library(${name}): LAYER is required")
  endif()
  set(target coharvest_${name})
  if(arg_LAYER IN_LIST COHARVEST_CORE_LAYERS)
    _coharvest_refuse_in_core(${target} ${arg_LAYER} ${arg_PUBLIC_DEPS} ${arg_PRIVATE_DEPS})
    set_property(GLOBAL APPEND PROPERTY COHARVEST_CORE_TARGETS ${target})
  endif()
  add_library(${target} ${arg_SOURCES})
  add_library(coharvest::${name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES
    COHARVEST_LAYER ${arg_LAYER}
    POSITION_INDEPENDENT_CODE ON
    OUTPUT_NAME coharvest_${name})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${target} PUBLIC ${arg_PUBLIC_DEPS} PRIVATE ${arg_PRIVATE_DEPS})
  coharvest_apply_warnings(${target})
endfunction()

function(coharvest_add_executable name)
  cmake_parse_arguments(arg "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${arg_SOURCES})
  target_link_libraries(${name} PRIVATE ${arg_DEPS})
  coharvest_apply_warnings(${name})
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

function(coharvest_add_test name)
  cmake_parse_arguments(arg "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  if(NOT arg_LABELS)
    set(arg_LABELS unit)
  endif()
  add_executable(${name} ${arg_SOURCES})
  target_link_libraries(${name} PRIVATE ${arg_DEPS} GTest::gtest_main GTest::gmock)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/test/support)
  target_compile_definitions(${name} PRIVATE
    COHARVEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  coharvest_apply_warnings(${name})
  # PRE_TEST: list the cases when ctest runs, not as a build step (keeps sanitizer builds sane).
  gtest_discover_tests(${name}
    DISCOVERY_MODE PRE_TEST
    TEST_PREFIX "${name}."
    PROPERTIES LABELS "${arg_LABELS}")
endfunction()

function(coharvest_add_benchmark name)
  cmake_parse_arguments(arg "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${arg_SOURCES})
  target_link_libraries(${name} PRIVATE ${arg_DEPS} benchmark::benchmark)
  coharvest_apply_warnings(${name})
endfunction()

# Walks the link closure of every core-layer library once everything is declared.
function(_coharvest_collect_links target out_var)
  set(seen ${${out_var}})
  if(NOT TARGET ${target})
    return()
  endif()
  get_target_property(aliased ${target} ALIASED_TARGET)
  if(aliased)
    set(target ${aliased})
  endif()
  get_target_property(type ${target} TYPE)
  set(links "")
  if(NOT type STREQUAL "INTERFACE_LIBRARY")
    get_target_property(direct ${target} LINK_LIBRARIES)
    if(direct)
      list(APPEND links ${direct})
    endif()
  endif()
  get_target_property(iface ${target} INTERFACE_LINK_LIBRARIES)
  if(iface)
    list(APPEND links ${iface})
  endif()
  foreach(dep IN LISTS links)
    string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" dep "${dep}")
    if(NOT dep IN_LIST seen)
      list(APPEND seen ${dep})
      _coharvest_collect_links(${dep} seen)
    endif()
  endforeach()
  set(${out_var} ${seen} PARENT_SCOPE)
endfunction()

function(_coharvest_check_core_boundary)
  get_property(core_targets GLOBAL PROPERTY COHARVEST_CORE_TARGETS)
  foreach(target IN LISTS core_targets)
    set(closure "")
    _coharvest_collect_links(${target} closure)
    get_target_property(layer ${target} COHARVEST_LAYER)
    _coharvest_refuse_in_core(${target} ${layer} ${closure})
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL _coharvest_check_core_boundary)
