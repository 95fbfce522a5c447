# Multi-process tests of the transport layer over real Fast DDS (label: integration). Each
# ctest entry runs the whole suite under one DDS profile (Fast DDS keeps profiles per
# process) inside run_isolated.sh: a private network namespace and /dev/shm.

add_executable(transport_peer transport_peer.cpp)
target_include_directories(transport_peer PRIVATE ${PROJECT_SOURCE_DIR}/test/unit/transport)
target_link_libraries(transport_peer PRIVATE coharvest::transport)
coharvest_apply_warnings(transport_peer)

add_executable(transport_exchange_test transport_exchange_test.cpp)
target_include_directories(transport_exchange_test PRIVATE ${PROJECT_SOURCE_DIR}/test/unit/transport)
target_link_libraries(transport_exchange_test PRIVATE coharvest::transport GTest::gtest_main)
target_compile_definitions(transport_exchange_test PRIVATE
  COHARVEST_TRANSPORT_PEER="$<TARGET_FILE:transport_peer>")
add_dependencies(transport_exchange_test transport_peer)
coharvest_apply_warnings(transport_exchange_test)

set(_isolated ${CMAKE_CURRENT_SOURCE_DIR}/run_isolated.sh)
set(_fastdds_profiles ${PROJECT_SOURCE_DIR}/third_party_configs/fastdds)
# name | profile | shared-memory segment the profile must create (bytes; 0 = none)
foreach(variant "shm;localhost.xml;33554432" "udp;field.xml;0")
  list(GET variant 0 name)
  list(GET variant 1 profile)
  list(GET variant 2 segment)
  add_test(NAME transport_exchange_${name}
    COMMAND ${_isolated} $<TARGET_FILE:transport_exchange_test>)
  set_tests_properties(transport_exchange_${name} PROPERTIES
    LABELS integration
    TIMEOUT 300
    ENVIRONMENT "COHARVEST_DDS_PROFILE=${_fastdds_profiles}/${profile};COHARVEST_TEST_EXPECT_SHM_SEGMENT_BYTES=${segment}")
endforeach()

# `coharvest topic list|hz` against a live publisher.
add_test(NAME transport_topic_cli
  COMMAND ${_isolated} ${CMAKE_CURRENT_SOURCE_DIR}/topic_cli_test.sh $<TARGET_FILE:coharvest> $<TARGET_FILE:transport_peer>
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(transport_topic_cli PROPERTIES LABELS integration TIMEOUT 120)

# `coharvest topic echo` against a live publisher, every message type.
add_executable(topic_echo_test topic_echo_test.cpp)
target_include_directories(topic_echo_test PRIVATE ${PROJECT_SOURCE_DIR}/test/unit/transport)
target_link_libraries(topic_echo_test PRIVATE coharvest::transport GTest::gtest_main)
target_compile_definitions(topic_echo_test PRIVATE
  COHARVEST_TRANSPORT_PEER="$<TARGET_FILE:transport_peer>" COHARVEST_CLI="$<TARGET_FILE:coharvest>")
add_dependencies(topic_echo_test transport_peer coharvest)
coharvest_apply_warnings(topic_echo_test)
add_test(NAME transport_topic_echo
  COMMAND ${_isolated} $<TARGET_FILE:topic_echo_test>
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(transport_topic_echo PROPERTIES LABELS integration TIMEOUT 300)

# LCM telemetry over real multicast on the namespace's loopback.
add_executable(telemetry_roundtrip_test telemetry_roundtrip_test.cpp)
target_include_directories(telemetry_roundtrip_test PRIVATE ${PROJECT_SOURCE_DIR}/test/unit/transport)
target_link_libraries(telemetry_roundtrip_test PRIVATE coharvest::transport GTest::gtest_main)
coharvest_apply_warnings(telemetry_roundtrip_test)
add_test(NAME transport_telemetry_roundtrip COMMAND ${_isolated} $<TARGET_FILE:telemetry_roundtrip_test>)
set_tests_properties(transport_telemetry_roundtrip PROPERTIES LABELS integration TIMEOUT 120)

# coharvest_record -> coharvest_replay over DDS and LCM.
add_executable(record_replay_test record_replay_test.cpp)
target_include_directories(record_replay_test PRIVATE ${PROJECT_SOURCE_DIR}/test/unit/transport)
target_link_libraries(record_replay_test PRIVATE coharvest::transport GTest::gtest_main)
target_compile_definitions(record_replay_test PRIVATE
  COHARVEST_RECORD="$<TARGET_FILE:coharvest_record>" COHARVEST_REPLAY="$<TARGET_FILE:coharvest_replay>")
add_dependencies(record_replay_test coharvest_record coharvest_replay)
coharvest_apply_warnings(record_replay_test)
add_test(NAME transport_record_replay
  COMMAND ${_isolated} $<TARGET_FILE:record_replay_test>
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(transport_record_replay PROPERTIES LABELS integration TIMEOUT 300)

# Interoperability with an independent DDS implementation (Cyclone DDS from PyPI), in a venv
# that the fixture creates from deploy/python-test-requirements.txt.
set(COHARVEST_PYENV ${PROJECT_SOURCE_DIR}/build/pyenv CACHE PATH "venv of the Python interoperability tests")
add_test(NAME transport_python_test_deps
  COMMAND ${PROJECT_SOURCE_DIR}/deploy/install-python-test-deps.sh ${COHARVEST_PYENV})
set_tests_properties(transport_python_test_deps PROPERTIES
  FIXTURES_SETUP coharvest_pyenv LABELS integration TIMEOUT 600)
add_test(NAME transport_cyclone_interop
  COMMAND ${_isolated} ${COHARVEST_PYENV}/bin/python ${CMAKE_CURRENT_SOURCE_DIR}/cyclone_interop_test.py
    $<TARGET_FILE:coharvest> $<TARGET_FILE:transport_peer>
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(transport_cyclone_interop PROPERTIES
  FIXTURES_REQUIRED coharvest_pyenv LABELS integration TIMEOUT 180)
# A flight log opens with Python's lcm.EventLog and its DDS events decode.
add_test(NAME transport_flight_log_python
  COMMAND ${_isolated} ${COHARVEST_PYENV}/bin/python ${CMAKE_CURRENT_SOURCE_DIR}/flight_log_python_test.py
    $<TARGET_FILE:coharvest_record> $<TARGET_FILE:transport_peer> ${COHARVEST_LCM_GEN}
    ${PROJECT_SOURCE_DIR}/src/msg/lcm/dds_sample_t.lcm
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(transport_flight_log_python PROPERTIES
  FIXTURES_REQUIRED coharvest_pyenv LABELS integration TIMEOUT 180)

# The discovery-server profile against a real server (fastdds-tools' fast-discovery-server, what
# `fastdds discovery` runs): two clients meet through it, and not while it is absent.
find_program(COHARVEST_FAST_DISCOVERY_SERVER fast-discovery-server)
if(COHARVEST_FAST_DISCOVERY_SERVER)
  add_executable(discovery_server_test discovery_server_test.cpp)
  target_include_directories(discovery_server_test PRIVATE ${PROJECT_SOURCE_DIR}/test/unit/transport)
  target_link_libraries(discovery_server_test PRIVATE coharvest::transport GTest::gtest_main)
  target_compile_definitions(discovery_server_test PRIVATE
    COHARVEST_TRANSPORT_PEER="$<TARGET_FILE:transport_peer>"
    COHARVEST_DISCOVERY_SERVER="${COHARVEST_FAST_DISCOVERY_SERVER}")
  add_dependencies(discovery_server_test transport_peer)
  coharvest_apply_warnings(discovery_server_test)
  add_test(NAME transport_discovery_server COMMAND ${_isolated} $<TARGET_FILE:discovery_server_test>)
  set_tests_properties(transport_discovery_server PROPERTIES
    LABELS integration
    TIMEOUT 180
    ENVIRONMENT "COHARVEST_DDS_PROFILE=${_fastdds_profiles}/discovery_server.xml")
else()
  message(STATUS "transport_discovery_server: no fast-discovery-server (Debian fastdds-tools), test not added")
endif()
