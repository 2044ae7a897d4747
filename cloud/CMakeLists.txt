# PCL (and FLANN through it) stays inside src/: its headers are compiled in read.cpp, normals.cpp and
# pcl_peer.cpp (the benchmarks' PCL cylinder fit) only.
# FLANN's k-d tree (geometry.cpp) is header-only but its serialisation code needs LZ4, which flann_cpp brings.
find_package(flann REQUIRED)
find_package(PCL 1.13 REQUIRED COMPONENTS common io search kdtree features sample_consensus segmentation)

kx_add_library(cloud
  SOURCES src/check.cpp src/read.cpp src/normals.cpp src/sample.cpp src/raycast.cpp src/geometry.cpp src/pcl_peer.cpp
  DEPS kx::mesh kx::fit Eigen3::Eigen
  PRIVATE_DEPS flann::flann_cpp pcl_common pcl_io pcl_search pcl_kdtree pcl_features
    pcl_sample_consensus pcl_segmentation)
