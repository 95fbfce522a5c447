coharvest_require_apps()

add_subdirectory(coharvest)
add_subdirectory(flight_recorder)
add_subdirectory(arm)
add_subdirectory(coordinator)
add_subdirectory(launch)
