add_subdirectory(annealing)
