# An out-of-tree likelihood plugin, built against an installed mocap:
#   cmake -S examples/ocm_lite -B build-ocm_lite -DCMAKE_PREFIX_PATH=<mocap prefix>
#   cmake --build build-ocm_lite
#   <mocap prefix>/bin/mocap run examples/ocm_lite/example.json --plugin-dir build-ocm_lite
cmake_minimum_required(VERSION 3.18)
project(ocm_lite LANGUAGES CXX)

find_package(mocap 0.1 REQUIRED)

# mocap::core comes with every plugin; ocm_lite renders the model's contours (mocap::vision).
mocap_add_plugin(likelihood ocm_lite ocm_lite.cc LIBS mocap::vision)
