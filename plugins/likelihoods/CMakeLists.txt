add_subdirectory(ocm)
