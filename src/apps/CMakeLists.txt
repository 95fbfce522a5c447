coharvest_require_apps()

add_subdirectory(coharvest)
add_subdirectory(flight_recorder)
add_subdirectory(arm)
