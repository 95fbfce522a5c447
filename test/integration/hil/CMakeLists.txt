# Whole-system scenarios (label: hil): coharvest_launch with the real simulator, both arms and
# the coordinator, each checked through DIR/report.json, the journal and the process table by
# run_scenario.py (Python standard library only), inside run_isolated.sh. Each runs minutes;
# the harvesting ones pass only once the arms can approach, grasp and place.
find_package(Python3 COMPONENTS Interpreter)
if(NOT Python3_Interpreter_FOUND)
  message(STATUS "hil scenario tests: no python3 interpreter, not added")
  return()
endif()

set(_isolated ${PROJECT_SOURCE_DIR}/test/integration/transport/run_isolated.sh)
# name | scenario | launcher sim-time limit (s) | ctest limit (s)
set(_hil_scenarios
  "paper_two_apples|paper_two_apples|600|1800"
  "bad_scene|bad_scene|60|300"
  "missing_model|missing_model|60|400"
  "kill_grasp_arm|kill_grasp_arm|900|2400"
  "kill_coordinator|kill_coordinator|900|2400"
  "camera_faults|camera_faults|600|1800")
# kill_coordinator stalled in about one run of five until the coordinator kept one time base: a
# restarted coordinator that started before the sim clock reached it stamped its first commands
# with the steady clock (thousands of seconds) and their deadlines were never reached in sim time.
# It now waits for the clock (--sim-time, set by the launcher).
# kill_coordinator failed in CI twice more (session 4, session 5): the Grasp arm turned from apple
# B to the bin stretched out and swept its wrist through trunk no camera had seen. Reproduced with
# the scenario pinned to one core (taskset -c 0); since PLACE folds the arm in first (session 6,
# place_fold_q_deg) 3 of 3 one-core runs passed, and the two-core runs of that session.
# paper_two_apples and kill_coordinator then failed in fresh-clone CI once each (session 6, and at
# 69ee124 in session 7), the same way: after apple B's grasp the wood map put back the branch
# within target_clearance_m of where B hung, the PLACE fold and every step back were refused a few
# cm out, and the planned detour swept the stretched arm through the trunk (1 of 6 local runs).
# PLACE keeps that clearance since 4e4a3ee: 8 of 8 local runs passed, 5 of them on B's route.
# camera_faults (30 % frames dropped, every apple's depth holed: the pinhole fallback carries both
# picks) is registered since session 9: it had passed 3 of 4 runs in session 5, 1 of 2 in session 6
# (the failures: apple A's seal gave way at ~280 N while pulling back, the held apple caught on a
# branch that ODE made as hard as the trunk), 2 of 3 at c7e6a69; with bending branches (f6a89a9) 7
# of 7 two-core runs at fe610a7 passed (~60 s sim and wall each), and 1 pinned to one core (taskset -c 0).
# It failed in fresh-clone CI at 884803c (1 of 2 picked) and in 1 of 6 local runs there: apple B's
# look from the pre-grasp pose, its box cut by the gripper's own tube (the camera is 8.5 cm off the
# tool axis; sim/tools/pregrasp_view.py), put it 7-11 cm deeper and 5 cm aside, the cup met it 0.66-0.73 rad off its centre
# twice and knocked it off. Since 478ebc8 a pinhole re-look deeper than the aim keeps the aim
# (ArmSkills::sealOnTheApple): it fires on every approach of this scenario; 8 of 8 local runs passed.
# Fresh-clone CI at e146964 then picked both apples but failed the check that B was picked via the
# Search arm's path: the Search arm's pinhole-placed blue node for B lay 5.3 cm from where the Grasp
# arm, travelling that path, saw B (the graph associates within 5 cm), so B was picked as a second,
# red node. Since a064ddb the graph keeps a pinhole-placed node's camera and associates along its
# ray by the pinhole range's uncertainty (AppleGraphConfig::pinhole_range_share), and camera_faults
# requires B via the Search arm's path again, as paper_two_apples and the kill scenarios do. run_scenario.py also has
# orchard_row_seed11/12, not registered: in session 22 (29cfb99, 686ac95) seeds 11 and 12 finished
# within 345-430 sim s with 85-90 % of their reachable apples in the bin (`apples_picked_reachable`)
# and no false pick, but every run has arm links touching wood (2-18 contact episodes: the gripper
# brushing branches, the upper arm and forearm on branches no camera maps, once the trunk), and the
# check requires none; two runs per seed do not show a 90 % that holds in CI either (ARCHITECTURE.md, status).
foreach(_entry IN LISTS _hil_scenarios)
  string(REPLACE "|" ";" _fields "${_entry}")
  list(GET _fields 0 _name)
  list(GET _fields 1 _scenario)
  list(GET _fields 2 _sim_limit)
  list(GET _fields 3 _ctest_limit)
  math(EXPR _wall_limit "${_ctest_limit} - 240")
  add_test(NAME hil_${_name}
    COMMAND ${_isolated} ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/run_scenario.py
      --launch $<TARGET_FILE:coharvest_launch> --source-dir ${PROJECT_SOURCE_DIR}
      --work-dir ${CMAKE_CURRENT_BINARY_DIR}/${_name} --timeout-s ${_sim_limit} --wall-timeout-s ${_wall_limit}
      ${_scenario}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  # RUN_SERIAL: each runs five processes on a small machine; two at once would starve both.
  set_tests_properties(hil_${_name} PROPERTIES LABELS hil TIMEOUT ${_ctest_limit} RUN_SERIAL TRUE)
endforeach()
