add_subdirectory(annealing)
add_subdirectory(ceres_refine)
add_subdirectory(partitioned)
add_subdirectory(limb_scan)
