mocap_add_plugin(search ceres_refine ceres_refine.cc)
target_link_libraries(mocap_search_ceres_refine PRIVATE Ceres::ceres)
