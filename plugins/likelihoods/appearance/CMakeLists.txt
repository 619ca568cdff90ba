mocap_add_plugin(likelihood appearance appearance.cc LIBS mocap::vision)
