mocap_add_plugin(search limb_scan limb_scan.cc LIBS mocap::vision)
