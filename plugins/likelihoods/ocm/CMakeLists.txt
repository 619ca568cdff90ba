mocap_add_plugin(likelihood ocm ocm.cc LIBS mocap::vision)
