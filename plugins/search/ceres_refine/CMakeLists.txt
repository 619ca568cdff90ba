mocap_add_plugin(search ceres_refine ceres_refine.cc LIBS Ceres::ceres)
