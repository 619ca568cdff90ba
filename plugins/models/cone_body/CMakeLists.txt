mocap_add_plugin(model cone_body cone_body.cc)
