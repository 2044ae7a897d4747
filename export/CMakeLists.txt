# Writers of the model for simulators: the robot tree they all read, then one file each writer
# (URDF, MJCF, SDF, the HTML page). qhull (convex hulls for open meshes' mass properties) stays private.
find_package(Qhull REQUIRED)

# The HTML page inlines three.js and its OrbitControls from Debian's libjs-three (non-module builds, r111).
find_file(KINEX_THREE_JS three.min.js PATHS /usr/share/javascript/three/build /usr/share/javascript/three NO_DEFAULT_PATH)
find_file(KINEX_ORBIT_JS OrbitControls.js PATHS /usr/share/javascript/three/examples/js/controls NO_DEFAULT_PATH)
if(NOT KINEX_THREE_JS OR NOT KINEX_ORBIT_JS)
  message(FATAL_ERROR "three.js not found in /usr/share/javascript/three: install libjs-three (scripts/setup-debian.sh)")
endif()
set(three_cpp ${CMAKE_CURRENT_BINARY_DIR}/three_js.cpp)
add_custom_command(OUTPUT ${three_cpp}
  COMMAND ${CMAKE_COMMAND} -DTHREE=${KINEX_THREE_JS} -DORBIT=${KINEX_ORBIT_JS} -DOUT=${three_cpp}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/web/embed.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/web/embed.cmake ${KINEX_THREE_JS} ${KINEX_ORBIT_JS}
  COMMENT "Embedding three.js for the HTML page")

kx_add_library(export
  SOURCES src/tree.cpp src/mass.cpp src/urdf.cpp src/mjcf.cpp src/sdf.cpp src/html.cpp ${three_cpp}
  DEPS kx::model kx::mesh
  PRIVATE_DEPS Qhull::qhull_r nlohmann_json::nlohmann_json)
