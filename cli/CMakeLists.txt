find_package(CLI11 REQUIRED)

add_executable(kinex main.cpp batch.cpp explain.cpp input.cpp)
target_link_libraries(kinex PRIVATE kx::model kx::mesh kx::synth kx::export kx::gpu kx::fit kx::cloud kx::input CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(kinex PRIVATE KINEX_VERSION="${PROJECT_VERSION}")
kx_warnings(kinex)
