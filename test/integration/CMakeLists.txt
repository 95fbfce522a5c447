# Multi-process suites (label: integration), one folder per layer.
add_subdirectory(transport)
add_subdirectory(sim)
add_subdirectory(arm)
add_subdirectory(coordinator)
add_subdirectory(launch)
add_subdirectory(hil)
