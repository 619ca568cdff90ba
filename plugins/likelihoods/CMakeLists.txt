add_subdirectory(ocm)
add_subdirectory(silhouette)
