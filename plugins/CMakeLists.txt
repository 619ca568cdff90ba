add_custom_target(mocap_plugins ALL)
add_subdirectory(models)
add_subdirectory(likelihoods)
add_subdirectory(search)
