mocap_add_plugin(search flow flow.cc LIBS mocap::vision Ceres::ceres opencv_video)
