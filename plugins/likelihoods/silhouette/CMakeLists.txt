mocap_add_plugin(likelihood silhouette silhouette.cc LIBS mocap::vision)
