mocap_add_plugin(search partitioned partitioned.cc)
