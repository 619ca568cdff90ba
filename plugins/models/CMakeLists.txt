add_subdirectory(cone_body)
