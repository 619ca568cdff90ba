add_subdirectory(appearance)
add_subdirectory(ocm)
add_subdirectory(silhouette)
